"""Fine-EQA's region grid and its goal-oriented exploration (GOE) state machine.

**Region grid** (``RegionGrid``): an int map on the agent's map grid, 0 where no region is known,
k + 1 for region k of the vocabulary. A prompt point placed in a region marks a disc of
``region_disc_m`` around it, and is joined to each earlier point of the same region within
``region_join_m`` by discs along the line between them (so that a room seen from several places
becomes one patch).

**GOE machine** (``GOEMachine``): frontier exploration (``FRONTIER``) until some target region has a
candidate point; then, for that region, up to ``points_per_region`` goal points, each walked to
(``POINT``) and followed by ``turn_steps`` turns (``TURN``); then back to frontier exploration, or on
to the next target region with candidates. Four states: ``FRONTIER``, ``POINT``, ``TURN`` and
``SWITCH`` (the step on which a region's points are used up and the machine picks what comes next).
A candidate is used up only when it becomes a goal point (Fine-EQA's code pops one on every GOE
step, the turns included); a region without candidates left takes the highest-valued cell of its
patch away from the points visited, and is done when none is left.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np


class RegionGrid:
    """Region ids on a growing map grid (module docstring). Cells as the mapper's: [i, j] covers
    origin + [i, i+1) x [j, j+1) * voxel, i along x."""

    def __init__(self, disc_m: float = 1.0, join_m: float = 3.0):
        self.disc_m, self.join_m = disc_m, join_m
        self.origin: tuple[float, float] = (0.0, 0.0)
        self.voxel_size_m = 0.1
        self.ids = np.zeros((0, 0), np.int16)
        self.points: list[tuple[int, tuple[float, float]]] = []  # (region id, xy) placed so far

    def reset(self) -> None:
        self.ids = np.zeros((0, 0), np.int16)
        self.points = []

    def align(self, origin: tuple[float, float], shape: tuple[int, int], voxel_size_m: float) -> None:
        """Follow the map's grid, keeping the regions where the new grid covers the old."""
        shape = (int(shape[0]), int(shape[1]))
        if self.ids.shape == shape and self.origin == origin and self.voxel_size_m == voxel_size_m:
            return
        ids = np.zeros(shape, np.int16)
        if self.ids.size:
            di = int(round((self.origin[0] - origin[0]) / voxel_size_m))
            dj = int(round((self.origin[1] - origin[1]) / voxel_size_m))
            h, w = self.ids.shape
            i0, j0, i1, j1 = max(0, di), max(0, dj), min(shape[0], di + h), min(shape[1], dj + w)
            if i1 > i0 and j1 > j0:
                ids[i0:i1, j0:j1] = self.ids[i0 - di : i1 - di, j0 - dj : j1 - dj]
        self.ids, self.origin, self.voxel_size_m = (
            ids,
            (float(origin[0]), float(origin[1])),
            float(voxel_size_m),
        )

    def cell(self, xy: tuple[float, float]) -> tuple[int, int]:
        return (int(math.floor((xy[0] - self.origin[0]) / self.voxel_size_m)),
                int(math.floor((xy[1] - self.origin[1]) / self.voxel_size_m)))  # fmt: skip

    def _disc(self, xy: tuple[float, float], region_id: int) -> None:
        ci, cj = self.cell(xy)
        n = int(math.ceil(self.disc_m / self.voxel_size_m))
        X, Y = self.ids.shape
        i0, i1, j0, j1 = max(0, ci - n), min(X, ci + n + 1), max(0, cj - n), min(Y, cj + n + 1)
        if i0 >= i1 or j0 >= j1:
            return
        ii, jj = np.mgrid[i0:i1, j0:j1]
        inside = ((ii - ci) ** 2 + (jj - cj) ** 2) * self.voxel_size_m**2 <= self.disc_m**2
        self.ids[i0:i1, j0:j1][inside] = region_id

    def place(self, xy: tuple[float, float], region_id: int) -> None:
        """Mark region ``region_id`` (>= 1) around ``xy`` and along the lines to the earlier points of
        the same region within ``join_m``."""
        self._disc(xy, region_id)
        step = max(self.voxel_size_m, self.disc_m / 2)
        for rid, other in self.points:
            d = math.dist(xy, other)
            if rid != region_id or d >= self.join_m or d < 1e-9:
                continue
            for t in np.linspace(0.0, 1.0, int(math.ceil(d / step)) + 1)[1:-1]:
                self._disc((xy[0] + t * (other[0] - xy[0]), xy[1] + t * (other[1] - xy[1])), region_id)
        self.points.append((region_id, xy))

    def mask(self, region_id: int) -> np.ndarray:
        """(X, Y) bool: the cells of region ``region_id``."""
        return self.ids == region_id


