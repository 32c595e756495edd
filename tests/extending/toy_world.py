"""A toy simulator, registered with one call: "toyworld:NAME" scenes are a small procedural house
whose seed is the length of NAME, with primitive furniture."""

from __future__ import annotations

from fasteqa.sim.procedural import ProceduralSimulator
from fasteqa.sim.registry import register_simulator


class ToyWorld(ProceduralSimulator):
    def __init__(self, scene_id: str, camera=None, house=None):
        self._toy_id = scene_id
        super().__init__(len(scene_id.partition(":")[2]), assets="primitive", camera=camera, house=house)

    @property
    def scene_id(self) -> str:
        return self._toy_id


register_simulator(
    "toyworld",
    "toy_world:ToyWorld",
    scene_syntax="toyworld:NAME",
    options=("camera", "house"),
    ignored_options=("assets",),
    help="toy: a procedural house named by the length of NAME",
    replace=True,
)
