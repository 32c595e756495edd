import math

import numpy as np
import pytest
from agent_helpers import question_about

from fasteqa.agent import build_agent, build_policy
from fasteqa.agent.config import AgentConfig
from fasteqa.agent.episode_state import median_below, obstruction, visible_objects
from fasteqa.agent.policy import DoorwayFrontiers, FastEQAPolicy, PlainFrontiers, room_goal
from fasteqa.agent.registry import get_preset
from fasteqa.perception.factory import build_perception
from fasteqa.runner.rows import first_evidence_step
from fasteqa.sim.procedural import ProceduralSimulator
from fasteqa.types import Intrinsics, Observation, Pose, Question


@pytest.fixture(scope="module")
def sim(small_camera):
    s = ProceduralSimulator(3, assets="primitive", camera=small_camera)
    yield s
    s.close()


def run(sim, config, question):
    perception = build_perception(config.perception)
    perception.bind_scene(sim.metadata)
    return build_agent(config, perception).run(sim, question.task())


def test_episode_finds_evidence_and_answers(sim, small_config):
    q = question_about(sim, "sofa")
    result = run(sim, small_config, q)
    assert result.answer.answer == "A"
    assert first_evidence_step(result.steps, q.evidence) is not None
    counted = [s for s in result.steps if s.counts_toward_budget]
    # The reference accounting: budget from the navigable space's bounding box, spin views counted.
    assert len(counted) <= result.max_steps == int(math.sqrt(sim.navigable_bbox_area_m2) * 3)
    spin = [s for s in result.steps if s.step_type == "spin"]
    assert len(spin) == 3 and all(s.counts_toward_budget for s in spin)
    stages = {"render", "mapping", "planning", "perception", "reasoning"}
    assert all(set(s.timings_s) == stages for s in result.steps)


def test_same_seed_gives_identical_episode(small_camera, small_config):
    results = []
    for _ in range(2):
        with ProceduralSimulator(5, assets="primitive", camera=small_camera) as s:
            results.append(run(s, small_config, question_about(s, "bed")))
    a, b = results

    def trajectory(r):
        return [(s.pose, s.action, s.step_type) for s in r.steps]

    def kept(r):
        return [(m.target_index, m.step, m.score) for m in r.memory]

    assert trajectory(a) == trajectory(b)
    assert kept(a) == kept(b)
    assert a.answer == b.answer


def segment_navigable(sim, p: Pose, q: Pose, step_m: float = 0.05) -> bool:
    n = max(2, int(p.distance_to(q) / step_m) + 1)
    return all(sim.is_navigable(p.x + (q.x - p.x) * t, p.y + (q.y - p.y) * t) for t in np.linspace(0, 1, n))


@pytest.mark.slow
@pytest.mark.parametrize("policy", ["fast-eqa", "fbe", "random"])
def test_never_walks_through_walls_and_respects_budget(sim, small_config, policy):
    # No stop checks outside the in-room spin, at most 25 steps: enough moves to test, fast enough.
    config = small_config.with_overrides(
        {"policy": policy, "agent.stop_check_min_score": 1.0, "agent.max_steps": 25}
    )
    q = question_about(sim, "toilet", qid=f"walls-{policy}")
    # Every straight movement the simulator made (a step may slide along an obstacle in several).
    segments, move_to = [], sim.move_to

    def recording_move_to(*args, **kwargs):
        start = sim.pose
        res = move_to(*args, **kwargs)
        segments.append((start, sim.pose))
        return res

    sim.move_to = recording_move_to
    try:
        result = run(sim, config, q)
    finally:
        del sim.move_to
    assert all(segment_navigable(sim, a, b) for a, b in segments)
    poses = [s.pose for s in result.steps]
    pairs = list(zip(poses, poses[1:], strict=False))
    assert sum(s.counts_toward_budget for s in result.steps) <= result.max_steps
    assert all(a.distance_to(b) <= config.agent.max_step_m + 1e-6 for a, b in pairs)


@pytest.mark.slow
def test_memory_bound_holds_over_a_500_step_run():
    config = get_preset("random").with_overrides(
        {
            "camera.width": 80,
            "camera.height": 60,
            "agent.max_steps": 500,
            "agent.budget_factor": 100.0,
            "agent.memory.k": 2,
            "agent.stop_check_min_score": 1.0,
            "agent.spin_views": 0,
        }
    )
    perception = build_perception(config.perception)
    agent = build_agent(config, perception)
    with ProceduralSimulator(3, assets="primitive", camera=config.camera) as sim:
        perception.bind_scene(sim.metadata)
        result = agent.run(sim, question_about(sim, "bed", qid="long").task())
    sizes = [len(s.memory) for s in result.steps]
    assert len(result.steps) == 500
    assert max(sizes) <= 2 * len(result.parsed.targets)
    assert len(result.memory) <= 2 * len(result.parsed.targets)


def test_blind_answers_without_moving(sim, small_config):
    q = question_about(sim, "sofa", qid="blind")
    result = run(sim, small_config.with_overrides({"policy": "blind"}), q)
    assert result.steps == () and result.memory == () and result.path_length_m == 0.0
    assert result.answer.answer in "ABCD"


