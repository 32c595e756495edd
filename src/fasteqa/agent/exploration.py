"""Global relevance exploration: actions, the doorway / frontier strategies and their fallbacks.

A strategy orders the goals the map offers (narrow openings first for FAST-EQA, plain frontiers
for FBE); ``global_step`` walks toward the best reachable one. When the map offers none, the
fallbacks look for floor never seen, or seen but cut off from the agent's island in the map.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from fasteqa.agent.stopping import MemoryStop, StopTrigger
from fasteqa.errors import ConfigError
from fasteqa.mapping import Frontier, Mapper, PlannedPath
from fasteqa.mapping.frontiers import frontier_cells, frontier_clusters
from fasteqa.perception.base import RoomDetection
from fasteqa.records import ActionKind, StepType
from fasteqa.registry import missing_members
from fasteqa.types import Observation, ParsedQuestion, Pose


@dataclass(frozen=True)
class Action:
    """What to do next: move (along legs_xy), turn (by turn_rad) or done (nothing left).

    A move follows ``legs_xy`` ((N, 2) world metres, the planned path cut to at most one step's
    length) leg by leg; ``goal_xy`` is where it ends."""

    kind: ActionKind
    step_type: str
    """A ``StepType`` (policies may use their own strings)."""
    goal_xy: tuple[float, float] | None = None
    legs_xy: np.ndarray | None = None
    turn_rad: float = 0.0
    ask_stop: bool = False
    note: str = ""
    frontier_xy: tuple[float, float] | None = None  # the doorway/frontier a global move heads for
    drop_on_block_m: float | None = None
    """When set, a blocked move drops its goal at once, with the goals centred within this."""
    stop_confidence: float | None = None
    """With ``ask_stop``: stop when the stop decider's confidence reaches this (its own yes / no
    when it reports no confidence); None: its yes / no alone."""


@dataclass
class StepContext:
    """What a policy sees at one step."""

    step: int
    obs: Observation
    pose: Pose
    mapper: Mapper
    parsed: ParsedQuestion
    rooms_seen: Sequence[RoomDetection]
    timer: Callable[[str], AbstractContextManager] | None = None
    """``timer("perception")`` around a model call made while planning: not timed as planning."""
    target_relevance: tuple[float, ...] = ()
    """The view's relevance to each target (the ``target_relevance`` role), in [0, 1]."""
    question_relevance: float | None = None
    """p("yes") that the view suffices to answer (the ``question_relevance`` role); None: unknown."""
    stop: StopTrigger = field(default_factory=MemoryStop)
    """The episode's stop trigger (``Agent(stop=...)``): a policy reads its
    ``asks_after_look_around``."""
    calls: Counter = field(default_factory=Counter)
    """Model calls per role: a policy that calls a role itself adds them here (the step's record)."""
    images: Counter = field(default_factory=Counter)
    """Images shown to those calls per role (the step's record): a policy adds them beside ``calls``."""

    def timed(self, stage: str) -> AbstractContextManager:
        return self.timer(stage) if self.timer is not None else nullcontext()


def move_along(path: PlannedPath, max_step_m: float, step_type: str, **kwargs) -> Action:
    """A move along ``path`` for at most ``max_step_m`` metres (several straight legs)."""
    legs = cut_path(path.waypoints_xy, max_step_m)
    return Action(
        ActionKind.MOVE, step_type, (float(legs[-1, 0]), float(legs[-1, 1])), legs_xy=legs, **kwargs
    )


def cut_path(waypoints_xy: np.ndarray, max_length_m: float) -> np.ndarray:
    """The waypoints after the start, up to ``max_length_m`` of path length ((M, 2), M >= 1)."""
    p = np.asarray(waypoints_xy, dtype=np.float64)
    out, left = [], max_length_m
    for a, b in zip(p[:-1], p[1:], strict=True):
        seg = float(np.hypot(*(b - a)))
        if seg >= left:
            out.append(a + (b - a) * (left / seg) if seg > 0 else b)
            break
        out.append(b)
        left -= seg
    return np.array(out if out else [p[-1]], dtype=np.float64)


# ----------------------------------------------------------------------------- global strategies


class FrontierStrategy:
    """Where global exploration heads next: the base class of the strategies ``FastEQAPolicy``
    drives (``candidates`` is the one member to write; the hooks default to doing nothing).

    Per episode the policy calls ``reset`` once; per global step ``locate`` (where the agent is),
    ``prefer`` (where relevant rooms were seen, when the policy has a local relevance step) before
    ``candidates``, and ``chosen`` with the step taken. ``check_strategy`` checks a strategy."""

    name: str = "strategy"

    def candidates(self, mapper: Mapper) -> Iterable[Frontier]:
        """Goals best first (empty when the house is explored); may be lazy."""
        raise NotImplementedError(f"{type(self).__name__} must implement candidates(mapper)")

    def reset(self, rng: np.random.Generator) -> None:
        """A new episode; ``rng`` is its own seeded stream (the same seed and question give the
        same draws in any order)."""

    def locate(self, here: tuple[float, float]) -> None:
        """Where the agent is (world metres), before each global step."""

    def prefer(self, sightings: Sequence[tuple[float, float]]) -> None:
        """Where rooms relevant to the question were seen from outside (world metres)."""

    def chosen(self, action: Action) -> None:
        """The global step just taken (a move toward one of the candidates, or "done")."""


