"""In-room look-around toward what is still unseen (agent.look_min_gain_m2)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from fasteqa.agent.config import AgentConfig
from fasteqa.agent.exploration import Action
from fasteqa.agent.local import LocalRelevance
from fasteqa.agent.stopping import MemoryStop
from fasteqa.mapping import MappingConfig
from fasteqa.mapping.maps import Maps2D
from fasteqa.records import ActionKind, StepType
from fasteqa.types import Observation, Pose


def _ctx(explored: np.ndarray, yaw: float = 0.0):
    free = np.ones_like(explored)
    maps = Maps2D(~free, free, explored, free, free, origin=(0.0, 0.0), voxel_size_m=0.1)
    fx = 80 / math.tan(math.radians(60))  # 160 px wide, 120° field of view
    obs = Observation(np.zeros((120, 160, 3), np.uint8), np.ones((120, 160), np.float32), np.eye(4),
                      np.array([[fx, 0, 80], [0, fx, 60], [0, 0, 1.0]]), Pose(5.0, 5.0, yaw))
    mapper = SimpleNamespace(maps=maps, config=MappingConfig())
    pose = SimpleNamespace(x=5.0, y=5.0, yaw_rad=yaw)
    return SimpleNamespace(obs=obs, pose=pose, mapper=mapper, stop=MemoryStop())


def _local(**overrides) -> LocalRelevance:
    return LocalRelevance(heatmap=None, config=AgentConfig(**overrides))


def test_turns_face_the_unseen_side_and_stop_once_all_is_seen():
    explored = np.ones((100, 100), bool)
    explored[:, 60:] = False  # unseen: y > 6 m, on the agent's left
    local = _local()
    local._inside = "bedroom"
    first = local.decide(_ctx(explored))
    assert first.step_type == StepType.LOCAL_SPIN and first.ask_stop
    assert math.radians(30) < first.turn_rad < math.radians(150)
    # Everything in line of sight explored now: the look-around ends before its three turns.
    assert local.decide(_ctx(np.ones((100, 100), bool), yaw=first.turn_rad)) is None
    assert local.ask_stop_next  # the stop decider still sees the view the last turn showed


def test_no_turn_at_all_in_a_room_seen_all_round():
    local = _local()
    local._inside = "bedroom"
    assert local.decide(_ctx(np.ones((100, 100), bool))) is None
    assert local._spun_near("bedroom", (5.0, 5.0))  # the room counts as looked around
    assert local.ask_stop_next  # and the stop decider is asked all the same


def test_the_policy_asks_to_stop_on_the_step_a_look_around_was_skipped(small_config):
    from fasteqa.agent.policy import FastEQAPolicy, PlainFrontiers

    local = _local()
    policy = FastEQAPolicy(PlainFrontiers(), local, small_config.agent)
    policy._decide = lambda ctx: local.decide(ctx) or Action(ActionKind.TURN, "test", turn_rad=1.0)
    local._inside = "bedroom"
    action = policy.decide(_ctx(np.ones((100, 100), bool)))
    assert action.ask_stop and not local.ask_stop_next
    assert not policy.decide(_ctx(np.ones((100, 100), bool))).ask_stop  # once only


def test_zero_keeps_the_fixed_turns():
    local = _local(look_min_gain_m2=0.0, local_turn_deg=90.0, local_max_turns=3)
    local._inside = "bedroom"
    seen = np.ones((100, 100), bool)
    turns = [local.decide(_ctx(seen)) for _ in range(3)]
    assert [t.turn_rad for t in turns] == pytest.approx([math.pi / 2] * 3)
    assert local.decide(_ctx(seen)) is None
