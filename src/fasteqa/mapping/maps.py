"""The records the mapper hands out: the 2D maps of a step, doorway / frontier clusters and
planned paths. World frame z-up, metres; cell [i, j] covers origin + [i, i+1) x [j, j+1) * voxel."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Maps2D:
    """The 2D maps at agent height, (X, Y) bool arrays; cell [i, j] covers
    origin + [i, i+1) x [j, j+1) * voxel_size_m. occupied: observed obstacle; free: observed free
    floor; explored: seen by the "explored" part of the camera; reachable: the traversable island
    around the agent; safe: reachable cells at least the agent radius from any non-free cell."""

    occupied: np.ndarray
    free: np.ndarray
    explored: np.ndarray
    reachable: np.ndarray
    safe: np.ndarray
    origin: tuple[float, float]
    voxel_size_m: float


@dataclass(frozen=True, eq=False)
class Frontier:
    """A doorway or frontier cluster: centre in world metres (snapped to a reachable cell), kind
    "doorway" or "frontier", size in cells, priority score (higher first), cells (K, 2) int."""

    center_xy: tuple[float, float]
    kind: str
    size_cells: int
    score: float
    cells: np.ndarray


@dataclass(frozen=True, eq=False)
class PlannedPath:
    """waypoints_xy: (N, 2) world metres from the start to the goal; length_m along them."""

    waypoints_xy: np.ndarray
    length_m: float