STRATEGY_HOOKS = ("candidates", "reset", "locate", "prefer", "chosen")
"""The methods ``FastEQAPolicy`` calls on its strategy (``FrontierStrategy``)."""


def check_strategy(strategy: object) -> None:
    """Raise ``ConfigError`` naming what ``strategy`` lacks of ``FrontierStrategy`` (a ``name``
    and the ``STRATEGY_HOOKS``; subclass it for the no-op defaults)."""
    missing = missing_members(strategy, [("name", str), *((h, None) for h in STRATEGY_HOOKS)])
    if missing:
        raise ConfigError(
            f"frontier strategy {type(strategy).__name__} lacks {', '.join(missing)}: subclass "
            "fasteqa.agent.exploration.FrontierStrategy (its hooks default to doing nothing)"
        )
    if type(strategy).candidates is FrontierStrategy.candidates:
        name = type(strategy).__name__
        raise ConfigError(f"frontier strategy {name} does not implement candidates(mapper)")


def leads_somewhere(
    mapper: Mapper, frontier: Frontier, radius_m: float = 1.5, min_unexplored: float = 0.15
) -> bool:
    """Whether a goal still borders unexplored space: at least ``min_unexplored`` of the square of
    half-side ``radius_m`` around it is unexplored. Doorway clusters found in rooms that have been
    seen all round (furniture gaps, corridor pieces) fail this and are skipped."""
    maps = mapper.maps
    i, j = mapper.to_cell(frontier.center_xy)
    r = max(1, int(round(radius_m / maps.voxel_size_m)))
    patch = maps.explored[max(0, i - r) : i + r + 1, max(0, j - r) : j + r + 1]
    return patch.size > 0 and float(1.0 - patch.mean()) >= min_unexplored


_SAME_GOAL_M = 0.6  # a frontier this near last step's goal is that goal