class GOEState(str, Enum):
    FRONTIER = "frontier"
    POINT = "point"
    TURN = "turn"
    SWITCH = "switch"


@dataclass(frozen=True)
class GOEDecision:
    """What the machine wants this step: explore frontiers, walk to ``goal_xy``, or turn."""

    state: GOEState
    goal_xy: tuple[float, float] | None = None
    region: int | None = None
    """The index of the target region being explored (None in frontier exploration)."""


@dataclass
class GOEMachine:
    """The goal-oriented state machine (module docstring). ``n_regions`` target regions, indexed by
    their order in the parse. Candidates come in through ``offer``; ``step`` says what to do;
    ``reached`` / ``unreachable`` report on the goal point walked to."""

    n_regions: int
    points_per_region: int = 3
    turn_steps: int = 3
    visited_radius_m: float = 0.5
    state: GOEState = GOEState.FRONTIER
    region: int | None = None
    goal: tuple[float, float] | None = None
    used: int = 0  # goal points of the current region so far
    turns_left: int = 0
    candidates: dict[int, list[tuple[float, float]]] = field(default_factory=dict)
    visited: list[tuple[float, float]] = field(default_factory=list)
    done: set[int] = field(default_factory=set)

    def offer(self, region: int, xy: tuple[float, float]) -> bool:
        """A prompt point placed in target region ``region``: a candidate unless it lies within
        ``visited_radius_m`` of a goal point visited (or it is the region's own repeat)."""
        if region in self.done or self._near_visited(xy):
            return False
        self.candidates.setdefault(region, []).append(xy)
        return True

    def _near_visited(self, xy: tuple[float, float]) -> bool:
        return any(math.dist(xy, v) < self.visited_radius_m for v in self.visited)

    def _open_region(self) -> int | None:
        for r in range(self.n_regions):
            if r not in self.done and any(not self._near_visited(c) for c in self.candidates.get(r, ())):
                return r
        return None

    def step(
        self, pick: Callable[[int, Sequence[tuple[float, float]]], tuple[float, float] | None]
    ) -> GOEDecision:
        """This step's decision. ``pick(region, candidates)`` chooses the next goal point of a region
        (the best-valued candidate, or a cell of its patch when ``candidates`` is empty); None when
        the region has nothing left."""
        if self.state == GOEState.TURN:
            self.turns_left -= 1
            if self.turns_left <= 0:
                self.state = GOEState.SWITCH if self.used >= self.points_per_region else GOEState.POINT
                self.goal = None
            return GOEDecision(GOEState.TURN, None, self.region)
        if self.state == GOEState.SWITCH:  # the region's points are used up
            self.done.add(self.region)
            self.state, self.region, self.used = GOEState.FRONTIER, None, 0
        if self.state == GOEState.FRONTIER:
            region = self._open_region()
            if region is None:
                return GOEDecision(GOEState.FRONTIER)
            self.state, self.region, self.used, self.goal = GOEState.POINT, region, 0, None
        if self.goal is None:  # choose the region's next goal point (a candidate is used up here only)
            left = [c for c in self.candidates.get(self.region, []) if not self._near_visited(c)]
            goal = pick(self.region, left)
            if goal is None:
                self.done.add(self.region)
                self.state, self.region, self.used = GOEState.FRONTIER, None, 0
                return self.step(pick)
            self.candidates[self.region] = [c for c in left if c != goal]
            self.goal, self.used = goal, self.used + 1
        return GOEDecision(GOEState.POINT, self.goal, self.region)

    def reached(self) -> None:
        """The goal point is reached: the turn steps follow (or the next point, without turns)."""
        if self.goal is not None:
            self.visited.append(self.goal)
        self.goal = None
        if self.turn_steps > 0:
            self.state, self.turns_left = GOEState.TURN, self.turn_steps
        elif self.used >= self.points_per_region:
            self.state = GOEState.SWITCH

    def unreachable(self) -> None:
        """The goal point cannot be walked to: count it visited and choose another."""
        if self.goal is not None:
            self.visited.append(self.goal)
        self.goal = None
        if self.used >= self.points_per_region:
            self.state = GOEState.SWITCH
