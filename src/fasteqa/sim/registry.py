"""The simulator family: which simulator loads which scene ids.

A simulator is registered by the ``"module:attribute"`` of its builder, called as
``builder(scene_id, **options)`` with the full scene id (``"procedural:7"``) and the options the
spec accepts; it returns an object implementing ``fasteqa.sim.base.Simulator``. The scene id's
prefix (before the first ":") picks the member. ``fasteqa.sim.make_simulator``, the runner's
``--sim`` choices and its scene checks all read this registry, so adding a simulator is its module
plus one ``register_simulator`` call.
"""

from __future__ import annotations

from dataclasses import dataclass

from fasteqa.registry import Registry

HM3D_ROOT_ENV = "FASTEQA_HM3D_ROOT"


@dataclass(frozen=True)
class DataRoot:
    """A data folder a simulator needs (the HM3D folder for habitat)."""

    option: str
    """The ``make_simulator`` keyword that passes it, e.g. ``"hm3d_root"``."""
    env: str
    """The environment variable read when the keyword is not given."""
    flag: str
    """The command-line flag that sets it, e.g. ``"--hm3d-root"``."""
    label: str = "data folder"
    """What it is called in messages ("HM3D folder")."""


@dataclass(frozen=True)
class SimulatorSpec:
    name: str
    """The ``--sim`` name and the scene-id prefix it loads (``"procedural"`` loads "procedural:7")."""
    target: str
    """``"module:attribute"`` of the builder ``(scene_id, **options) -> Simulator``."""
    scene_syntax: str = ""
    """How its scene ids are written, for messages: ``"procedural:SEED"``."""
    scenes: str = ""
    """What its scenes are called in messages ("HM3D", "procedural")."""
    options: tuple[str, ...] = ()
    """The keyword options the builder accepts (others are a SceneError)."""
    ignored_options: tuple[str, ...] = ()
    """Options the runner passes to every simulator that this one does not use (dropped)."""
    data_root: DataRoot | None = None
    """The data folder it needs, if any (passed as ``data_root.option``)."""
    check_scenes: str | None = None
    """``"module:function"`` ``(scene_ids, data_root) -> None`` raising SceneError for a scene it
    cannot load (or BackendNotInstalled): run before an evaluation starts. None: nothing to check."""
    help: str = ""

    @property
    def prefix(self) -> str:
        return f"{self.name}:"


SIMULATORS: Registry[SimulatorSpec] = Registry("simulator")


def register_simulator(
    name: str,
    target: str,
    *,
    scene_syntax: str = "",
    scenes: str = "",
    options: tuple[str, ...] = (),
    ignored_options: tuple[str, ...] = (),
    data_root: DataRoot | None = None,
    check_scenes: str | None = None,
    help: str = "",
    replace: bool = False,
) -> SimulatorSpec:
    spec = SimulatorSpec(
        name, target, scene_syntax or f"{name}:SCENE", scenes or name, tuple(options),
        tuple(ignored_options), data_root, check_scenes, help,
    )
    return SIMULATORS.register(spec, replace=replace)


def simulator_of_scene(scene_id: str) -> SimulatorSpec | None:
    """The registered simulator whose prefix ``scene_id`` carries, else None."""
    kind, sep, _ = scene_id.partition(":")
    return SIMULATORS.get(kind) if sep and kind in SIMULATORS else None


register_simulator(
    "procedural",
    "fasteqa.sim.procedural.simulator:from_scene_id",
    scene_syntax="procedural:SEED",
    options=("assets", "camera", "house"),
    help="the embedded procedural houses (no downloads, no GPU)",
)
register_simulator(
    "habitat",
    "fasteqa.sim.habitat:HabitatSimulator",
    scene_syntax="habitat:SCENE",
    scenes="HM3D",
    options=("camera", "split", "start", "semantics", "gpu_device_id"),
    ignored_options=("house", "assets"),
    data_root=DataRoot("hm3d_root", HM3D_ROOT_ENV, "--hm3d-root", "HM3D folder"),
    check_scenes="fasteqa.sim.habitat:check_scenes",
    help="HM3D scenes in habitat-sim (installed with conda)",
)
