"""A toy exploration policy, registered with one call: turn a quarter turn, then walk up to 1 m
along the plan to the best frontier, alternately."""

from __future__ import annotations

import math

from fasteqa.agent.exploration import move_along
from fasteqa.agent.policy import Action, BasePolicy
from fasteqa.agent.registry import register_policy
from fasteqa.records import ActionKind


class TurnAndStep(BasePolicy):
    """BasePolicy gives the members it does not write (observe, spin_view) no-op defaults."""

    name = "turn-and-step"
    explores = True

    def __init__(self):
        self.turn = True

    def reset(self, task, seed):
        self.turn = True

    def decide(self, ctx):
        self.turn = not self.turn
        frontiers = ctx.mapper.frontiers()
        path = ctx.mapper.plan((ctx.pose.x, ctx.pose.y), frontiers[0].center_xy) if frontiers else None
        if self.turn or path is None:
            return Action(ActionKind.TURN, "toy-turn", turn_rad=math.pi / 2)
        return move_along(path, 1.0, "toy-step")


def build(config, perception):
    return TurnAndStep()


register_policy("turn-and-step", "toy_policy:build", "toy: turn, step, turn, step", replace=True)
