"""Weighted random frontier sampling (Explore-EQA's planner, Ren et al. 2024).

Each frontier is weighted by exp(term / temperature) factors for the unexplored and free space
ahead of it (along its normal into unexplored space), optionally the smoothed semantic value at
it and ahead of it, and its distance from the agent; the next frontier is sampled with
probability proportional to its weight and kept until reached. The ``explore-eqa`` policy uses it
with a value map; fast-eqa's doorway strategy uses it without value terms as the reference's
frontier fallback (``agent.frontier_fallback`` "weighted").
"""

from __future__ import annotations

import math

import numpy as np

from fasteqa.agent.exploration import Action, FrontierStrategy, leads_somewhere, reachable_unexplored
from fasteqa.agent.peers.explore_eqa_config import ExploreEQAConfig
from fasteqa.mapping import Frontier, Mapper
from fasteqa.mapping.value_map import ValueMap
from fasteqa.records import ActionKind, StepType


def normal_into_unexplored(explored: np.ndarray, cell: tuple[int, int], radius: int = 10) -> np.ndarray:
    """Unit vector (2,) from ``cell`` toward the mean of the unexplored cells within ``radius``
    cells (cells beyond the grid count as unexplored); zeros when none is near."""
    i, j = cell
    di, dj = np.mgrid[-radius : radius + 1, -radius : radius + 1]
    disc = di**2 + dj**2 <= radius * radius
    ii, jj = i + di[disc], j + dj[disc]
    inside = (ii >= 0) & (ii < explored.shape[0]) & (jj >= 0) & (jj < explored.shape[1])
    unexplored = ~inside
    unexplored[inside] = ~explored[ii[inside], jj[inside]]
    if not unexplored.any():
        return np.zeros(2)
    v = np.array([di[disc][unexplored].mean(), dj[disc][unexplored].mean()], dtype=np.float64)
    n = float(np.hypot(*v))
    return v / n if n > 1e-9 else np.zeros(2)


def ray_cells(cell: tuple[int, int], direction: np.ndarray, length: int) -> np.ndarray:
    """(length, 2) int cells from ``cell`` along ``direction`` (may leave the grid)."""
    t = np.arange(length, dtype=np.float64)[:, None]
    return np.round(np.asarray(cell, dtype=np.float64) + t * direction).astype(np.int64)


def _sample(grid: np.ndarray, cells: np.ndarray, outside: float) -> np.ndarray:
    """Values of ``grid`` at ``cells``; ``outside`` where a cell lies beyond the grid."""
    i, j = cells[:, 0], cells[:, 1]
    ok = (i >= 0) & (i < grid.shape[0]) & (j >= 0) & (j < grid.shape[1])
    out = np.full(len(cells), outside, dtype=np.float64)
    out[ok] = grid[i[ok], j[ok]]
    return out


def frontier_log_weights(
    explored: np.ndarray,
    free: np.ndarray,
    value: np.ndarray,
    cells: list[tuple[int, int]],
    agent_cell: tuple[int, int],
    voxel_size_m: float,
    config: ExploreEQAConfig,
    use_value: bool = True,
) -> np.ndarray:
    """log of each frontier's weight, (len(cells),) float64. ``explored``, ``free`` (X, Y) bool and
    ``value`` (X, Y) float (smoothed) share one grid; ``cells`` are the frontier centres."""
    c = config
    n_unexp, n_free, n_val = (
        max(1, int(round(m / voxel_size_m)))
        for m in (c.unexplored_check_m, c.unoccupied_check_m, c.value_check_m)
    )
    out = np.empty(len(cells), dtype=np.float64)
    for k, cell in enumerate(cells):
        normal = normal_into_unexplored(explored, cell)
        unexplored = 1.0 - _sample(explored, ray_cells(cell, normal, n_unexp), 0.0).mean()
        unoccupied = _sample(free, ray_cells(cell, normal, n_free), 0.0).mean()
        log_w = unexplored / c.unexplored_temperature + unoccupied / c.unoccupied_temperature
        if use_value:
            ahead = _sample(value, ray_cells(cell, normal, n_val), 0.0)
            ahead = ahead[ahead > 0]
            log_w += float(_sample(value, np.array([cell]), 0.0)[0]) / c.value_temperature
            log_w += (float(ahead.mean()) if len(ahead) else 0.0) / c.value_direction_temperature
        dist_m = math.dist(cell, agent_cell) * voxel_size_m
        out[k] = log_w - dist_m / c.distance_temperature_m
    return out


