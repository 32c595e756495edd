"""Frontier cells: explored, reachable cells with an unexplored 8-neighbour, clustered.

Used as the fallback of doorway exploration and as the frontier-based exploration (FBE) baseline.
Clusters are 8-connected components of frontier cells (``scipy.ndimage.label``), long ones split
into arcs around the agent; the score prefers
big clusters close to the agent: size/max_size - distance_weight · distance/max_distance.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from fasteqa.mapping.free_space import EIGHT


def frontier_cells(reachable: np.ndarray, explored: np.ndarray) -> np.ndarray:
    """(X, Y) bool: reachable & explored cells with at least one unexplored 8-neighbour.

    Cells beyond the array edge count as explored (arrays may be windows; pass a window one cell
    larger than the region of interest).
    """
    unexplored = ~explored
    near = np.zeros_like(unexplored)
    near[1:, :] |= unexplored[:-1, :]
    near[:-1, :] |= unexplored[1:, :]
    near[:, 1:] |= unexplored[:, :-1]
    near[:, :-1] |= unexplored[:, 1:]
    near[1:, 1:] |= unexplored[:-1, :-1]
    near[:-1, :-1] |= unexplored[1:, 1:]
    near[1:, :-1] |= unexplored[:-1, 1:]
    near[:-1, 1:] |= unexplored[1:, :-1]
    return reachable & explored & near


def frontier_clusters(mask: np.ndarray) -> list[np.ndarray]:
    """Cells (K, 2) int64 of each 8-connected component of ``mask``, in label order."""
    labels, n = ndimage.label(mask, structure=EIGHT)
    if n == 0:
        return []
    idx = np.argwhere(labels > 0)
    lab = labels[idx[:, 0], idx[:, 1]]
    order = np.argsort(lab, kind="stable")
    idx, lab = idx[order], lab[order]
    splits = np.searchsorted(lab, np.arange(2, n + 1))
    return [c.astype(np.int64) for c in np.split(idx, splits)]


def split_cluster(cells: np.ndarray, around: tuple[int, int], max_cells: int) -> list[np.ndarray]:
    """Split a cluster of more than ``max_cells`` cells into arcs of consecutive bearing seen from
    ``around`` (the ring of frontier around the agent becomes several goals)."""
    n = len(cells)
    if n <= max_cells:
        return [cells]
    bearing = np.arctan2(cells[:, 1] - around[1], cells[:, 0] - around[0])
    order = np.argsort(bearing, kind="stable")
    # Start the arcs at the widest bearing gap so that a cluster seen from one side is not cut
    # at the -pi/pi seam.
    b = bearing[order]
    gaps = np.diff(np.append(b, b[0] + 2 * np.pi))
    order = np.roll(order, -int((np.argmax(gaps) + 1) % n))
    k = int(np.ceil(n / max_cells))
    return [cells[part] for part in np.array_split(order, k)]


def frontier_score(size_cells: int, max_size_cells: int, distance_m: float, max_distance_m: float,
                   distance_weight: float) -> float:
    """size/max_size - distance_weight · distance/max_distance (both terms in [0, 1])."""
    return size_cells / max(1, max_size_cells) - distance_weight * distance_m / max(max_distance_m, 1e-6)
