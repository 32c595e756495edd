"""TEST DOUBLE: a simulator defined outside the package and registered with one call, as a plugin
module named in ``$FASTEQA_PLUGINS`` would. Scene ids "toy:NAME" load procedural house 3 with the
primitive furniture; names starting with "missing" fail the toy scene check."""

from __future__ import annotations

from collections.abc import Iterable

from fasteqa.errors import SceneError
from fasteqa.sim.procedural import ProceduralSimulator
from fasteqa.sim.registry import register_simulator


class ToySimulator(ProceduralSimulator):
    def __init__(self, scene_id: str, camera=None, house=None):
        self._toy_scene_id = scene_id  # before the base class, which may name the scene
        super().__init__(3, assets="primitive", camera=camera, house=house)

    @property
    def scene_id(self) -> str:
        return self._toy_scene_id


def check_toy_scenes(scene_ids: Iterable[str], data_root: str) -> None:
    bad = [s for s in scene_ids if s.removeprefix("toy:").startswith("missing")]
    if bad:
        raise SceneError(f"toy scenes not found: {', '.join(bad)}")


SPEC = register_simulator(
    "toy",
    "toy_simulator:ToySimulator",
    scene_syntax="toy:NAME",
    options=("camera", "house"),
    ignored_options=("assets",),
    check_scenes="toy_simulator:check_toy_scenes",
    help="test double: procedural house 3 under another name",
    replace=True,
)