def sample_order(log_weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Indices in the order of sampling without replacement, each draw with probability
    proportional to exp(log weight) among those left (Gumbel-max: the first index is drawn from
    the softmax of ``log_weights``)."""
    log_weights = np.asarray(log_weights, dtype=np.float64)
    keys = log_weights + rng.gumbel(size=len(log_weights))
    return np.argsort(-keys, kind="stable")


_OFFERED_M = 0.5  # a spot of unexplored floor this near one offered before is that one
_OFFERS = 3  # times one spot is offered in an episode
_HERE_M = 1.0  # a spot this near the agent is where it stands: not a goal


class ValueWeightedFrontiers(FrontierStrategy):
    """A ``FrontierStrategy``: the committed goal first, then the map's frontiers in sampled order.

    ``here`` (the agent's position, through ``locate``) and ``committed`` (the frontier walked
    toward on the last frontier step, through ``chosen``) follow the policy; the explore-eqa
    policy also sets ``use_value`` each step. ``value_terms``: whether an episode starts with the
    value terms on (False: the reference's fallback, which never fills the value map).
    ``last_weights`` holds the frontiers and log weights of the last draw (reports, tests).

    ``cover``: when the sampled frontiers are used up, offer the reachable floor that the map still
    marks unexplored (``reachable_unexplored``; each spot once per episode) before the house is
    declared explored. Sampling walks to far frontiers and gives more goals up than the scored
    order does, and the visited marks of those goals can hide the frontiers of whole rooms (house
    135 ended "explored" with 43 % of its floor seen); the weighted fallback turns it on."""

    name = "value-weighted-frontiers"

    def __init__(
        self, values: ValueMap, config: ExploreEQAConfig, value_terms: bool = True, cover: bool = False
    ):
        self.values, self.config, self.value_terms, self.cover = values, config, value_terms, cover
        self._offered: list[tuple[float, float]] = []
        self.rng = np.random.default_rng(0)
        self.here: tuple[float, float] = (0.0, 0.0)
        self.use_value = value_terms
        self.committed: tuple[float, float] | None = None
        self.last_weights: list[tuple[Frontier, float]] = []
        self.value_scale = 1.0
        """The value map's values times this are what the frontier weights read (prompt points
        store LSV·GSV divided by its largest value, to keep the map in [0, 1])."""

    def reset(self, rng: np.random.Generator) -> None:
        self.rng, self.committed, self.use_value = rng, None, self.value_terms
        self.last_weights = []
        self._offered = []

    def locate(self, here: tuple[float, float]) -> None:
        self.here = here

    def chosen(self, action: Action) -> None:
        """Keep the frontier of a frontier move as the goal offered first next time."""
        frontier = action.kind == ActionKind.MOVE and action.step_type == StepType.FRONTIER
        self.committed = action.frontier_xy if frontier else None

    def step(self, base, ctx, config: ExploreEQAConfig) -> Action:
        """One frontier step of Explore-EQA's planner through ``base`` (the ``FastEQAPolicy``
        driving this strategy): no value terms for the first ``value_free_steps`` steps, the
        committed goal kept only with ``commit``, and a move's frontier committed to next."""
        self.locate((ctx.pose.x, ctx.pose.y))
        self.use_value = ctx.step >= config.value_free_steps
        if not config.commit:
            self.committed = None
        action = base.decide(ctx)
        self.committed = action.frontier_xy if action.kind == ActionKind.MOVE else None
        return action

    def candidates(self, mapper: Mapper):
        maps = mapper.maps
        if self.committed is not None:
            goal = Frontier(self.committed, "frontier", 1, 0.0, np.empty((0, 2), np.int64))
            if not mapper.is_visited(self.committed) and leads_somewhere(mapper, goal):
                yield goal
            self.committed = None
        frontiers = mapper.frontiers()
        if not frontiers:
            if self.cover:
                yield from self._uncovered(mapper)
            return
        self.values.align(maps.origin, maps.explored.shape, maps.voxel_size_m)
        value = self.values.smoothed(self.config.value_smoothing_m) * self.value_scale
        cells = [mapper.to_cell(f.center_xy) for f in frontiers]
        log_w = frontier_log_weights(
            maps.explored,
            maps.free,
            value,
            cells,
            mapper.to_cell(self.here),
            maps.voxel_size_m,
            self.config,
            self.use_value,
        )
        self.last_weights = list(zip(frontiers, log_w.tolist(), strict=True))
        for k in sample_order(log_w, self.rng):
            yield frontiers[int(k)]
        if self.cover:
            yield from self._uncovered(mapper)

    def _uncovered(self, mapper: Mapper):
        """Reachable floor that still borders unexplored space, nearest first, whatever the
        visited marks say (they are what hid it); each spot at most ``_OFFERS`` times an episode,
        and not the one the agent stands at."""
        for goal in reachable_unexplored(mapper, self.here):
            if math.dist(goal.center_xy, self.here) < _HERE_M:
                continue
            times = sum(1 for p in self._offered if math.dist(goal.center_xy, p) < _OFFERED_M)
            if times >= _OFFERS:
                continue
            self._offered.append(goal.center_xy)
            yield goal
