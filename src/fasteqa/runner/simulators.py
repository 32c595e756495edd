"""Which simulator runs a benchmark's scenes, and where the agent starts in it.

Procedural benchmarks run in the procedural houses; the HM3D benchmarks (HM-EQA, MT-HM3D,
EXPRESS-Bench, A-EQA, OpenEQA) run in habitat-sim (``fasteqa.sim.habitat``) on an HM3D folder.
Which simulator a benchmark kind needs, whether its questions need a start pose, which simulators
need a data folder and how their scenes are checked all come from the registries
(``fasteqa.bench.registry``, ``fasteqa.sim.registry``).
``resolve_simulator`` turns the command-line choice into a ``SimulatorChoice`` (checked in the
parent process, so a wrong choice is one error line instead of one failed episode per question);
``check_scenes`` finds every scene before anything runs; the runner puts the agent at a
question's habitat start in a worker; ``with_house_generator`` runs procedural questions in the
houses of the generator version they were made in.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fasteqa.bench.registry import BENCHMARKS
from fasteqa.config import check_choice
from fasteqa.errors import ConfigError, SceneError
from fasteqa.registry import load_target
from fasteqa.sim.registry import SIMULATORS, SimulatorSpec, simulator_of_scene
from fasteqa.types import Question


def sim_kinds() -> tuple[str, ...]:
    """The registered simulator kinds (the --sim choices)."""
    return SIMULATORS.names()


def hm3d_benchmarks() -> tuple[str, ...]:
    """Benchmark kinds whose scenes are HM3D scenes (run in the habitat simulator)."""
    return tuple(b.name for b in BENCHMARKS if b.simulator == "habitat")


def __getattr__(name: str) -> Any:
    # SIM_KINDS and HM3D_BENCHMARKS are derived from the registries, plugin members included.
    if name == "SIM_KINDS":
        return sim_kinds()
    if name == "HM3D_BENCHMARKS":
        return hm3d_benchmarks()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclass(frozen=True)
class SimulatorChoice:
    """The simulator of a run. ``kind`` is part of the run's identity (config.json ``simulator``:
    a resume with another simulator is refused); ``hm3d_root`` is recorded but may change (the
    data moved)."""

    kind: str = "procedural"
    """A registered simulator (``fasteqa.sim.registry``): "procedural" (scene ids "procedural:SEED")
    or "habitat" (HM3D scenes in habitat-sim)."""
    hm3d_root: str | None = None
    """The data folder of a simulator that needs one: the HM3D folder holding the split folders for
    habitat (absolute once resolved)."""

    def __post_init__(self) -> None:
        check_choice("simulator", self.kind, sim_kinds())
        root = self.spec.data_root
        if root is not None and not self.hm3d_root:
            raise ConfigError(
                f"the {self.kind} simulator needs the {root.label}: pass {root.flag} DIR or set {root.env}"
            )
        if root is None and self.hm3d_root is not None:
            raise ConfigError(
                f"hm3d_root is only for the {_with_data_root()} simulator, got {self.hm3d_root!r}"
            )

    @property
    def spec(self) -> SimulatorSpec:
        return SIMULATORS.get(self.kind)

    def scene_spec(self, scene_id: str) -> str:
        """The ``make_simulator`` id of a question's scene: an id without a registered simulator's
        prefix (as the HM3D benchmarks write them) gets this simulator's."""
        if simulator_of_scene(scene_id) is not None:
            return scene_id
        return self.spec.prefix + scene_id

    def simulator_kwargs(self) -> dict[str, Any]:
        """Extra keyword arguments for ``make_simulator`` (the HM3D folder for habitat)."""
        root = self.spec.data_root
        return {root.option: self.hm3d_root} if root is not None else {}

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _with_data_root() -> str:
    return " / ".join(s.name for s in SIMULATORS if s.data_root is not None)


def default_kind(benchmark_kind: str) -> str:
    """The simulator that loads a benchmark kind's scenes (habitat for the HM3D benchmarks); for
    a scene kind of ``fasteqa run`` ("habitat"), that simulator; procedural otherwise."""
    if benchmark_kind in BENCHMARKS:
        return BENCHMARKS.get(benchmark_kind).simulator
    if benchmark_kind in SIMULATORS:
        return benchmark_kind
    return "procedural"


