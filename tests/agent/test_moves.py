"""How a move's outcome changes the goals: walked floor, straight tries that hit something."""

from __future__ import annotations

import numpy as np

from fasteqa.agent.agent import Agent
from fasteqa.agent.exploration import Action
from fasteqa.agent.policy import BasePolicy
from fasteqa.perception.factory import build_perception
from fasteqa.records import ActionKind, StepType
from fasteqa.sim.procedural import ProceduralSimulator
from fasteqa.types import EpisodeTask, Pose

START = Pose(7.347, 7.588, 0.0)  # house 0's bedroom; straight south is a wall, with a slide along it
GOAL = (7.05, 4.05)  # the hallway behind that wall


class StraightTry(BasePolicy):
    """Tries the straight detached-floor move to GOAL once, then notes what the map says of it."""

    name, explores = "straight-try", True

    def __init__(self):
        self.tries, self.dropped, self.walked = 0, None, None

    def reset(self, task, seed):
        self.tries = 0

    def decide(self, ctx):
        if self.tries == 0:
            self.tries = 1
            return Action(ActionKind.MOVE, StepType.FRONTIER, GOAL, legs_xy=np.array([GOAL]),
                          frontier_xy=GOAL, drop_on_block_m=1.0)
        self.dropped = ctx.mapper.is_visited(GOAL)
        self.walked = ctx.mapper.maps.reachable[ctx.mapper.to_cell((START.x, START.y - 0.4))]
        self.end = (ctx.pose.x, ctx.pose.y)
        return Action(ActionKind.DONE, StepType.EXPLORED)


def test_a_straight_try_that_slides_along_a_wall_drops_its_goal(small_config):
    policy = StraightTry()
    agent = Agent(policy, build_perception(small_config.perception), small_config.agent,
                  small_config.mapping)
    with ProceduralSimulator(0, assets="primitive", camera=small_config.camera) as sim:
        agent.perception.bind_scene(sim.metadata)
        agent.run(sim, EpisodeTask("try", sim.scene_id, "Is there a unicorn?", None, START))
    moved = float(np.hypot(policy.end[0] - START.x, policy.end[1] - START.y))
    assert moved >= 0.1  # it got somewhere (not "blocked with little progress")...
    assert policy.end[1] > GOAL[1] + 1.0  # ...but hit the wall: the goal is dropped
    assert policy.dropped
    assert policy.walked  # the floor it crossed is traversable in its map
