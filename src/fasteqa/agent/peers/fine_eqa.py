"""Fine-EQA as a peer policy (EXPRESS-Bench, Jiang et al. 2025): Explore-EQA plus target regions.

Start: the question's regions R (the parser's rooms, with Fine-EQA's region vocabulary
``FINE_EQA_REGIONS`` as the preset's ``perception.room_vocabulary``) are the target regions, in
order. Each step, on the current view only:

1. **Stop**: the reasoner's stop question with no memory and the current view ("does this view
   hold enough to answer?"); on yes the answer is asked from that single view, and the episode ends.
2. **Prompt points** (``prompt_points.py``): LSV from the chooser, GSV from a "worth exploring"
   p(yes), written on 1 m discs into the value map (views with fewer than 2 points skip 2-4).
3. **Region of the view**: the room classifier over the region vocabulary (its first region;
   none: "unknown").
4. **Point in the region**: which prompt point lies in that region (``region_point``: the room
   heatmap at the points, or the chooser's letter); it marks the region grid (``regions.py``), and
   in a target region it becomes a goal-point candidate unless one was visited within 0.5 m.
5. **Decision** (``regions.GOEMachine``): frontier exploration with Explore-EQA's value-weighted
   sampling until a target region has candidates; then up to 3 goal points in it (the best-valued
   candidate, else the best cell of its patch), each followed by 3 turn steps of 30°; then back.

At the budget the answer is blind (the reasoner with no view). No images are kept: the memory the
loop would fill stays empty (``senses`` is False: the loop runs no per-view roles).

One step is a waypoint (at most 3 m along the planned path, toward a frontier or a goal point) or a
30° turn, and one view integrated (512x512, hfov 90, no tilt in the preset). Model calls per step:
one stop question and, on a view with at least 2 prompt points, 4 scorings (chooser for LSV,
question relevance for GSV, room classifier, room heatmap or chooser for the point in the region);
the final answer once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from fasteqa.agent.exploration import Action, StepContext, move_along
from fasteqa.agent.peers.fine_eqa_config import FineEQAConfig
from fasteqa.agent.peers.prompt_points import PromptPointValues, ScoredPoints
from fasteqa.agent.peers.regions import GOEMachine, GOEState, RegionGrid
from fasteqa.agent.policy import BasePolicy, FastEQAPolicy
from fasteqa.agent.weighted_frontiers import ValueWeightedFrontiers
from fasteqa.mapping.value_map import ValueMap
from fasteqa.perception.base import ChoiceOption
from fasteqa.perception.shared.prompt_sets import PromptSet
from fasteqa.records import ActionKind, AnswerResult, MemoryItem
from fasteqa.types import EpisodeTask

if TYPE_CHECKING:
    from fasteqa.agent.peers.explore_eqa_config import ExploreEQAConfig
    from fasteqa.config import FastEQAConfig
    from fasteqa.perception.base import Perception

GOE_POINT, GOE_TURN, STOP = "goe-point", "goe-turn", "fine-eqa-stop"
"""Fine-EQA's own step types: toward a goal point, a turn step after it, the stop on a view."""