def _mismatch(name: str, kind: str, needed: str) -> str:
    """Why simulator ``kind`` cannot run what needs simulator ``needed``."""
    need, have = SIMULATORS.get(needed), SIMULATORS.get(kind)
    if needed != SimulatorChoice.kind:  # a benchmark with its own simulator
        flag = f" {need.data_root.flag} DIR" if need.data_root is not None else ""
        return (
            f"{name} needs {need.scenes} scenes, which the {kind} simulator cannot load: "
            f"pass --sim {needed}{flag}"
        )
    article = "an" if have.scenes[:1].upper() in "AEIOH" else "a"
    return (
        f"{name} is not {article} {have.scenes} benchmark or scene, so --sim {kind} cannot load it "
        f"(use --sim {needed}, the default)"
    )


def resolve_simulator(
    benchmark_kind: str,
    sim: str | None = None,
    hm3d_root: str | None = None,
    environ: Mapping[str, str] | None = None,
    what: str | None = None,
) -> SimulatorChoice:
    """The simulator for a benchmark of ``benchmark_kind`` ("procedural", "hm-eqa", ...; "habitat"
    for a ``habitat:SCENE`` of ``fasteqa run``). ``sim``: the --sim flag (None: the default for the
    benchmark); ``hm3d_root``: --hm3d-root (None: $FASTEQA_HM3D_ROOT). ``what`` names the benchmark
    in messages. Raises ConfigError for a simulator that cannot load the benchmark's scenes and
    SceneError for a missing or unusable HM3D folder."""
    env = os.environ if environ is None else environ
    name = what or benchmark_kind
    needed = default_kind(benchmark_kind)
    kind = sim or needed
    check_choice("simulator", kind, sim_kinds())
    if kind != needed:
        raise ConfigError(_mismatch(name, kind, needed))
    root_spec = SIMULATORS.get(kind).data_root
    if root_spec is None:
        if hm3d_root:
            raise ConfigError(f"--hm3d-root is only used with --sim {_with_data_root()}")
        return SimulatorChoice(kind)
    root = hm3d_root or env.get(root_spec.env)
    if not root:
        raise SceneError(
            f"{name} in {kind} needs the {root_spec.label}: pass {root_spec.flag} DIR or set {root_spec.env}"
        )
    path = Path(root).expanduser()
    if not path.is_dir():
        source = root_spec.flag if hm3d_root else root_spec.env
        raise SceneError(f"{root_spec.label} {root} ({source}) is not a directory")
    return SimulatorChoice(kind, str(path.resolve()))


def missing_start(question: Question) -> str | None:
    """Why a benchmark question cannot be placed (its kind needs a start pose and it has none),
    else None. Questions of ``fasteqa run`` (benchmark "procedural") may go without: the scene's
    default."""
    if question.habitat_start is not None or question.init_pose is not None:
        return None
    spec = BENCHMARKS.get(question.benchmark) if question.benchmark in BENCHMARKS else None
    if spec is None or not spec.needs_start_pose:
        return None
    hint = f" ({spec.start_hint})" if spec.start_hint else ""
    return (
        f"question {question.question_id!r} ({question.benchmark}) has no start pose in the "
        f"benchmark file{hint}"
    )


def check_scenes(choice: SimulatorChoice, questions: Iterable[Question]) -> None:
    """Run the simulator's scene check (its registry spec's ``check_scenes``; habitat: every scene
    exists under the HM3D folder and habitat-sim is importable) on the scenes of the questions that
    have a start. Raises SceneError or BackendNotInstalled; nothing to check for a simulator without
    one (procedural). Questions without a start are left to their episodes, whose rows say so."""
    target = choice.spec.check_scenes
    if target is None:
        return
    scene_ids = [q.scene_id for q in questions if missing_start(q) is None]
    load_target(target)(scene_ids, choice.hm3d_root or "")


def with_house_generator(config: Any, questions: Iterable[Question]) -> Any:
    """``config`` with ``house.generator_version`` at the version the benchmark's procedural
    questions were made in (their rows' ``generator``; 1 for rows without one), whatever it was:
    the ground truth of a file holds in its own houses only, and config.json then records the
    houses the run used. Unchanged for questions without a version (other benchmarks, ``fasteqa
    run``); ConfigError for a benchmark that mixes versions."""
    versions = sorted({q.generator for q in questions if q.generator is not None})
    if len(versions) > 1:
        raise ConfigError(
            f"the benchmark mixes questions of house generator versions {versions}: "
            "evaluate the questions of each version as a benchmark of its own"
        )
    if not versions or config.house.generator_version == versions[0]:
        return config
    return dataclasses.replace(config, house=dataclasses.replace(config.house, generator_version=versions[0]))
