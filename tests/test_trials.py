"""Trials that differ: a seeded start jitter per trial, the trial in the response-cache key and the
sampling seed, and trial 0 exactly as a run without trials."""

from __future__ import annotations

import dataclasses
import math

import pytest

from fasteqa.config import FastEQAConfig
from fasteqa.errors import ConfigError
from fasteqa.perception.cache import ResponseCache
from fasteqa.perception.config import NoiseConfig
from fasteqa.perception.factory import build_perception
from fasteqa.perception.semantic.backend import SemanticBackend
from fasteqa.runner.jobs import EpisodeJob, trial_seed
from fasteqa.runner.trials import trial_start
from fasteqa.runner.worker import release_cached, run_episode
from fasteqa.sim.procedural import ProceduralSimulator
from fasteqa.types import Pose, Question

CHEAP = {"camera.width": 96, "camera.height": 72, "agent.max_steps": 4, "agent.stop_check_min_score": 1.0}


@pytest.fixture(scope="module")
def sim():
    s = ProceduralSimulator(3, assets="primitive")
    yield s
    s.close()


def _start(sim) -> Pose:
    room = sim.metadata.rooms[0]
    x, y = room.center
    assert sim.is_navigable(x, y)
    return Pose(x, y, 0.5)


@pytest.mark.parametrize(
    "key, value, match",
    [
        ("trial_start_jitter_m", -0.1, r"trial_start_jitter_m must be in \[0.0, 5.0\], got -0.1"),
        ("trial_start_jitter_m", 9.0, r"trial_start_jitter_m must be in \[0.0, 5.0\], got 9.0"),
        ("trial_start_jitter_deg", 200.0, r"trial_start_jitter_deg must be in \[0.0, 180.0\], got 200.0"),
        ("trial_start_jitter_deg", "wide", "trial_start_jitter_deg must be a number, got 'wide'"),
    ],
)
def test_bad_jitter_values_are_rejected(key, value, match):
    with pytest.raises(ConfigError, match=match):
        FastEQAConfig().with_overrides({key: value})


def test_trial_starts_differ_and_trial_0_is_the_question_start(sim):
    pose = _start(sim)
    assert trial_start(sim, pose, "q1", 0, 0, 0.25, 30.0) == pose
    starts = [trial_start(sim, pose, "q1", t, trial_seed(0, t), 0.25, 30.0) for t in (1, 2, 3)]
    assert len({(p.x, p.y, p.yaw_rad) for p in starts}) == 3 and pose not in starts
    for p in starts:
        assert sim.is_navigable(p.x, p.y) and p.distance_to(pose) <= 0.25 + 1e-9
        assert abs(math.remainder(p.yaw_rad - pose.yaw_rad, 2 * math.pi)) <= math.radians(30) + 1e-9
    # Seeded: the same trial of the same question starts at the same place; another question not.
    assert trial_start(sim, pose, "q1", 2, trial_seed(0, 2), 0.25, 30.0) == starts[1]
    assert trial_start(sim, pose, "q2", 2, trial_seed(0, 2), 0.25, 30.0) != starts[1]
    assert trial_start(sim, pose, "q1", 2, 2, 0.0, 0.0) == pose  # jitter switched off
    assert trial_start(sim, None, "q1", 2, 2, 0.25, 30.0) is None  # the simulator's default start


def test_cache_keys_differ_by_trial_and_trial_0_keeps_the_old_key():
    base = dict(role="reasoner", model="m", prompt="p", image_hashes=("a",), params={"temperature": 0})
    old = ResponseCache.key(**base)
    assert ResponseCache.key(**base, trial=0) == old
    assert len({old, ResponseCache.key(**base, trial=1), ResponseCache.key(**base, trial=2)}) == 3


def test_semantic_noise_is_drawn_per_trial():
    backend = SemanticBackend(noise=NoiseConfig(miss_rate=0.3, seed=4))
    backend.set_trial(0)
    assert backend._binding.noise.seed == 4
    backend.set_trial(2)
    assert backend._binding.noise.seed == 6 and backend.noise_config.seed == 4


def test_perception_bundle_tells_its_backends_and_rejects_bad_trials():
    perception = build_perception(FastEQAConfig().perception)
    perception.set_trial(3)
    assert perception.room_classifier._binding.noise.seed == 3
    with pytest.raises(ValueError, match="trial must be an integer >= 0, got -1"):
        perception.set_trial(-1)


def _job(question, trial, config) -> EpisodeJob:
    return EpisodeJob(question, trial, trial_seed(config.seed, trial), config, None)


def test_trials_of_an_episode_are_samples_and_trial_0_is_unchanged(sim):
    config = FastEQAConfig().with_overrides(CHEAP)
    start = _start(sim)
    q = Question("t1", "procedural:3", "Where is the bed?", ("kitchen", "bedroom"), "B", "location",
                 init_pose=start)  # fmt: skip
    try:
        rows = [run_episode(_job(q, t, config)) for t in (0, 1, 2)]
        still = run_episode(_job(q, 0, dataclasses.replace(config, trial_start_jitter_m=0.0,
                                                           trial_start_jitter_deg=0.0)))  # fmt: skip
    finally:
        release_cached()
    assert all(r["error"] is None for r in rows)
    first = [r["start_pose"] for r in rows]
    assert first[0] == {"x": round(start.x, 4), "y": round(start.y, 4), "yaw": round(start.yaw_rad, 5)}
    assert len({(p["x"], p["y"], p["yaw"]) for p in first}) == 3
    assert [r["seed"] for r in rows] == [0, 1, 2]
    # Trial 0 does not depend on the jitter settings: it is the run without trials.
    keep = ("start_pose", "steps", "frames", "path_length_m", "prediction", "stop_reason")
    assert {k: rows[0][k] for k in keep} == {k: still[k] for k in keep}
