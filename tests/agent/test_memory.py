import math

import numpy as np
import pytest

from fasteqa.agent.config import MemoryConfig
from fasteqa.agent.memory import BoundedMemory, MemoryScorer
from fasteqa.errors import ConfigError
from fasteqa.types import Observation, Pose


def make_obs(x: float, y: float = 0.0, yaw: float = 0.0, size: int = 16) -> Observation:
    return Observation(
        rgb=np.full((size, size, 3), int(x * 10) % 255, np.uint8),
        depth=np.ones((size, size), np.float32),
        T_world_camera=np.eye(4),
        K=np.array([[8.0, 0, 8], [0, 8.0, 8], [0, 0, 1]]),
        pose=Pose(x, y, yaw),
        instance=np.zeros((size, size), np.int32),
    )


def test_scorer_mixes_with_lambda():
    assert MemoryScorer(0.7)(1.0, 0.0) == pytest.approx(0.7)
    assert MemoryScorer(0.7)(0.0, 1.0) == pytest.approx(0.3)
    assert MemoryScorer(0.0)(0.9, 0.2) == pytest.approx(0.2)
    assert MemoryScorer(1.0)(0.9, 0.2) == pytest.approx(0.9)


def test_keeps_top_k_per_target_and_stays_bounded():
    mem = BoundedMemory(2, MemoryConfig(k=3, lam=1.0, downsample=2))
    rng = np.random.default_rng(0)
    best = [[], []]
    for step in range(500):
        clip = rng.random(2)
        mem.update(step, make_obs(step * 1.0), clip, 0.0)
        for m in range(2):
            best[m].append(clip[m])
        assert len(mem) <= mem.capacity == 6
    for m in range(2):
        kept = [it.score for it in mem.items(m)]
        assert kept == pytest.approx(sorted(best[m], reverse=True)[:3])
    # stored at reduced size
    assert mem.items(0)[0].observation.rgb.shape == (8, 8, 3)


def test_near_identical_views_are_deduplicated():
    mem = BoundedMemory(1, MemoryConfig(k=3, lam=1.0))
    mem.update(0, make_obs(0.0), [0.5], 0.0)
    mem.update(1, make_obs(0.1, yaw=math.radians(5)), [0.6], 0.0)  # same place, better: replaces
    mem.update(2, make_obs(0.2, yaw=math.radians(10)), [0.4], 0.0)  # same place, worse: dropped
    mem.update(3, make_obs(5.0), [0.3], 0.0)  # elsewhere: kept
    assert [it.step for it in mem.items(0)] == [1, 3]


def test_views_are_unique_per_step():
    mem = BoundedMemory(2, MemoryConfig(k=2, lam=0.5))
    mem.update(0, make_obs(0.0), [0.9, 0.8], 0.5)
    mem.update(1, make_obs(3.0), [0.1, 0.95], 0.5)
    assert [v.step for v in mem.views()] == [0, 1]
    assert len(mem.items()) == 4


@pytest.mark.parametrize(
    "kwargs, match", [({"k": 0}, "k must be"), ({"lam": 1.5}, "lam"), ({"downsample": 0}, "downsample")]
)
def test_memory_config_rejects_bad_values(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        MemoryConfig(**kwargs)
