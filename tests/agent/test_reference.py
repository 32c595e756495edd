"""The reference preset (FAST-EQA's released code, point by point) and its behaviour switches."""

import math
from dataclasses import dataclass, field, replace
from types import SimpleNamespace

import numpy as np
import pytest
from agent_helpers import question_about

from fasteqa.agent import build_agent, build_policy
from fasteqa.agent.config import AgentConfig, MemoryConfig
from fasteqa.agent.exploration import Action, DoorwayFrontiers
from fasteqa.agent.local import heat_blob, room_goal
from fasteqa.agent.memory import BoundedMemory
from fasteqa.agent.policy import FastEQAPolicy
from fasteqa.agent.reference import DEVIATIONS, REFERENCE_OVERRIDES
from fasteqa.agent.registry import get_preset
from fasteqa.agent.stopping import stop_trigger
from fasteqa.agent.weighted_frontiers import ValueWeightedFrontiers
from fasteqa.config import FastEQAConfig
from fasteqa.errors import ConfigError
from fasteqa.mapping import Frontier
from fasteqa.perception.factory import build_perception
from fasteqa.records import ActionKind, StepType, StopDecision
from fasteqa.sim.procedural import ProceduralSimulator
from fasteqa.tables.suites import get_suites
from fasteqa.types import Observation, Pose

# Every point of the reference code that differs from our defaults (or is pinned), and its value.
REFERENCE = {
    "mapping.doorway_score_units": "voxels",
    "mapping.unexplored_weight": 3.0,
    "agent.doorway_commit": True,
    "mapping.doorway_delta_m": 0.5,
    "mapping.doorway_min_width_m": 0.0,
    "mapping.doorway_max_depth_m": None,
    "mapping.lintel_band_m": None,
    "mapping.min_doorway_cluster_cells": 1,
    "agent.doorway_leads_somewhere": False,
    "agent.room_prior_weight": 0.0,
    "agent.doorway_distance_weight": 0.0,
    "agent.frontier_fallback": "weighted",
    "agent.frontier_hysteresis": 0.0,
    "agent.heatmap_threshold": 0.75,
    "agent.heatmap_normalize": True,
    "agent.heatmap_morph_px": 10,
    "agent.heatmap_min_area_px": 500,
    "agent.heatmap_depth": "centroid",
    "agent.heatmap_inside_rule": False,
    "agent.look_min_gain_m2": 0.0,
    "agent.stop_query": "local",
    "mapping.integrate_max_depth_m": None,
    "mapping.truncation_voxels": 5,
    "mapping.walked_clearance_m": 0.0,
    "mapping.frontier_unknown": False,
    "mapping.explored_rows_fraction": 0.4,
    "mapping.explored_cols_fraction": 0.5,
    "agent.memory.dedup": False,
    "agent.blocked_retries": 1,
    "agent.explored_second_looks": 0,
    "perception.prompt_set": "reference",
    "agent.spin_views": 3,
    "agent.spin_counts_as_steps": True,
    "agent.budget_area": "bbox",
}


def value_at(config, dotted):
    obj = config
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


@pytest.mark.parametrize(("dotted", "expected"), sorted(REFERENCE.items()))
def test_reference_preset_pins_each_field(dotted, expected):
    assert value_at(get_preset("reference"), dotted) == expected


@pytest.mark.slow
def test_reference_table_is_the_preset_and_every_deviation_differs_from_the_default():
    assert REFERENCE_OVERRIDES == REFERENCE
    default = FastEQAConfig()
    for d in DEVIATIONS:
        assert value_at(default, d.field) != d.reference, d.field
        assert value_at(get_preset(d.preset), d.field) == d.reference
        others = [f for f in REFERENCE if f != d.field]
        assert all(value_at(get_preset(d.preset), f) == value_at(default, f) for f in others)


def test_deviations_suite_lists_one_row_per_field():
    (suite,) = get_suites("deviations")
    presets = [row.preset for row in suite.rows]
    assert presets[0] == "fast-eqa" and presets[-2:] == ["reference", "fbe"]
    assert presets[1:-2] == [d.preset for d in DEVIATIONS]
    assert len(set(presets)) == len(presets)


def test_dry_run_shows_every_reference_value(tmp_path, capsys):
    import json

    from fasteqa.cli import main

    bench = tmp_path / "b.jsonl"
    assert main(["bench", "generate", "--houses", "1", "--seed", "0", "--out", str(bench), "-q"]) == 0
    capsys.readouterr()
    argv = ["eval", "--benchmark", str(bench), "--out", str(tmp_path / "r"), "--preset", "reference"]
    assert main([*argv, "--dry-run"]) == 0
    out = capsys.readouterr().out
    resolved = json.loads(out[out.index("{") : out.rindex("}") + 1])
    for dotted, expected in REFERENCE.items():
        node = resolved
        for part in dotted.split("."):
            node = node[part]
        assert node == expected, dotted


