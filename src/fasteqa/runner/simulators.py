"""Which simulator runs a benchmark's scenes, and where the agent starts in it (issue 8).

Procedural benchmarks run in the procedural houses; the HM3D benchmarks (HM-EQA, MT-HM3D,
EXPRESS-Bench, A-EQA, OpenEQA) run in habitat-sim (``fasteqa.sim.habitat``) on an HM3D folder.
``resolve_simulator`` turns the command-line choice into a ``SimulatorChoice`` (checked in the
parent process, so a wrong choice is one error line instead of one failed episode per question);
``check_scenes`` finds every scene before anything runs; ``place_agent`` puts the agent at a
question's habitat start in a worker.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fasteqa.config import check_choice
from fasteqa.errors import ConfigError, SceneError
from fasteqa.sim import HM3D_ROOT_ENV
from fasteqa.types import Question

SIM_KINDS = ("procedural", "habitat")
# Benchmark kinds (``fasteqa.bench.parse_spec``) whose scenes are HM3D scenes.
HM3D_BENCHMARKS = ("hm-eqa", "mt-hm3d", "express", "a-eqa", "open-eqa")


@dataclass(frozen=True)
class SimulatorChoice:
    """The simulator of a run. ``kind`` is part of the run's identity (config.json ``simulator``:
    a resume with another simulator is refused); ``hm3d_root`` is recorded but may change (the
    data moved)."""

    kind: str = "procedural"
    """"procedural" (scene ids "procedural:SEED") or "habitat" (HM3D scenes in habitat-sim)."""
    hm3d_root: str | None = None
    """The HM3D folder holding the split folders (habitat only; absolute once resolved)."""

    def __post_init__(self) -> None:
        check_choice("simulator", self.kind, SIM_KINDS)
        if self.kind == "habitat" and not self.hm3d_root:
            raise ConfigError(
                f"the habitat simulator needs the HM3D folder: pass --hm3d-root DIR or set {HM3D_ROOT_ENV}"
            )
        if self.kind == "procedural" and self.hm3d_root is not None:
            raise ConfigError(f"hm3d_root is only for the habitat simulator, got {self.hm3d_root!r}")

    def scene_spec(self, scene_id: str) -> str:
        """The ``make_simulator`` id of a question's scene: habitat scenes get "habitat:"."""
        if self.kind == "habitat" and not scene_id.startswith("habitat:"):
            return "habitat:" + scene_id
        return scene_id

    def simulator_kwargs(self) -> dict[str, Any]:
        """Extra keyword arguments for ``make_simulator`` (the HM3D folder for habitat)."""
        return {"hm3d_root": self.hm3d_root} if self.kind == "habitat" else {}

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def default_kind(benchmark_kind: str) -> str:
    """habitat for the HM3D benchmarks, procedural otherwise."""
    return "habitat" if benchmark_kind in HM3D_BENCHMARKS else "procedural"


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
    kind = sim or ("habitat" if benchmark_kind == "habitat" else default_kind(benchmark_kind))
    check_choice("simulator", kind, SIM_KINDS)
    hm3d = benchmark_kind in HM3D_BENCHMARKS or benchmark_kind == "habitat"
    if hm3d and kind != "habitat":
        raise ConfigError(
            f"{name} needs HM3D scenes, which the {kind} simulator cannot load: "
            "pass --sim habitat --hm3d-root DIR"
        )
    if not hm3d and kind == "habitat":
        raise ConfigError(
            f"{name} is not an HM3D benchmark or scene, so --sim habitat cannot load it "
            "(use --sim procedural, the default)"
        )
    if kind == "procedural":
        if hm3d_root:
            raise ConfigError("--hm3d-root is only used with --sim habitat")
        return SimulatorChoice("procedural")
    root = hm3d_root or env.get(HM3D_ROOT_ENV)
    if not root:
        raise SceneError(
            f"{name} in habitat needs the HM3D folder: pass --hm3d-root DIR or set {HM3D_ROOT_ENV}"
        )
    path = Path(root).expanduser()
    if not path.is_dir():
        source = "--hm3d-root" if hm3d_root else HM3D_ROOT_ENV
        raise SceneError(f"HM3D folder {root} ({source}) is not a directory")
    return SimulatorChoice("habitat", str(path.resolve()))


def missing_start(question: Question) -> str | None:
    """Why a benchmark question cannot be placed in habitat (it has no start pose), else None.
    Questions of ``fasteqa run`` (benchmark "procedural") may go without: the scene's default."""
    if question.habitat_start is not None or question.init_pose is not None:
        return None
    if question.benchmark not in HM3D_BENCHMARKS:
        return None
    hint = ""
    if question.benchmark == "open-eqa":
        hint = " (OpenEQA v0 gives none: use the a-eqa: questions, which do)"
    return (
        f"question {question.question_id!r} ({question.benchmark}) has no start pose in the "
        f"benchmark file{hint}"
    )


def check_scenes(choice: SimulatorChoice, questions: Iterable[Question]) -> None:
    """For habitat: the scene of every question that has a start exists under the HM3D folder, and
    habitat-sim is importable. Raises the SceneError of the first missing scene (with the count
    of the others), or BackendNotInstalled. Nothing to check for the procedural simulator.
    Questions without a start are left to their episodes, whose rows say so."""
    if choice.kind != "habitat":
        return
    from fasteqa.sim.habitat import _import_habitat_sim, resolve_hm3d_scene

    unique = list(dict.fromkeys(q.scene_id for q in questions if missing_start(q) is None))
    missing: list[SceneError] = []
    for scene_id in unique:
        try:
            resolve_hm3d_scene(scene_id, choice.hm3d_root or "")
        except SceneError as e:
            missing.append(e)
    if missing:
        more = ""
        if len(missing) > 1:
            more = f" ({len(missing) - 1} more of the {len(unique)} scenes are missing too)"
        raise SceneError(f"{missing[0]}{more}") from missing[0]
    _import_habitat_sim()


def place_agent(sim: Any, question: Question) -> Question:
    """Put the agent at the question's start and return the question the agent should run.

    A habitat simulator (one with ``reset_to_habitat_start``) is moved to the question's
    ``habitat_start`` (which also selects the storey); the returned question's ``init_pose`` is
    that pose in our frame, so the agent's own ``reset(init_pose)`` keeps it and the storey.
    A benchmark question without a start raises SceneError (its episode's row says so); a question
    of ``fasteqa run`` without one starts at ``--start`` or the scene's default start. Other
    simulators get the question unchanged.
    """
    reset_to_start = getattr(sim, "reset_to_habitat_start", None)
    if reset_to_start is None:
        return question
    reason = missing_start(question)
    if reason is not None:
        raise SceneError(reason)
    if question.habitat_start is not None:
        reset_to_start(question.habitat_start)
        return dataclasses.replace(question, init_pose=sim.pose)
    return question
