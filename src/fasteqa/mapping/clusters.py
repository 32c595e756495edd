"""Per-cluster measurements of doorway and frontier clusters, compiled (a step scores about a
dozen clusters; in NumPy each measurement costs tens of microseconds of call overhead).

Each kernel returns exactly what its NumPy formulation gives (``tests/mapping`` compares them):
cell coordinates are integers, so the cluster mean is an exact integer sum divided once. The
batch kernels (``cluster_centres``, ``solid_fractions``) measure all the clusters of a step in one
call, concatenated: a big house has several dozen doorway clusters.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def nearest_to_mean(cells, mask, use_mask):  # pragma: no cover - compiled
    """Index of the cell of ``cells`` ((N, 2) int64, N >= 1) nearest to their mean, the first
    one on ties; with ``use_mask``, among the cells where ``mask`` ((X, Y) bool) is True only
    (-1 when it holds none)."""
    n = cells.shape[0]
    si, sj = 0, 0
    for p in range(n):
        si += cells[p, 0]
        sj += cells[p, 1]
    mi, mj = si / n, sj / n
    best, best_d2 = -1, np.inf
    for p in range(n):
        if use_mask and not mask[cells[p, 0], cells[p, 1]]:
            continue
        di, dj = cells[p, 0] - mi, cells[p, 1] - mj
        d2 = di * di + dj * dj
        if d2 < best_d2:
            best, best_d2 = p, d2
    return best


@numba.njit(cache=True)
def solid_fraction(weight, tsdf, cells, k0, k1):  # pragma: no cover - compiled
    """Among the columns of ``cells`` with an observed voxel in layers [k0, k1), the fraction
    holding an observed voxel behind a surface (tsdf < 0); -1 when no column is observed."""
    seen, solid = 0, 0
    for p in range(cells.shape[0]):
        i, j = cells[p, 0], cells[p, 1]
        any_seen, any_solid = False, False
        for k in range(k0, k1):
            if weight[i, j, k] > 0:
                any_seen = True
                if tsdf[i, j, k] < 0:
                    any_solid = True
        if any_seen:
            seen += 1
            if any_solid:
                solid += 1
    return solid / seen if seen else -1.0


@numba.njit(cache=True)
def cluster_centres(cells, starts, safe, reachable):  # pragma: no cover - compiled
    """For each cluster k, ``cells[starts[k]:starts[k + 1]]`` (at least one cell): the index into
    ``cells`` of its cell nearest to its mean among its ``safe`` cells, else among its ``reachable``
    cells, else -1 - the index of the one nearest to the mean among all (``nearest_to_mean``)."""
    n = starts.shape[0] - 1
    out = np.empty(n, dtype=np.int64)
    for k in range(n):
        a = starts[k]
        c = cells[a:starts[k + 1]]
        p = nearest_to_mean(c, safe, True)
        if p < 0:
            p = nearest_to_mean(c, reachable, True)
        out[k] = a + p if p >= 0 else -1 - (a + nearest_to_mean(c, safe, False))
    return out


@numba.njit(cache=True)
def solid_fractions(weight, tsdf, cells, starts, k0, k1):  # pragma: no cover - compiled
    """``solid_fraction`` of each cluster ``cells[starts[k]:starts[k + 1]]``."""
    n = starts.shape[0] - 1
    out = np.empty(n, dtype=np.float64)
    for k in range(n):
        out[k] = solid_fraction(weight, tsdf, cells[starts[k]:starts[k + 1]], k0, k1)
    return out


def concatenated(clusters: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(cells (M, 2) int64, starts (K + 1,) int64) of K clusters of cells, for the batch kernels:
    cluster k is ``cells[starts[k]:starts[k + 1]]``."""
    starts = np.zeros(len(clusters) + 1, dtype=np.int64)
    starts[1:] = np.cumsum([len(c) for c in clusters])
    cells = np.concatenate(clusters) if clusters else np.zeros((0, 2))
    return np.ascontiguousarray(cells, dtype=np.int64).reshape(-1, 2), starts