@pytest.mark.parametrize(
    ("key", "bad"),
    [
        ("agent.stop_query", "always"),
        ("agent.frontier_fallback", "random"),
        ("agent.heatmap_depth", "mean"),
        ("agent.heatmap_morph_px", -1),
        ("agent.doorway_commit", "yes"),
        ("agent.memory.dedup", 1),
        ("mapping.doorway_score_units", "cm"),
        ("mapping.integrate_max_depth_m", 0.0),
        ("mapping.truncation_voxels", 2.5),
        ("mapping.walked_clearance_m", -0.1),
        ("mapping.frontier_unknown", "yes"),
        ("agent.look_min_gain_m2", -1.0),
        ("agent.frontier_hysteresis", -0.1),
        ("agent.frontier_hysteresis", 3.0),
    ],
)
def test_bad_switch_values_name_the_field(key, bad):
    with pytest.raises(ConfigError, match=key.split(".")[-1]):
        FastEQAConfig().with_overrides({key: bad})


# ----------------------------------------------------------------------------- doorway queue


@dataclass
class FakeMapper:
    doors: list
    visited: list = field(default_factory=list)

    def doorways(self):
        return sorted(self.doors, key=lambda f: -f.score)

    def frontiers(self):
        return []

    def is_visited(self, xy):
        return any(math.dist(xy, v) < 1.0 for v in self.visited)


def door(xy, score):
    return Frontier(xy, "doorway", 10, score, np.zeros((0, 2), np.int64))


def move_to(xy):
    return Action(ActionKind.MOVE, StepType.GLOBAL, xy, legs_xy=np.array([xy]), frontier_xy=xy)


@pytest.mark.parametrize("commit", [True, False])
def test_commitment_keeps_the_chosen_doorway_until_it_is_visited(commit):
    mapper = FakeMapper([door((5.0, 0.0), 2.0), door((0.0, 5.0), 1.0)])
    strategy = DoorwayFrontiers(commit=commit, leads_somewhere=False)
    first = next(iter(strategy.candidates(mapper)))
    assert first.center_xy == (5.0, 0.0)
    strategy.chosen(move_to(first.center_xy))
    mapper.doors = [door((5.0, 0.0), 1.0), door((0.0, 5.0), 3.0)]  # the other now ranks first
    nxt = next(iter(strategy.candidates(mapper)))
    assert nxt.center_xy == ((5.0, 0.0) if commit else (0.0, 5.0))
    strategy.chosen(move_to(nxt.center_xy))
    mapper.visited.append((5.0, 0.0))  # reached: the commitment ends
    assert next(iter(strategy.candidates(mapper))).center_xy == (0.0, 5.0)


@pytest.mark.parametrize(("weight", "first"), [(0.0, (9.0, 0.0)), (0.5, (1.0, 0.0))])
def test_doorway_distance_weight_takes_the_nearer_of_two_openings_alike(weight, first):
    # The far opening scores 0.3 more (the reference score rewards distance from visited places).
    mapper = FakeMapper([door((9.0, 0.0), 2.3), door((1.0, 0.0), 2.0)])
    strategy = DoorwayFrontiers(leads_somewhere=False, distance_weight=weight)
    strategy.here = (0.0, 0.0)
    assert next(iter(strategy.candidates(mapper))).center_xy == first
    # A large enough score difference still wins over the distance.
    mapper.doors = [door((9.0, 0.0), 3.0), door((1.0, 0.0), 2.0)]
    assert next(iter(strategy.candidates(mapper))).center_xy == (9.0, 0.0)


def test_the_policy_tells_the_doorway_strategy_where_the_agent_is(small_config):
    policy = build_policy(small_config, build_perception(small_config.perception))
    assert policy.strategy.distance_weight == small_config.agent.doorway_distance_weight == 0.5
    mapper = FakeMapper([])
    ctx = SimpleNamespace(pose=SimpleNamespace(x=2.0, y=3.0), mapper=mapper)
    policy._global(ctx)
    assert policy.strategy.here == (2.0, 3.0)


# ----------------------------------------------------------------------------- frontier fallback


@pytest.fixture(scope="module")
def sim(small_camera):
    s = ProceduralSimulator(5, assets="primitive", camera=small_camera)
    yield s
    s.close()


