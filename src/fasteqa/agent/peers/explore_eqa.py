"""Explore-EQA as a baseline policy (Ren et al. 2024, "Explore until Confident").

Frontier-based exploration in which each frontier is weighted by a semantic value map. What fills
the map is ``agent.explore_eqa.values``: ``prompt_points`` (Explore-EQA's own: lettered points
toward the reachable frontiers are drawn on each view, the ``chooser`` role picks one (LSV) and a
"worth exploring" p(yes) scales them (GSV), written on 1 m discs where the points lie;
``prompt_points.py``) or ``projection`` (each view's p("yes") from ``question_relevance``
projected onto the map cells the view sees; what this baseline did before it had prompt points).
Either way the values accumulate as a running mean per cell (``mapping.value_map``). A frontier's
weight multiplies
exp(term / temperature) factors for the unexplored and free space ahead of it, the smoothed value
at it and ahead of it, and its distance; the next frontier is sampled with probability
proportional to its weight (seeded per episode) and kept until reached. The agent asks the stop
decider every step and stops when its confidence reaches ``stop_confidence``.

What happens when no frontier is left (look around, unseen space, second looks) is the same as
for fast-eqa and fbe: ``FastEQAPolicy`` with this strategy and no local relevance step.

One step is one waypoint (at most ``agent.max_step_m``, 3 m, along the planned path) or a turn, and
one view integrated. Model calls per step with prompt points, as Explore-EQA's 4 single-token
scorings (answer, confidence, LSV, GSV): question relevance (the loop's only per-view role,
``agent.explore_eqa.view_roles``: the memory keeps the views of highest p(yes), from which the
reasoner answers at the end), the stop decider (its confidence), and on a view with at least two
prompt points one chooser call (LSV) and one more question-relevance call (GSV).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from fasteqa.agent.exploration import Action, StepContext
from fasteqa.agent.peers.explore_eqa_config import ExploreEQAConfig
from fasteqa.agent.peers.prompt_points import PromptPointValues, ScoredPoints
from fasteqa.agent.policy import BasePolicy, FastEQAPolicy
from fasteqa.agent.weighted_frontiers import (  # noqa: F401 - re-exported
    ValueWeightedFrontiers,
    frontier_log_weights,
    normal_into_unexplored,
    ray_cells,
    sample_order,
)
from fasteqa.mapping.value_map import ValueMap, view_cells
from fasteqa.perception.shared.prompt_sets import PromptSet
from fasteqa.records import ActionKind
from fasteqa.types import EpisodeTask

if TYPE_CHECKING:
    from fasteqa.config import FastEQAConfig
    from fasteqa.perception.base import Perception


@dataclass
class ExploreEQAPolicy(BasePolicy):
    """Explore-EQA: value-map-weighted frontier sampling, confidence stopping (module docstring)."""

    base: FastEQAPolicy
    strategy: ValueWeightedFrontiers
    values: ValueMap
    config: ExploreEQAConfig
    name: str = "explore-eqa"
    explores: bool = True
    senses: bool | tuple[str, ...] = ("question_relevance",)
    """The per-view roles the loop runs (``agent.explore_eqa.view_roles``)."""
    rng: np.random.Generator = field(default_factory=np.random.default_rng)
    points: PromptPointValues | None = None
    """The prompt points (``values`` = ``prompt_points``); None: p(yes) projection."""
    last_points: ScoredPoints | None = None
    """The prompt points of the last view that had enough of them (reports, tests)."""
    question: str = ""
    targets: tuple[str, ...] = ()

    def reset(self, task: EpisodeTask, seed: int) -> None:
        self.values.reset()
        self.question, self.targets, self.last_points = task.question, (), None
        # The strategy gets the per-episode stream (the same seed and question give the same
        # draws in any order) from the base policy's reset.
        self.base.reset(task, seed)
        self.rng = self.strategy.rng

    def observe(self, ctx: StepContext) -> None:
        """Score the view's prompt points, or project its p("yes") onto the cells it sees."""
        if self.points is not None:
            self.targets = tuple(t.text for t in ctx.parsed.targets)
            scored = self.points.score(ctx, self.question, self.targets)
            self.last_points = scored if scored is not None else self.last_points
            return
        if ctx.question_relevance is None:
            return
        maps = ctx.mapper.maps
        shape = maps.explored.shape
        self.values.align(maps.origin, shape, maps.voxel_size_m)
        obs = ctx.obs
        cells = view_cells(
            obs.depth,
            obs.K,
            obs.T_world_camera,
            maps.origin,
            maps.voxel_size_m,
            shape,
            self.config.value_max_depth_m,
        )
        self.values.add(cells, min(max(float(ctx.question_relevance), 0.0), 1.0))

    def decide(self, ctx: StepContext) -> Action:
        action = self.strategy.step(self.base, ctx, self.config)
        return action if action.kind == ActionKind.DONE else self.spin_view(action)

    def spin_view(self, action: Action) -> Action:
        """With ``stop_every_step``, every step asks the stop decider (the counted views of the
        initial spin too) and stops on its confidence."""
        if not self.config.stop_every_step:
            return action
        return replace(action, ask_stop=True, stop_confidence=self.config.stop_confidence)


def build_explore_eqa(config: FastEQAConfig, perception: Perception) -> ExploreEQAPolicy:
    """Registered as ``explore-eqa``: the same map, fallbacks, budget and perception roles as
    fast-eqa; frontiers sampled by value, no doorway queue, no local relevance step."""
    a = config.agent
    cfg = a.explore_eqa
    values = ValueMap(cfg.value_update)
    strategy = ValueWeightedFrontiers(values, cfg)
    base = FastEQAPolicy(strategy, None, a, name="explore-eqa")
    points = None
    if cfg.values == "prompt_points":
        prompts = PromptSet(config.perception.prompt_set)
        points = PromptPointValues(
            values, cfg.prompt_points, perception.require("chooser"), perception.question_relevance, prompts
        )
        strategy.value_scale = points.scale  # the map holds LSV·GSV / its largest value
    return ExploreEQAPolicy(base, strategy, values, cfg, points=points, senses=tuple(cfg.view_roles))


def explore_eqa_roles(config: FastEQAConfig) -> tuple[str, ...]:
    """The perception roles a run of ``config`` calls besides parser, reasoner and judge
    (``PolicySpec.roles``): the captioner (text-only roles read captions) and the per-view roles,
    and with prompt points the chooser and question relevance (GSV)."""
    cfg = config.agent.explore_eqa
    points = ("chooser", "question_relevance") if cfg.values == "prompt_points" else ()
    return tuple(dict.fromkeys((*(("captioner",) if cfg.view_roles else ()), *cfg.view_roles, *points)))