@dataclass
class FineEQAPolicy(BasePolicy):
    """Fine-EQA (module docstring)."""

    base: FastEQAPolicy
    strategy: ValueWeightedFrontiers
    values: ValueMap
    points: PromptPointValues
    perception: Perception
    config: FineEQAConfig
    explore: ExploreEQAConfig
    regions_vocabulary: tuple[str, ...]
    chain_of_thought: bool = True
    min_steps_before_stop: int = 1
    max_step_m: float = 3.0
    name: str = "fine-eqa"
    explores: bool = True
    senses: bool = False
    grid: RegionGrid = field(default_factory=RegionGrid)
    machine: GOEMachine = field(default_factory=lambda: GOEMachine(0))
    task: EpisodeTask | None = None
    targets: tuple[str, ...] = ()
    answer: AnswerResult | None = None
    last_region: str = "unknown"
    last_points: ScoredPoints | None = None

    def reset(self, task: EpisodeTask, seed: int) -> None:
        self.values.reset()
        self.base.reset(task, seed)
        self.grid = RegionGrid(self.config.region_disc_m, self.config.region_join_m)
        self.machine = GOEMachine(0, self.config.points_per_region, self.config.turn_steps,
                                  self.config.visited_radius_m)  # fmt: skip
        self.task, self.answer, self.targets = task, None, ()
        self.last_region, self.last_points = "unknown", None

    def own_answer(self) -> AnswerResult | None:
        """The single-view answer given at the stop; None at the budget (then blind)."""
        return self.answer

    def decide(self, ctx: StepContext) -> Action:
        if not self.targets:  # the parse is known from the first step on
            self.targets = tuple(t.text for t in ctx.parsed.targets)
            self.machine.n_regions = len(ctx.parsed.rooms)
        stop = self._stop(ctx)
        if stop is not None:
            return stop
        scored = self.points.score(ctx, self.task.question, self.targets)
        if scored is not None:
            self.last_points = scored
            self._place_region(ctx, scored)
        return self._act(ctx)

    # ---------------------------------------------------------------- the per-step questions

    def _stop(self, ctx: StepContext) -> Action | None:
        """The stop question on the current view alone; on yes, the answer from that view."""
        if ctx.step < self.min_steps_before_stop:
            return None
        reasoner = self.perception.reasoner
        with ctx.timed("reasoning"):
            decision = reasoner.should_stop(self.task, ctx.parsed, [], ctx.obs)
        ctx.calls["stop"] += 1
        ctx.images["stop"] += 1  # the current view alone
        if not decision.stop:
            return None
        view = MemoryItem(0, ctx.step, ctx.obs, 1.0, 0.0, 0.0)
        with ctx.timed("reasoning"):
            self.answer = reasoner.answer(
                self.task, ctx.parsed, [view], chain_of_thought=self.chain_of_thought
            )
        ctx.calls["answer"] += 1
        ctx.images["answer"] += 1
        return Action(ActionKind.STOP, STOP, note=decision.reasoning[:500])

    def _place_region(self, ctx: StepContext, scored: ScoredPoints) -> None:
        """The view's region, the prompt point in it, the region grid and the candidates."""
        with ctx.timed("perception"):
            found = self.perception.room_classifier.classify(ctx.obs, self.regions_vocabulary)
        ctx.calls["room_classifier"] += 1
        ctx.images["room_classifier"] += 1
        region = found[0].room if found else "unknown"
        self.last_region = region
        if region == "unknown":
            return
        index = self._point_in(ctx, scored, region)
        if index is None:
            return
        xy = scored.points[index].xy
        maps = ctx.mapper.maps
        self.grid.align(maps.origin, maps.explored.shape, maps.voxel_size_m)
        self.grid.place(
            xy, self.regions_vocabulary.index(region) + 1 if region in self.regions_vocabulary else 0
        )
        if region in ctx.parsed.rooms:
            self.machine.offer(list(ctx.parsed.rooms).index(region), xy)

    def _point_in(self, ctx: StepContext, scored: ScoredPoints, region: str) -> int | None:
        points = scored.points
        if self.config.region_point == "chooser":
            prompt = self.points.prompts.render(
                "region_point", region=region, letters=", ".join(p.label for p in points)
            )
            options = [ChoiceOption(p.label, f"point {p.label}", pixel=p.pixel) for p in points]
            with ctx.timed("perception"):
                choice = self.points.chooser.choose(prompt, options, views=[scored.drawn], targets=[region])
            ctx.calls["chooser"] += 1
            ctx.images["chooser"] += 1
            return choice.index
        with ctx.timed("perception"):
            heat = self.perception.room_heatmap.heatmap(ctx.obs, region)
        ctx.calls["room_heatmap"] += 1
        ctx.images["room_heatmap"] += 1
        h, w = heat.shape
        r = 2
        values = [float(heat[max(0, v - r) : min(h, v + r + 1), max(0, u - r) : min(w, u + r + 1)].mean())
                  for u, v in (p.pixel for p in points)]  # fmt: skip
        best = int(np.argmax(values))
        return best if values[best] >= self.config.region_min_heat else None

    # ---------------------------------------------------------------- the decision

    def _act(self, ctx: StepContext) -> Action:
        here = (ctx.pose.x, ctx.pose.y)
        for _ in range(self.config.points_per_region * max(1, self.machine.n_regions) + 2):
            decision = self.machine.step(lambda region, left: self._pick(ctx, region, left))
            if decision.state == GOEState.FRONTIER:
                return self._frontier(ctx)
            if decision.state == GOEState.TURN:
                return Action(ActionKind.TURN, GOE_TURN, turn_rad=math.radians(self.config.turn_deg),
                              note=f"turn step in {ctx.parsed.rooms[decision.region]}")  # fmt: skip
            goal = decision.goal_xy
            if math.dist(here, goal) < self.config.reached_m:
                self.machine.reached()
                continue  # the turns start on this step
            path = ctx.mapper.plan(here, goal)
            if path is None or path.length_m < 0.05:
                self.machine.unreachable()
                continue
            note = f"goal point in {ctx.parsed.rooms[decision.region]} at ({goal[0]:.1f}, {goal[1]:.1f})"
            return move_along(path, self.max_step_m, GOE_POINT, note=note)
        return self._frontier(ctx)

    def _pick(self, ctx: StepContext, region: int, left) -> tuple[float, float] | None:
        """The best-valued candidate of ``region``, else the best reachable cell of its patch away
        from the goal points visited; None when there is neither."""
        maps = ctx.mapper.maps
        self.values.align(maps.origin, maps.explored.shape, maps.voxel_size_m)
        value = self.values.smoothed(self.explore.value_smoothing_m)
        if left:
            return max(left, key=lambda xy: (float(value[ctx.mapper.to_cell(xy)]), -left.index(xy)))
        name = ctx.parsed.rooms[region]
        if name not in self.regions_vocabulary:
            return None
        self.grid.align(maps.origin, maps.explored.shape, maps.voxel_size_m)
        mask = self.grid.mask(self.regions_vocabulary.index(name) + 1) & maps.reachable
        cells = np.argwhere(mask)
        for v in self.machine.visited:
            if len(cells) == 0:
                break
            vi, vj = ctx.mapper.to_cell(v)
            far = (
                np.hypot(cells[:, 0] - vi, cells[:, 1] - vj) * maps.voxel_size_m
                >= self.config.visited_radius_m
            )
            cells = cells[far]
        if len(cells) == 0:
            return None
        best = cells[int(np.argmax(value[cells[:, 0], cells[:, 1]]))]
        return ctx.mapper.to_world((int(best[0]), int(best[1])))

    def _frontier(self, ctx: StepContext) -> Action:
        """Explore-EQA's frontier step (value-weighted sampling, the first steps without values)."""
        return self.strategy.step(self.base, ctx, self.explore)