def test_weighted_fallback_is_seeded_per_episode_and_differs_from_the_scored_order(sim, small_config):
    perception = build_perception(small_config.perception)
    config = small_config.with_overrides({"agent.frontier_fallback": "weighted"})
    policy = build_policy(config, perception)
    assert isinstance(policy.strategy.fallback, ValueWeightedFrontiers)
    scored = small_config.with_overrides({"agent.frontier_fallback": "scored"})
    assert build_policy(scored, perception).strategy.fallback is None
    agent = build_agent(config.with_overrides({"agent.max_steps": 6}), perception)
    runs = []
    for _ in range(2):
        perception.bind_scene(sim.metadata)
        runs.append(agent.run(sim, question_about(sim, "bed", qid="fb").task()))
    poses = [[(round(s.pose.x, 3), round(s.pose.y, 3)) for s in r.steps] for r in runs]
    assert poses[0] == poses[1]  # same seed and question: the same draws
    fallback = agent.policy.strategy.fallback
    assert fallback.use_value is False  # the reference never fills the value map


# ----------------------------------------------------------------------------- room heatmap


def camera_obs(depth: np.ndarray) -> Observation:
    h, w = depth.shape
    f = (w / 2) / math.tan(math.radians(60))
    K = np.array([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], dtype=float)
    T[:3, 3] = [0.0, 0.0, 1.5]
    return Observation(
        rgb=np.zeros((h, w, 3), np.uint8), depth=depth.astype(np.float32), T_world_camera=T, K=K,
        pose=Pose(0.0, 0.0, 0.0),
    )


def synthetic_heatmap():
    """(120, 160): a 40x40 blob, a 3-pixel-wide stripe wider than the blob (removed by a 10x10
    opening) and a 20x20 square (under 500 px); values in [0.2, 0.4] (needs normalisation)."""
    heat = np.full((120, 160), 0.2, np.float32)
    heat[40:80, 100:140] = 0.4  # the room: 1600 px
    heat[5:8, 0:160] = 0.4  # thin stripe: 480 px ... but one long blob before the opening
    heat[90:110, 10:30] = 0.4  # 400 px
    heat[5:8, 0:160] += np.linspace(0, 1e-3, 160, dtype=np.float32)
    return heat


def test_heatmap_post_processing_keeps_the_room_blob():
    heat = synthetic_heatmap()
    assert heat_blob(heat, 0.75) is None  # not normalised: nothing reaches the threshold
    from fasteqa.agent.local import normalized

    norm = normalized(heat)
    assert norm.min() == 0.0 and norm.max() == pytest.approx(1.0)
    blob = heat_blob(norm, 0.75, morph_px=10, min_area_px=500)
    vs, us = np.nonzero(blob)
    assert (vs.min(), vs.max(), us.min(), us.max()) == (40, 79, 100, 139)
    # Without the opening the 3-pixel stripe joins nothing but is not the largest either; without
    # the area filter and the opening, a 400 px square survives as a separate blob.
    assert heat_blob(norm, 0.75, morph_px=0, min_area_px=500) is not None
    small = np.zeros_like(norm)
    small[90:110, 10:30] = 1.0
    assert heat_blob(small, 0.75, min_area_px=500) is None
    assert heat_blob(small, 0.75) is not None


def test_centroid_depth_against_median_depth():
    depth = np.full((120, 160), 2.0, np.float32)
    depth[40:80, 100:140] = 6.0
    depth[55:65, 115:125] = 3.0  # the centroid's own depth
    obs = camera_obs(depth)
    heat = np.zeros((120, 160), np.float32)
    heat[40:80, 100:140] = 1.0
    x_med, _ = room_goal(obs, heat, 0.75, morph_px=10, min_area_px=500, depth_at="median")
    x_cen, _ = room_goal(obs, heat, 0.75, morph_px=10, min_area_px=500, depth_at="centroid")
    assert x_med == pytest.approx(6.0, abs=1e-5) and x_cen == pytest.approx(3.0, abs=1e-5)
    depth[55:65, 115:125] = 0.0  # no valid depth at the centroid: no goal
    assert room_goal(camera_obs(depth), heat, 0.75, depth_at="centroid") is None


# ----------------------------------------------------------------------------- stop query


@dataclass
class AlwaysStop:
    asked: int = 0

    def should_stop(self, question, parsed, memory, current=None):
        self.asked += 1
        return StopDecision(True, "enough", None)