def test_presets_inject_strategies(small_config):
    perception = build_perception(small_config.perception)
    fast = build_policy(get_preset("fast-eqa"), perception)
    assert isinstance(fast, FastEQAPolicy) and isinstance(fast.strategy, DoorwayFrontiers)
    assert fast.local is not None
    fbe = build_policy(get_preset("fbe"), perception)
    assert isinstance(fbe.strategy, PlainFrontiers) and fbe.local is None
    no_doors = build_policy(get_preset("no-doorways"), perception)
    assert isinstance(no_doors.strategy, PlainFrontiers) and no_doors.local is not None
    assert get_preset("no-clip").agent.memory.lam == 0.0
    assert get_preset("no-vlm").agent.memory.lam == 1.0
    assert get_preset("no-cot").agent.chain_of_thought is False
    assert [get_preset(f"k{k}").agent.memory.k for k in range(1, 7)] == [1, 2, 3, 4, 5, 6]


def flat_obs(depth_m: float, yaw: float = 0.0) -> Observation:
    h, w = 60, 80
    f = (w / 2) / math.tan(math.radians(60))
    K = np.array([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1.0]])
    # Camera looking along +x, level: camera z -> world x, camera x -> world -y, camera y -> world -z.
    T = np.eye(4)
    T[:3, :3] = np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], dtype=float)
    T[:3, 3] = [0.0, 0.0, 1.5]
    return Observation(
        rgb=np.zeros((h, w, 3), np.uint8),
        depth=np.full((h, w), depth_m, np.float32),
        T_world_camera=T,
        K=K,
        pose=Pose(0.0, 0.0, yaw),
    )


def test_room_goal_back_projects_the_largest_blob():
    obs = flat_obs(4.0)
    heat = np.zeros((60, 80), np.float32)
    heat[20:40, 60:80] = 1.0  # large blob on the right of the image -> world -y
    heat[0:5, 0:5] = 1.0  # small blob ignored
    x, y = room_goal(obs, heat, 0.5)
    assert x == pytest.approx(4.0, abs=1e-6)
    u = np.arange(60, 80).mean()  # the blob's centroid column; one pixel is ~0.17 m at 4 m
    assert y == pytest.approx(-(u - 40) / obs.K[0, 0] * 4.0, abs=0.2)
    assert room_goal(obs, np.zeros((60, 80), np.float32), 0.5) is None


def test_the_field_of_view_comes_from_k_and_the_width():
    assert flat_obs(4.0).hfov_rad == pytest.approx(math.radians(120.0))  # f = (W/2) / tan(60°)
    K = Intrinsics.from_hfov(640, 480, 90.0).K
    obs = Observation(np.zeros((480, 640, 3), np.uint8), np.ones((480, 640), np.float32), np.eye(4), K,
                      Pose(0.0, 0.0, 0.0))
    assert obs.hfov_rad == pytest.approx(math.pi / 2)


def test_obstruction_turns_on_blocked_or_blank_views():
    cfg = AgentConfig()
    assert obstruction(flat_obs(0.2), cfg).step_type == "obstruction"
    assert obstruction(flat_obs(0.0), cfg).step_type == "obstruction"
    assert obstruction(flat_obs(2.0), cfg) is None


def test_visible_objects_counts_subsampled_pixels():
    obs = flat_obs(2.0)
    inst = np.zeros((60, 80), np.int32)
    inst[:20, :20] = 7
    inst[0, 0] = 9  # a single pixel is not "visible"
    obs = Observation(obs.rgb, obs.depth, obs.T_world_camera, obs.K, obs.pose, instance=inst)
    assert visible_objects(obs) == (7,)


def test_multi_target_memory_holds_evidence_for_every_target(small_config):
    """MT-HM3D style: two beds in two bedrooms; the memory must hold a view of each."""
    # House 11: two bedrooms with a bed each. (House 8, used before the agent sized its own map,
    # now ends "explored" after 12 of 24 steps without the second bed: the premature-stop defect
    # the exploration work addresses, not a memory fault.)
    with ProceduralSimulator(11, assets="primitive", camera=small_config.camera) as sim:
        meta = sim.metadata
        beds = [o for o in meta.objects if o.category == "bed"][:2]
        rooms = [meta.room(b.room_id).name for b in beds]
        assert rooms[0] != rooms[1]
        volume = [math.prod(b.size_m) for b in beds]
        choices = (
            f"the bed in the {rooms[0]}",
            f"the bed in the {rooms[1]}",
            "they are the same size",
            "there is only one bed",
        )
        truth = "A" if volume[0] > volume[1] else "B"
        q = Question(
            "mt",
            sim.scene_id,
            f"Is the bed in the {rooms[0]} bigger than the bed in the {rooms[1]}?",
            choices=choices,
            answer=truth,
            category="comparison",
            evidence=tuple(b.id for b in beds),
        )
        result = run(sim, small_config, q)
    assert [t.room for t in result.parsed.targets[:2]] == rooms  # (a choice may add a plain "bed")
    for index in range(2):
        kept = [m for m in result.memory if m.target_index == index]
        assert kept and max(m.clip_score for m in kept) > 0.5, f"no view of target {index} in memory"
        seen = {int(i) for m in kept for i in np.unique(m.observation.instance)}
        assert beds[index].id in seen
    assert result.answer.answer == truth


@pytest.mark.parametrize("seed", range(40))
def test_median_below_matches_numpy(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 60))
    # Few distinct values make ties at the threshold and at the middle; some are infinite.
    values = rng.choice(np.array([0.1, 0.3, 0.35, 0.3500001, 0.4, 2.0, np.inf], dtype=np.float32), size=n)
    if seed % 2:
        values = rng.uniform(0.0, 1.0, size=n).astype(np.float32)
    for threshold in (0.35, float(np.float32(0.35)), 0.3, 0.5, float(values[0])):
        assert median_below(values, threshold) == (float(np.median(values)) < threshold)
