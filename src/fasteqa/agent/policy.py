"""Exploration policies and the strategies injected into them.

``FastEQAPolicy`` combines a global strategy (where to go when nothing relevant is in view:
doorways first, or plain frontiers; agent/exploration.py) with an optional local relevance step
(walk toward a relevant room seen from outside; look around inside it; agent/local.py). The
baselines are other policies with the same interface: ``RandomPolicy`` (random reachable
waypoints) and ``BlindPolicy`` (never moves). Policies decide; the agent loop executes.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Protocol

import numpy as np

from fasteqa.agent.config import AgentConfig
from fasteqa.agent.exploration import (
    Action,
    DoorwayFrontiers,
    FrontierStrategy,
    PlainFrontiers,
    StepContext,
    check_strategy,
    detached_floor_step,
    global_step,
    move_along,
    unseen_space_step,
)
from fasteqa.agent.local import LocalRelevance, room_goal
from fasteqa.agent.looks import Look
from fasteqa.agent.weighted_frontiers import ValueWeightedFrontiers
from fasteqa.errors import ConfigError
from fasteqa.mapping.value_map import ValueMap
from fasteqa.perception.base import VIEW_ROLES
from fasteqa.records import ActionKind, AnswerResult, StepType
from fasteqa.types import EpisodeTask, Observation

if TYPE_CHECKING:
    from fasteqa.config import FastEQAConfig
    from fasteqa.perception.base import Perception

__all__ = [
    "Action",
    "BasePolicy",
    "BlindPolicy",
    "DoorwayFrontiers",
    "FastEQAPolicy",
    "FrontierStrategy",
    "LocalRelevance",
    "Look",
    "PlainFrontiers",
    "Policy",
    "RandomPolicy",
    "StepContext",
    "VIEW_ROLES",
    "room_goal",
    "sensed_roles",
]


class Policy(Protocol):
    """What the agent loop calls on a policy (``check_policy`` in ``fasteqa.agent.registry``
    checks it; ``BasePolicy`` gives the no-op defaults of everything but ``decide``)."""

    name: str
    explores: bool

    def reset(self, task: EpisodeTask, seed: int) -> None:
        """Forget everything from the previous episode."""
        ...

    def observe(self, ctx: StepContext) -> None:
        """See every frame, the initial spin included (before ``decide`` on exploration steps)."""
        ...

    def decide(self, ctx: StepContext) -> Action: ...

    def spin_view(self, action: Action) -> Action:
        """Adjust each counted view of the initial spin (its stop query), as ``decide`` does for
        exploration steps (ExploreEQAPolicy asks to stop at every one)."""
        ...

    senses: bool | tuple[str, ...]
    """The per-view roles (``VIEW_ROLES``: room classifier, target and question relevance) the loop
    runs on every view before the memory is offered it: True all three, False none (a policy with
    its own perception, 3D-Mem and Fine-EQA: its memory stays empty), or a tuple naming some
    (Explore-EQA: question relevance only, the memory's score is then p(yes) alone)."""

    def looks(self, ctx: StepContext, seen: Sequence[Observation]) -> Sequence[Look]:
        """Extra views to take before ``decide`` (agent/looks.py), called on every sensed view until
        it returns none: first with ``seen`` empty, then with the views of the previous request
        (in its order). 3D-Mem asks for its side views, then for one glimpse per new frontier."""
        ...

    def own_answer(self) -> AnswerResult | None:
        """The answer the policy already holds (3D-Mem: the text given with the chosen snapshot);
        None: the reasoner answers from the memory (blind when the memory is empty)."""
        ...


def sensed_roles(senses: object) -> tuple[str, ...]:
    """The per-view roles ``Policy.senses`` names, in ``VIEW_ROLES`` order: True all, False none;
    ``ConfigError`` naming the bad value otherwise."""
    if senses is True or senses is False:
        return VIEW_ROLES if senses else ()
    unknown = [r for r in senses if r not in VIEW_ROLES] if isinstance(senses, tuple) else [senses]
    if unknown:
        raise ConfigError(
            f"senses must be True, False or a tuple of {', '.join(VIEW_ROLES)}; got {senses!r}"
        )
    return tuple(r for r in VIEW_ROLES if r in senses)


POLICY_MEMBERS = ("reset", "observe", "decide", "spin_view", "looks", "own_answer")
"""The methods of ``Policy`` (besides the attributes ``name``, ``explores`` and ``senses``)."""


class BasePolicy:
    """No-op defaults for a ``Policy``: subclass it and write ``decide``."""

    name: str = "policy"
    explores: bool = True
    senses: bool | tuple[str, ...] = True

    def reset(self, task: EpisodeTask, seed: int) -> None:
        """Nothing to forget."""

    def observe(self, ctx: StepContext) -> None:
        """Nothing to see."""

    def decide(self, ctx: StepContext) -> Action:
        raise NotImplementedError(f"{type(self).__name__} must implement decide(ctx)")

    def spin_view(self, action: Action) -> Action:
        """The spin view as the loop made it."""
        return action

    def looks(self, ctx: StepContext, seen: Sequence[Observation]) -> Sequence[Look]:
        """No extra views."""
        return ()

    def own_answer(self) -> AnswerResult | None:
        """No answer of its own."""
        return None


@dataclass
class FastEQAPolicy(BasePolicy):
    """Local relevance when a relevant room is in view, else global exploration. The strategy's
    hooks (``FrontierStrategy``) are called every global step; ``check_strategy`` runs at build."""

    strategy: FrontierStrategy
    local: LocalRelevance | None
    config: AgentConfig
    name: str = "fast-eqa"
    explores: bool = True
    _turns_left: int = 0
    _look_spots: list[tuple[float, float]] = field(default_factory=list)
    _second_looks: int = 0

    _after_local: bool = False

    def __post_init__(self) -> None:
        check_strategy(self.strategy)

    def reset(self, task: EpisodeTask, seed: int) -> None:
        self._turns_left = 0
        self._second_looks = 0
        self._after_local = False
        self._look_spots.clear()
        if self.local is not None:
            self.local.reset()
        # one seeded stream per episode (a sampling strategy or fallback draws from it)
        self.strategy.reset(np.random.default_rng([seed, zlib.crc32(task.question_id.encode())]))

    def observe(self, ctx: StepContext) -> None:
        if self.local is not None:
            self.local.observe(ctx)

    def decide(self, ctx: StepContext) -> Action:
        action = self._decide(ctx)
        if self.local is not None and self.local.ask_stop_next:  # a look-around ended without a turn
            self.local.ask_stop_next = False
            action = replace(action, ask_stop=True)
        # The episode's stop trigger may want the step right after an in-room look-around to ask
        # to stop too (the reference's).
        spin = action.step_type == StepType.LOCAL_SPIN
        if ctx.stop.asks_after_look_around and self._after_local and not spin:
            action = replace(action, ask_stop=True)
        self._after_local = spin
        return action

    def _global(self, ctx: StepContext) -> Action:
        self.strategy.locate((ctx.pose.x, ctx.pose.y))
        action = global_step(ctx.mapper, self.strategy, ctx.pose, self.config.max_step_m)
        self.strategy.chosen(action)
        return action

    def _decide(self, ctx: StepContext) -> Action:
        if self.local is not None:
            action = self.local.decide(ctx)
            if action is not None:
                return action
            self.strategy.prefer(self.local.sightings())
        action = self._global(ctx)
        if action.kind != ActionKind.DONE:
            self._turns_left = 0
            return action
        # Nothing left in the map: look all round here first (new openings may come into view),
        # then walk to space never seen; only then is the house explored.
        here = (ctx.pose.x, ctx.pose.y)
        if self._turns_left == 0 and not any(math.dist(p, here) < 1.0 for p in self._look_spots):
            self._look_spots.append(here)
            self._turns_left = 3
        if self._turns_left > 0:
            self._turns_left -= 1
            return Action(
                ActionKind.TURN,
                StepType.LOOK_AROUND,
                turn_rad=math.pi / 2,
                note="no goal in the map; looking around",
            )
        fallback = self._fallback(ctx)
        if fallback is not None:
            return fallback
        # Before declaring the house explored: forget the goals reached (their radius may have
        # hidden an opening beside them) and look at the map's goals once more.
        if self._second_looks < self.config.explored_second_looks and ctx.mapper.forget_visited():
            self._second_looks += 1
            ctx.mapper.update((ctx.pose.x, ctx.pose.y))  # the island without the bump marks
            again = self._global(ctx)
            if again.kind != ActionKind.DONE:
                return again
            fallback = self._fallback(ctx)
            if fallback is not None:
                return fallback
        return action

    def _fallback(self, ctx: StepContext) -> Action | None:
        """Unseen space, or detached floor when that lies at under half the distance (a free
        patch right ahead that the map cut off is worth one straight try first)."""
        step, here = self.config.max_step_m, (ctx.pose.x, ctx.pose.y)
        unseen = unseen_space_step(ctx.mapper, ctx.pose, step)
        detached = detached_floor_step(ctx.mapper, ctx.pose, step)
        if unseen is None or unseen.frontier_xy is None:
            return unseen or detached
        if detached is not None and detached.frontier_xy is not None and (
            math.dist(here, detached.frontier_xy) < 0.5 * math.dist(here, unseen.frontier_xy)
        ):
            return detached
        return unseen


@dataclass
class RandomPolicy(BasePolicy):
    """Random reachable waypoints (baseline)."""

    config: AgentConfig
    name: str = "random"
    explores: bool = True
    rng: np.random.Generator = field(default_factory=np.random.default_rng)

    def reset(self, task: EpisodeTask, seed: int) -> None:
        # Per-episode stream: the same seed and question give the same waypoints in any order.
        self.rng = np.random.default_rng([seed, zlib.crc32(task.question_id.encode())])

    def observe(self, ctx: StepContext) -> None:
        pass

    def decide(self, ctx: StepContext) -> Action:
        maps = ctx.mapper.maps
        cells = np.argwhere(maps.reachable)
        if len(cells) == 0:
            return Action(ActionKind.TURN, StepType.RANDOM, turn_rad=math.pi / 2)
        for _ in range(5):
            i, j = cells[int(self.rng.integers(len(cells)))]
            path = ctx.mapper.plan((ctx.pose.x, ctx.pose.y), ctx.mapper.to_world((int(i), int(j))))
            if path is not None and path.length_m > 0.3:
                return move_along(path, self.config.max_step_m, StepType.RANDOM)
        return Action(ActionKind.TURN, StepType.RANDOM, turn_rad=math.pi / 2)


@dataclass
class BlindPolicy(BasePolicy):
    """Answers without exploring (baseline: measures what the question alone gives away)."""

    name: str = "blind"
    explores: bool = False

    def reset(self, task: EpisodeTask, seed: int) -> None:
        pass

    def observe(self, ctx: StepContext) -> None:
        pass

    def decide(self, ctx: StepContext) -> Action:
        return Action(ActionKind.DONE, StepType.BLIND)


# ----------------------------------------------------------------------------- builders
# Registered in ``fasteqa.agent.registry``: (FastEQAConfig, Perception) -> Policy.


def build_fast_eqa(config: FastEQAConfig, perception: Perception) -> FastEQAPolicy:
    a = config.agent
    strategy: FrontierStrategy = PlainFrontiers()
    if a.doorway_frontiers:
        fallback = None
        if a.frontier_fallback == "weighted":  # Explore-EQA's sampler, no value map (the reference)
            fallback = ValueWeightedFrontiers(ValueMap(), a.explore_eqa, value_terms=False, cover=True)
        strategy = DoorwayFrontiers(
            a.room_prior_weight, a.doorway_commit, a.doorway_leads_somewhere, fallback,
            a.doorway_distance_weight, a.frontier_hysteresis,
        )
    local = LocalRelevance(perception.room_heatmap, a) if a.local_relevance else None
    return FastEQAPolicy(strategy, local, a)


def build_fbe(config: FastEQAConfig, perception: Perception) -> FastEQAPolicy:
    return FastEQAPolicy(PlainFrontiers(), None, config.agent, name="fbe")


def build_random(config: FastEQAConfig, perception: Perception) -> RandomPolicy:
    return RandomPolicy(config.agent)


def build_blind(config: FastEQAConfig, perception: Perception) -> BlindPolicy:
    return BlindPolicy()