class DoorwayFrontiers(FrontierStrategy):
    """FAST-EQA's global relevance: narrow openings first, frontiers when none is left.

    ``preferred`` (given by the policy each step through ``prefer``) holds where rooms relevant to
    the question were seen from outside; an opening's score gains ``prefer_weight / (1 + distance
    to the nearest one)`` (metres), so the agent heads for the opening that leads toward the
    relevant room.

    ``commit``: the doorway chosen last (``committed``, set by the policy through ``chosen``) is
    offered first until it is visited, as the reference keeps its target until reached.
    ``leads_somewhere``: skip openings with little unexplored space around them. ``fallback``:
    the strategy that orders the frontiers when no doorway is left (None: the map's scored
    frontiers, best first). ``hysteresis``: AgentConfig's ``frontier_hysteresis`` (the goal of
    the last global step is ``last``, set through ``chosen``)."""

    name = "doorways"

    def __init__(
        self,
        prefer_weight: float = 0.0,
        commit: bool = False,
        leads_somewhere: bool = True,
        fallback: FrontierStrategy | None = None,
        distance_weight: float = 0.0,
        hysteresis: float = 0.0,
    ):
        self.prefer_weight = prefer_weight
        self.preferred: Sequence[tuple[float, float]] = []
        self.commit, self.filter_leads, self.fallback = commit, leads_somewhere, fallback
        self.committed: tuple[float, float] | None = None
        self.distance_weight = distance_weight
        self.here: tuple[float, float] | None = None  # the agent, given by the policy each step
        self.hysteresis = hysteresis
        self.last: tuple[str, tuple[float, float]] | None = None  # (kind, goal) of the last global step

    def reset(self, rng: np.random.Generator) -> None:
        """A new episode: no committed doorway, no last goal; the fallback gets ``rng``."""
        self.forget_goals()
        if self.fallback is not None:
            self.fallback.reset(rng)

    def forget_goals(self) -> None:
        """No committed doorway, no last goal."""
        self.committed = self.last = None

    def locate(self, here: tuple[float, float]) -> None:
        if self.fallback is not None:
            self.fallback.locate(here)
        self.here = here

    def prefer(self, sightings: Sequence[tuple[float, float]]) -> None:
        self.preferred = sightings

    def _bonus(self, f: Frontier) -> float:
        if not self.preferred or self.prefer_weight <= 0:
            return 0.0
        d = min(math.dist(f.center_xy, p) for p in self.preferred)
        return self.prefer_weight / (1.0 + d)

    def _cost(self, f: Frontier, farthest_m: float | None) -> float:
        """distance_weight x the opening's distance from the agent over the farthest one's
        (``farthest_m``; None: no travel cost)."""
        if farthest_m is None or self.here is None:
            return 0.0
        return self.distance_weight * math.dist(f.center_xy, self.here) / max(farthest_m, 1e-6)

    def chosen(self, action: Action) -> None:
        """Note the goal of the global step just taken (the committed doorway, the fallback's
        committed frontier)."""
        doorway = action.kind == ActionKind.MOVE and action.step_type == StepType.GLOBAL
        self.committed = action.frontier_xy if self.commit and doorway else None
        moved = action.kind == ActionKind.MOVE and action.frontier_xy is not None
        self.last = ("doorway" if doorway else "frontier", action.frontier_xy) if moved else None
        if self.fallback is not None:
            self.fallback.chosen(action)

    def candidates(self, mapper: Mapper) -> Iterator[Frontier]:
        if self.committed is not None:
            goal, self.committed = self.committed, None
            if not mapper.is_visited(goal):
                yield Frontier(goal, "doorway", 1, math.inf, np.empty((0, 2), np.int64))
        # Lazily: the frontiers are only computed when no doorway can be walked to.
        doors = [f for f in mapper.doorways() if not self.filter_leads or leads_somewhere(mapper, f)]
        far = None  # the farthest opening's distance, when travel cost orders them
        if self.distance_weight > 0 and self.here is not None and len(doors) > 1:
            far = max(math.dist(f.center_xy, self.here) for f in doors)
        if (self.preferred and self.prefer_weight > 0) or far is not None:
            doors.sort(key=lambda f: -(f.score + self._bonus(f) - self._cost(f, far)))
        yield from doors
        if self.fallback is not None:
            yield from self.fallback.candidates(mapper)
        else:
            yield from self._kept_first(mapper.frontiers())

    def _kept_first(self, frontiers: list[Frontier]) -> list[Frontier]:
        """The last frontier goal first while its score is within ``hysteresis`` of the best."""
        if self.hysteresis <= 0 or self.last is None or self.last[0] != "frontier" or not frontiers:
            return frontiers
        same = [f for f in frontiers if math.dist(f.center_xy, self.last[1]) < _SAME_GOAL_M]
        if not same or same[0].score < frontiers[0].score - self.hysteresis:
            return frontiers
        return [same[0], *(f for f in frontiers if f is not same[0])]


class PlainFrontiers(FrontierStrategy):
    """Frontier-based exploration (the FBE baseline and the "without doorways" ablation)."""

    name = "frontiers"

    def candidates(self, mapper: Mapper) -> list[Frontier]:
        return mapper.frontiers()


def global_step(mapper: Mapper, strategy: FrontierStrategy, pose: Pose, max_step_m: float) -> Action:
    """Move along the path to the best reachable candidate; "done" when none is left."""
    for frontier in strategy.candidates(mapper):
        if math.dist(frontier.center_xy, (pose.x, pose.y)) < 0.5:
            mapper.mark_visited(frontier.center_xy)
            continue
        path = mapper.plan((pose.x, pose.y), frontier.center_xy)
        if path is None:
            mapper.mark_visited(frontier.center_xy)
            continue
        return move_along(
            path,
            max_step_m,
            StepType.GLOBAL if frontier.kind == "doorway" else StepType.FRONTIER,
            note=f"{frontier.kind} at ({frontier.center_xy[0]:.1f}, {frontier.center_xy[1]:.1f})",
            frontier_xy=frontier.center_xy,
        )
    return Action(ActionKind.DONE, StepType.EXPLORED, note="no reachable doorway or frontier left")


def reachable_unexplored(
    mapper: Mapper, here: tuple[float, float], min_cells: int | None = None
) -> list[Frontier]:
    """Goals where the reachable floor still borders or holds unexplored space: for each
    8-connected patch of frontier cells (reachable explored cells next to unexplored ones) and
    reachable unexplored cells of at least ``min_cells`` cells (default: the map's minimum
    frontier cluster), its cell nearest ``here``, nearest patch first. Visited marks are ignored
    (the caller keeps its own record of what it offered)."""
    win = mapper.observed_window()
    if win is None:
        return []
    i0, i1, j0, j1 = win
    maps = mapper.maps
    reachable, explored = maps.reachable[i0:i1, j0:j1], maps.explored[i0:i1, j0:j1]
    mask = frontier_cells(reachable, explored) | (reachable & ~explored)
    n = mapper.config.min_frontier_cluster_cells if min_cells is None else min_cells
    agent = np.array(mapper.to_cell(here))
    goals = []
    for cells in _patches(mask, (i0, j0), n):
        cell = cells[int(np.argmin(np.abs(cells - agent).sum(axis=1)))]
        d = float(np.abs(cell - agent).sum())
        xy = mapper.to_world((int(cell[0]), int(cell[1])))
        goals.append((d, Frontier(xy, "frontier", len(cells), 0.0, cells)))
    return [f for _, f in sorted(goals, key=lambda g: g[0])]