def build_fine_eqa(config: FastEQAConfig, perception: Perception) -> FineEQAPolicy:
    """Registered as ``fine-eqa``: the same map, planner and fallbacks as explore-eqa, the region
    grid and goal points on top, the stop and the answer on the current view alone."""
    a = config.agent
    cfg, explore = a.fine_eqa, a.explore_eqa
    values = ValueMap(explore.value_update)
    strategy = ValueWeightedFrontiers(values, explore)
    base = FastEQAPolicy(strategy, None, a, name="fine-eqa")
    prompts = PromptSet(config.perception.prompt_set)
    chooser = perception.require("chooser")
    points = PromptPointValues(values, cfg.prompt_points, chooser, perception.question_relevance, prompts)
    strategy.value_scale = points.scale
    return FineEQAPolicy(
        base,
        strategy,
        values,
        points,
        perception,
        cfg,
        explore,
        tuple(config.perception.room_vocabulary),
        chain_of_thought=a.chain_of_thought,
        min_steps_before_stop=a.min_steps_before_stop,
        max_step_m=a.max_step_m,
    )


def fine_eqa_roles(config: FastEQAConfig) -> tuple[str, ...]:
    """The perception roles a run of ``config`` calls besides parser, reasoner and judge
    (``PolicySpec.roles``): the prompt points' chooser and question relevance (LSV, GSV), the
    room classifier (the view's region) and what finds the point in the region (the room heatmap,
    or the chooser)."""
    point = "chooser" if config.agent.fine_eqa.region_point == "chooser" else "room_heatmap"
    return tuple(dict.fromkeys(("chooser", "question_relevance", "room_classifier", point)))
