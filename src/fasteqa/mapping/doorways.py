"""Narrow-opening (doorway, hallway) candidates, grid DBSCAN clustering and the doorway score.

Candidate rule (paper eq. 1, vectorised with array scans): a free cell with occupied cells within
Δ on both sides along x, or along y. The rule is applied to whole gaps: every free cell of a free
run (along x or y) that is bounded by occupied cells at both ends and at most 2Δ long is a
candidate, not just the one or two central cells whose ±Δ neighbours happen to be wall, so a door
gap gives a cluster as wide as the door and as deep as the wall.

Clustering is DBSCAN on the integer cell coordinates (Euclidean eps in cells, inclusive; a point
is core when at least ``min_samples`` candidates, itself included, lie within eps). Because the
points lie on a grid, the eps-neighbourhood is a fixed set of offsets and the numba kernel below
finds the same clusters as ``sklearn.cluster.DBSCAN(eps, min_samples)`` in O(points x offsets):
identical core points and core partition; a border point reachable from two clusters may be
given to either (as in scikit-learn, where it depends on the visiting order).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from fasteqa.mapping.free_space import disc_offsets


def _runs(mask: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """For every cell: (index of the last False cell before it, first False cell after it) along
    ``axis`` (-1 and n beyond the edges); the run of True cells holding a cell lies in between."""
    n = mask.shape[axis]
    shape = [1] * mask.ndim
    shape[axis] = n
    idx = np.arange(n).reshape(shape)
    blocked = ~mask
    prev = np.maximum.accumulate(np.where(blocked, idx, -1), axis=axis)
    nxt = np.flip(np.minimum.accumulate(np.flip(np.where(blocked, idx, n), axis=axis), axis=axis), axis=axis)
    return prev, nxt


def _bounded_width_np(free: np.ndarray, occupied: np.ndarray, axis: int) -> np.ndarray:
    """NumPy reference of ``_bounded_width`` (the tests compare them)."""
    n = free.shape[axis]
    prev, nxt = _runs(free, axis)
    prev_occ = np.take_along_axis(occupied, np.clip(prev, 0, n - 1), axis=axis) & (prev >= 0)
    next_occ = np.take_along_axis(occupied, np.clip(nxt, 0, n - 1), axis=axis) & (nxt < n)
    return np.where(free & prev_occ & next_occ, nxt - prev - 1, 0)


def _short_runs_np(mask: np.ndarray, max_length: int, axis: int) -> np.ndarray:
    """NumPy reference of ``_short_runs``."""
    prev, nxt = _runs(mask, axis)
    return mask & (nxt - prev - 1 <= max_length)


@numba.njit(cache=True)
def _bounded_width_rows(free, occupied):  # pragma: no cover - compiled
    """_bounded_width along axis 0 (runs down each column j), one pass."""
    n, m = free.shape
    out = np.zeros((n, m), dtype=np.int64)
    for j in range(m):
        i = 0
        while i < n:
            if not free[i, j]:
                i += 1
                continue
            a = i
            while i < n and free[i, j]:
                i += 1
            if a > 0 and i < n and occupied[a - 1, j] and occupied[i, j]:
                for k in range(a, i):
                    out[k, j] = i - a
    return out


@numba.njit(cache=True)
def _short_runs_rows(mask, max_length):  # pragma: no cover - compiled
    """_short_runs along axis 0, one pass."""
    n, m = mask.shape
    out = np.zeros((n, m), dtype=np.bool_)
    for j in range(m):
        i = 0
        while i < n:
            if not mask[i, j]:
                i += 1
                continue
            a = i
            while i < n and mask[i, j]:
                i += 1
            if i - a <= max_length:
                for k in range(a, i):
                    out[k, j] = True
    return out


def _bounded_width(free: np.ndarray, occupied: np.ndarray, axis: int) -> np.ndarray:
    """Width (cells) of the free run along ``axis`` holding each free cell when occupied cells
    bound it at both ends; 0 elsewhere (non-free cells, runs ending in unknown or the edge)."""
    if axis == 0:
        return _bounded_width_rows(free, occupied)
    return _bounded_width_rows(free.T, occupied.T).T


def _short_runs(mask: np.ndarray, max_length: int, axis: int) -> np.ndarray:
    """Cells of ``mask`` whose run of True cells along ``axis`` is at most ``max_length`` long."""
    if axis == 0:
        return _short_runs_rows(mask, int(max_length))
    return _short_runs_rows(mask.T, int(max_length)).T


def doorway_candidates(occupied: np.ndarray, free: np.ndarray, delta_cells: int,
                       max_depth_cells: int | None = None, min_width_cells: int = 1) -> np.ndarray:
    """Both orientations of ``oriented_candidates`` in one mask."""
    gap_x, gap_y = oriented_candidates(occupied, free, delta_cells, max_depth_cells, min_width_cells)
    return gap_x | gap_y


def oriented_candidates(occupied: np.ndarray, free: np.ndarray, delta_cells: int,
                        max_depth_cells: int | None = None,
                        min_width_cells: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(gap_x, gap_y): (X, Y) bool narrow-opening candidates bounded along x and along y: free
    cells with an occupied cell within Δ on both sides along that axis, extended to the whole
    free gap between those occupied cells (a free run bounded by occupied cells at both ends,
    ``min_width_cells`` to 2Δ cells long).

    With ``max_depth_cells``, a gap bounded along one axis must also be at most that many cells
    deep along the other axis, measured over the cells whose bounded gap is at most 2.5Δ wide
    (so that a corridor of slightly varying width counts as one long run): a door gap is as deep as its wall,
    a corridor is long and its cells are dropped, so doors opening onto it stay separate.
    """
    w = 2 * int(delta_cells)
    out = []
    for axis in (0, 1):
        width = _bounded_width(free, occupied, axis)
        gap = (width >= max(1, min_width_cells)) & (width <= w)
        if max_depth_cells is not None:
            loose = (width >= 1) & (width <= w + max(2, int(delta_cells) // 2))
            gap &= _short_runs(loose, max_depth_cells, 1 - axis)
        out.append(gap)
    return out[0], out[1]


@numba.njit(cache=True)
def _grid_dbscan_kernel(cells, offsets, min_samples, shape0, shape1):  # pragma: no cover - compiled
    """DBSCAN labels of distinct cells in [0, shape0) x [0, shape1), neighbours the ``offsets``.
    The index grid is padded by the offsets' reach so that a neighbour is one flat add away."""
    n, m = cells.shape[0], offsets.shape[0]
    r = 0
    for o in range(m):
        r = max(r, abs(offsets[o, 0]), abs(offsets[o, 1]))
    w = shape1 + 2 * r
    index = np.full((shape0 + 2 * r) * w, -1, dtype=np.int32)
    flat = np.empty(n, dtype=np.int64)
    for p in range(n):
        flat[p] = (cells[p, 0] + r) * w + cells[p, 1] + r
        index[flat[p]] = p
    step = np.empty(m, dtype=np.int64)
    for o in range(m):
        step[o] = offsets[o, 0] * w + offsets[o, 1]
    core = np.zeros(n, dtype=np.bool_)
    for p in range(n):
        cnt = 0
        for o in range(m):
            if index[flat[p] + step[o]] >= 0:
                cnt += 1
        core[p] = cnt >= min_samples
    labels = -np.ones(n, dtype=np.int64)
    stack = np.empty(n, dtype=np.int64)
    n_clusters = 0
    for p in range(n):
        if labels[p] >= 0 or not core[p]:
            continue
        labels[p] = n_clusters
        top = 0
        stack[top] = p
        top += 1
        while top > 0:
            top -= 1
            q = stack[top]
            for o in range(m):
                k = index[flat[q] + step[o]]
                if k >= 0 and labels[k] < 0:
                    labels[k] = n_clusters
                    if core[k]:
                        stack[top] = k
                        top += 1
        n_clusters += 1
    return labels


def grid_dbscan(cells: np.ndarray, eps_cells: float, min_samples: int) -> np.ndarray:
    """DBSCAN labels (N,) int64 of distinct integer cells (N, 2); -1 is noise."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    if len(cells) == 0:
        return np.zeros(0, dtype=np.int64)
    lo = cells.min(axis=0)
    local = np.ascontiguousarray(cells - lo)
    hi = local.max(axis=0) + 1
    return _grid_dbscan_kernel(local, disc_offsets(eps_cells), int(min_samples), int(hi[0]), int(hi[1]))


def sized_groups(parts: list[tuple[np.ndarray, np.ndarray]], min_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """The clusters of at least ``min_cells`` cells of each (cells (N, 2), DBSCAN labels (N,)) of
    ``parts``, biggest first, equal sizes in part order then label order (as a stable sort by size
    of the groups of each part's labels 0, 1, ... in turn), each one's cells in their order:
    (cells (M, 2) int64, one cluster after the other, starts (K + 1,) int64: cluster k is
    ``cells[starts[k]:starts[k + 1]]``)."""
    cells, group, sizes = [], [], []
    for part_cells, labels in parts:
        if len(labels) == 0 or labels.max() < 0:
            continue
        counts = np.bincount(labels[labels >= 0])
        keep = labels >= 0
        keep[keep] = counts[labels[keep]] >= min_cells
        cells.append(part_cells[keep])
        group.append(labels[keep] + sum(len(s) for s in sizes))  # one number per group, in order
        sizes.append(np.where(counts >= min_cells, counts, 0))
    if not cells:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(1, dtype=np.int64)
    all_sizes = np.concatenate(sizes)
    rank = np.empty(len(all_sizes), dtype=np.int64)
    by_size = np.argsort(-all_sizes, kind="stable")
    rank[by_size] = np.arange(len(all_sizes))
    order = np.argsort(rank[np.concatenate(group)], kind="stable")
    kept = all_sizes[by_size]
    kept = kept[kept > 0]
    starts = np.concatenate([[0], np.cumsum(kept)]).astype(np.int64)
    return np.ascontiguousarray(np.concatenate(cells)[order], dtype=np.int64), starts


def doorway_score(size_cells: int, max_size_cells: int, span_m: float, explored_fraction: float,
                  distance_to_visited_m: float, span_weight: float, unexplored_weight: float) -> float:
    """size/max_size + span_weight·span + unexplored_weight·(1 - explored fraction of the 7x7
    patch) + log(1 + distance to the nearest visited place), the reference priority."""
    return (size_cells / max(1, max_size_cells) + span_weight * span_m
            + unexplored_weight * (1.0 - explored_fraction) + math.log1p(distance_to_visited_m))


def patch_fraction(mask: np.ndarray, cell: tuple[int, int], half: int = 3) -> float:
    """Fraction of True cells in the (2·half+1)² patch around ``cell`` (clipped at the border)."""
    i, j = cell
    patch = mask[max(0, i - half):i + half + 1, max(0, j - half):j + half + 1]
    return float(patch.mean()) if patch.size else 0.0