def unseen_space_step(mapper: Mapper, pose: Pose, max_step_m: float, min_cells: int = 4) -> Action | None:
    """Fallback when no doorway or frontier is left: walk to the nearest sizeable patch of reachable
    floor that borders space never observed at all (neither free nor occupied), or that was seen
    from afar but never "explored". The explored rule marks whole columns, so occluded floor can
    count as explored while still unknown; this keeps the leftover budget looking at new space."""
    win = mapper.observed_window()
    if win is None:
        return None
    i0, i1, j0, j1 = win  # everything reachable lies inside, its unobserved rim included
    maps = mapper.maps
    free, occupied = maps.free[i0:i1, j0:j1], maps.occupied[i0:i1, j0:j1]
    reachable, explored = maps.reachable[i0:i1, j0:j1], maps.explored[i0:i1, j0:j1]
    borders = ndimage.binary_dilation(~(free | occupied), structure=np.ones((3, 3), bool)) & reachable
    targets = (borders | (free & ~explored)) & reachable
    here = np.array(mapper.to_cell((pose.x, pose.y)))
    hi, hj = here[0] - i0, here[1] - j0
    targets[max(0, hi - 5) : max(0, hi + 6), max(0, hj - 5) : max(0, hj + 6)] = False  # not where we stand
    best, best_d = None, math.inf
    for cells in _patches(targets, (i0, j0), min_cells):
        cells = cells[~mapper.visited_cells(cells)]  # the nearest cell not given up on yet
        if len(cells) == 0:
            continue
        cell = cells[int(np.argmin(np.abs(cells - here).sum(axis=1)))]
        d = float(np.abs(cell - here).sum())
        if d < best_d:
            best, best_d = cell, d
    if best is None:
        return detached_floor_step(mapper, pose, max_step_m)
    goal = mapper.to_world((int(best[0]), int(best[1])))
    path = mapper.plan((pose.x, pose.y), goal)
    if path is None or path.length_m < 0.3:
        mapper.mark_visited(goal)
        return None
    return move_along(
        path,
        max_step_m,
        StepType.FRONTIER,
        note=f"unseen space at ({goal[0]:.1f}, {goal[1]:.1f})",
        frontier_xy=goal,
    )


def detached_floor_step(mapper: Mapper, pose: Pose, max_step_m: float, min_cells: int = 20) -> Action | None:
    """Last resort: free floor seen elsewhere but cut off from the agent's island in the map (a
    gap the map closed, e.g. beside furniture in a corridor). Try a straight move toward its
    nearest cell; the simulator checks collisions, and a blocked try drops the goal and the
    floor within 1 m of it."""
    win = mapper.observed_window()
    if win is None:
        return None
    i0, i1, j0, j1 = win
    maps = mapper.maps
    detached = maps.free[i0:i1, j0:j1] & ~maps.reachable[i0:i1, j0:j1]
    here = np.array(mapper.to_cell((pose.x, pose.y)))
    best, best_d = None, math.inf
    for cells in _patches(detached, (i0, j0), min_cells):
        cells = cells[~mapper.visited_cells(cells)]
        if len(cells) == 0:
            continue
        cell = cells[int(np.argmin(((cells - here) ** 2).sum(axis=1)))]
        xy = mapper.to_world((int(cell[0]), int(cell[1])))
        d = math.dist(xy, (pose.x, pose.y))
        if d < best_d:
            best, best_d = xy, d
    if best is None:
        return None
    f = min(1.0, max_step_m / max(best_d, 1e-9))
    end = (pose.x + f * (best[0] - pose.x), pose.y + f * (best[1] - pose.y))
    return Action(
        ActionKind.MOVE,
        StepType.FRONTIER,
        end,
        legs_xy=np.array([end]),
        frontier_xy=best,
        note=f"detached floor at ({best[0]:.1f}, {best[1]:.1f})",
        drop_on_block_m=1.0,  # a straight try is not worth repeating beside the same spot
    )


def _patches(mask: np.ndarray, offset: tuple[int, int], min_cells: int) -> Iterator[np.ndarray]:
    """The 8-connected patches of ``mask`` (a window of the map at ``offset``) of at least
    ``min_cells`` cells, as map cells (K, 2), in label order, each in row-major order."""
    for cells in frontier_clusters(mask):
        if len(cells) >= min_cells:
            yield cells + np.asarray(offset, dtype=np.int64)