def run_with(sim, config, decider, qid="stop"):
    perception = build_perception(config.perception)
    decider.answer = perception.reasoner.answer
    perception.reasoner = decider
    agent = build_agent(config, perception)
    perception.bind_scene(sim.metadata)
    return agent.run(sim, question_about(sim, "bed", qid=qid).task())


def test_local_stop_query_asks_only_in_a_relevant_room(sim, small_config):
    config = small_config.with_overrides({"agent.stop_query": "local", "agent.max_steps": 40})
    decider = AlwaysStop()
    result = run_with(sim, config, decider)
    assert decider.asked <= 1
    if decider.asked:
        stop, before = result.steps[-1], result.steps[-2] if len(result.steps) > 1 else None
        assert stop.action == "stop" and set(stop.rooms_seen) & set(result.parsed.rooms)
        after_local = before is not None and before.step_type == StepType.LOCAL_SPIN
        assert stop.step_type in (StepType.SPIN, StepType.LOCAL_SPIN) or after_local
    memory_mode = run_with(sim, small_config.with_overrides({"agent.max_steps": 40}), AlwaysStop())
    assert memory_mode.stop_reason == "decider"


def test_local_stop_query_without_local_steps_asks_only_in_the_spin(sim, small_config):
    overrides = {"agent.max_steps": 10, "agent.local_relevance": False}
    local = AlwaysStop()
    result = run_with(sim, small_config.with_overrides({**overrides, "agent.stop_query": "local"}), local)
    memory = AlwaysStop()
    run_with(sim, small_config.with_overrides(overrides), memory)
    assert memory.asked == 1  # the memory rule asks (and the decider stops) early
    if local.asked:  # only a spin view that shows exactly one room, a relevant one
        stop = result.steps[-1]
        assert stop.step_type == StepType.SPIN and len(stop.rooms_seen) == 1
        assert stop.rooms_seen[0] in result.parsed.rooms
    else:
        assert result.stop_reason != "decider"


def test_post_local_step_asks_to_stop_in_local_mode_only():
    class Scripted:
        ask_stop_next = False  # LocalRelevance's: a look-around that ended without a turn

        def __init__(self, actions):
            self.actions = list(actions)

        def decide(self, ctx):
            return self.actions.pop(0)

        def observe(self, ctx):
            pass

        def reset(self):
            pass

        def sightings(self):
            return []

    spin = Action(ActionKind.TURN, StepType.LOCAL_SPIN, turn_rad=1.0, ask_stop=True)
    walk = Action(ActionKind.MOVE, StepType.LOCAL, (1.0, 0.0), legs_xy=np.array([[1.0, 0.0]]))
    for mode, expected in (("local", True), ("memory", False)):
        cfg = AgentConfig(stop_query=mode)
        policy = FastEQAPolicy(DoorwayFrontiers(), Scripted([spin, walk, walk]), cfg)
        ctx = SimpleNamespace(stop=stop_trigger(cfg))  # the episode's trigger, from the config
        asks = [policy.decide(ctx).ask_stop for _ in range(3)]
        assert asks == [True, expected, False]


# ----------------------------------------------------------------------------- memory


def test_dedup_switch_keeps_near_identical_views():
    def obs_at(x):
        o = camera_obs(np.full((12, 16), 2.0, np.float32))
        return replace(o, pose=Pose(x, 0.0, 0.0))

    for dedup, kept in ((True, 1), (False, 2)):
        memory = BoundedMemory(1, MemoryConfig(k=3, dedup=dedup))
        memory.update(0, obs_at(0.0), [0.5], 0.5)
        memory.update(1, obs_at(0.1), [0.6], 0.5)  # 0.1 m away, same heading
        assert len(memory) == kept


# ----------------------------------------------------------------------------- end to end


@pytest.mark.slow
def test_reference_preset_runs_end_to_end(tmp_path):
    from fasteqa import rundir
    from fasteqa.cli import main

    bench, out = tmp_path / "b.jsonl", tmp_path / "run"
    gen = ["bench", "generate", "--houses", "1", "--seed", "3", "--per-house", "2", "--out", str(bench), "-q"]
    assert main(gen) == 0
    cheap = ["--set", "camera.width=160", "--set", "camera.height=120", "--set", "agent.max_steps=12"]
    argv = ["eval", "--benchmark", str(bench), "--out", str(out), "--preset", "reference", "--quiet"]
    assert main([*argv, "--no-record", *cheap]) == 0
    rows = rundir.read_results(out / "results.jsonl")
    assert len(rows) == 2 and [r["error"] for r in rows] == [None, None]
    saved = (out / "config.json").read_text()
    assert '"stop_query": "local"' in saved and '"doorway_score_units": "voxels"' in saved
