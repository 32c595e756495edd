"""The simulator registry: built-in members, a toy member registered from a test module, the
derived choices of the runner, and the Simulator protocol's start placement."""

from __future__ import annotations

import importlib
import sys

import pytest

from fasteqa import registry as family_registry
from fasteqa.config import CameraConfig
from fasteqa.errors import ConfigError, SceneError
from fasteqa.runner import simulators as runner_sims
from fasteqa.sim import make_simulator, scene_kinds
from fasteqa.sim.base import check_simulator
from fasteqa.sim.procedural import ProceduralSimulator
from fasteqa.sim.registry import SIMULATORS
from fasteqa.types import HabitatStart, Pose, Question

SMALL = CameraConfig(width=64, height=48)


@pytest.fixture
def toy():
    """The toy simulator registered (by importing its module), unregistered afterwards."""
    module = importlib.import_module("toy_simulator")
    SIMULATORS.register(module.SPEC, replace=True)
    yield module
    SIMULATORS.unregister("toy")


def test_builtin_simulators():
    assert SIMULATORS.names()[:2] == ("procedural", "habitat")
    assert scene_kinds()[:2] == ("procedural:SEED", "habitat:SCENE")
    habitat = SIMULATORS.get("habitat")
    assert habitat.data_root is not None and habitat.data_root.env == "FASTEQA_HM3D_ROOT"
    assert SIMULATORS.get("procedural").data_root is None
    assert runner_sims.SIM_KINDS[:2] == ("procedural", "habitat")
    assert runner_sims.HM3D_BENCHMARKS == ("hm-eqa", "mt-hm3d", "express", "a-eqa", "open-eqa")


def test_unknown_scene_kind_is_one_clear_error():
    expected = r"unknown scene 'kitchen:3'; expected one of: procedural:SEED, habitat:SCENE"
    with pytest.raises(SceneError, match=expected):
        make_simulator("kitchen:3")
    with pytest.raises(ConfigError, match="unknown simulator 'kitchen'; valid: procedural, habitat"):
        runner_sims.SimulatorChoice("kitchen")


def test_toy_simulator_is_built_and_checked(toy):
    assert "toy:NAME" in scene_kinds()
    sim = make_simulator("toy:whatever", camera=SMALL, assets="furnished")  # assets: ignored
    assert isinstance(sim, toy.ToySimulator) and sim.scene_id == "toy:whatever"
    check_simulator(sim, n_moves=2)
    with pytest.raises(SceneError, match="unknown options"):
        make_simulator("toy:whatever", hm3d_root="/nowhere")
    with pytest.raises(SceneError, match="expected toy:NAME"):
        make_simulator("toy:")


def test_toy_simulator_in_the_runners_choices(toy):
    assert "toy" in runner_sims.SIM_KINDS
    choice = runner_sims.resolve_simulator("toy", environ={})
    assert choice == runner_sims.SimulatorChoice("toy") and choice.simulator_kwargs() == {}
    assert choice.scene_spec("whatever") == "toy:whatever"
    assert choice.scene_spec("procedural:2") == "procedural:2"  # already a registered kind
    q = Question("q1", "toy:house", "Where is the sofa?", benchmark="procedural")
    runner_sims.check_scenes(choice, [q])
    with pytest.raises(SceneError, match="toy scenes not found: toy:missing-1"):
        runner_sims.check_scenes(choice, [q, Question("q2", "toy:missing-1", "?")])
    with pytest.raises(ConfigError, match="not a toy benchmark or scene, so --sim toy cannot load it"):
        runner_sims.resolve_simulator("procedural", "toy", environ={})
    sim = make_simulator(choice.scene_spec("whatever"), camera=SMALL, **choice.simulator_kwargs())
    assert sim.prepare_start(q.init_pose, q.habitat_start) is None  # the scene's own start


def test_plugin_module_registers_through_the_environment(monkeypatch):
    SIMULATORS.unregister("toy")
    monkeypatch.delitem(sys.modules, "toy_simulator", raising=False)
    family_registry._plugins_loaded.discard("toy_simulator")
    monkeypatch.setenv(family_registry.PLUGINS_ENV, "toy_simulator")
    try:
        assert "toy" in SIMULATORS
        assert make_simulator("toy:plugin", camera=SMALL).scene_id == "toy:plugin"
    finally:
        SIMULATORS.unregister("toy")
        family_registry._plugins_loaded.discard("toy_simulator")


def test_procedural_prepare_start_returns_the_given_pose():
    sim = ProceduralSimulator(2, assets="primitive", camera=SMALL)
    pose = Pose(1.0, 2.0, 0.5)
    start = HabitatStart((1.0, 0.0, -2.0), (1.0, 0.0, 0.0, 0.0))
    assert sim.prepare_start(pose, None) is pose
    assert sim.prepare_start(None, None) is None
    assert sim.prepare_start(pose, start) is pose  # benchmark starts are for HM3D scenes
    assert sim.floor_height_m is None  # rows keep floor_height_m null for procedural houses


def test_hm3d_benchmark_questions_need_a_start():
    q = Question("q", "00800-X", "?", benchmark="open-eqa")
    assert "no start pose in the benchmark file (OpenEQA v0 gives none" in runner_sims.missing_start(q)
    placed = Question("q", "00800-X", "?", benchmark="a-eqa", init_pose=Pose(0, 0))
    assert runner_sims.missing_start(placed) is None
