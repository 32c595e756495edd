"""3D-Mem's frontiers: regions of seen floor that no camera came near, tracked step to step.

"Explored" here is 3D-Mem's own rule, not the FAST-EQA map's: a floor cell is explored once a
view saw it from within ``explored_radius_m`` (floor plane). A frontier cell is a reachable cell
whose 8 neighbours are all unexplored; frontier regions are the 8-connected groups of them of at
least ``min_cells``, and a region spanning more than ``max_span_deg`` seen from the agent is cut
into arcs of bearing. A region's goal is its cell nearest the agent among those near the region's
mean bearing (the closest edge along its direction). A region that overlaps one of the last step
with IoU above ``keep_iou`` keeps that frontier (its id and glimpse); any other is new and gets
one glimpse image (the policy asks the loop for it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from fasteqa.mapping.frontiers import frontier_clusters
from fasteqa.mapping.value_map import ValueMap, view_cells
from fasteqa.types import Observation

_KEY = 1 << 32  # global lattice cell (i, j) -> one int64 key


@dataclass(eq=False)
class MemFrontier:
    """One frontier: its cells (keys on the world lattice), its goal and its glimpse."""

    id: int
    keys: np.ndarray
    """(K,) int64 sorted keys of its cells on the world lattice (stable as the map grows)."""
    goal_xy: tuple[float, float]
    glimpse: Observation | None = None


class ExploredNear:
    """The floor cells seen from within ``radius_m`` of a camera, on the map's growing grid."""

    def __init__(self, radius_m: float = 1.7):
        self.radius_m = radius_m
        self.grid = ValueMap("max")

    def add(self, obs: Observation, origin: tuple[float, float], voxel_m: float, shape: tuple[int, int]):
        self.grid.align(origin, shape, voxel_m)
        cells = view_cells(obs.depth, obs.K, obs.T_world_camera, origin, voxel_m, shape, self.radius_m * 2)
        if len(cells) == 0:
            return
        cam = np.asarray(obs.T_world_camera, dtype=np.float64)[:2, 3]
        centres = np.asarray(origin) + (cells + 0.5) * voxel_m
        near = np.hypot(*(centres - cam).T) <= self.radius_m
        self.grid.add(cells[near], 1.0)

    def explored(self, origin: tuple[float, float], voxel_m: float, shape: tuple[int, int]) -> np.ndarray:
        self.grid.align(origin, shape, voxel_m)
        return self.grid.value > 0.5


def frontier_regions(reachable: np.ndarray, explored: np.ndarray, min_cells: int) -> list[np.ndarray]:
    """Cells (K, 2) of each region of reachable cells whose 8 neighbours are all unexplored."""
    deep = ndimage.binary_erosion(~explored, structure=np.ones((3, 3), bool), border_value=1)
    return [c for c in frontier_clusters(reachable & deep) if len(c) >= min_cells]


def split_by_bearing(cells: np.ndarray, agent_cell: tuple[int, int], max_span_deg: float) -> list[np.ndarray]:
    """``cells`` cut into arcs of equal bearing width no wider than ``max_span_deg`` seen from
    ``agent_cell`` (whole when narrower)."""
    bearing = np.arctan2(cells[:, 1] - agent_cell[1], cells[:, 0] - agent_cell[0])
    order = np.sort(bearing)
    gaps = np.diff(np.append(order, order[0] + 2 * np.pi))
    start = order[(int(np.argmax(gaps)) + 1) % len(order)]  # after the widest gap: no seam inside
    rel = (bearing - start) % (2 * np.pi)
    span = float(rel.max())
    k = max(1, int(math.ceil(math.degrees(span) / max_span_deg - 1e-9)))
    if k == 1:
        return [cells]
    part = np.minimum((rel / (span / k)).astype(int), k - 1)
    return [cells[part == p] for p in range(k) if np.any(part == p)]


def goal_cell(cells: np.ndarray, agent_cell: tuple[int, int], cone_deg: float = 15.0) -> tuple[int, int]:
    """The region's cell nearest the agent among those within ``cone_deg`` of its mean bearing."""
    d = cells - np.asarray(agent_cell)
    bearing = np.arctan2(d[:, 1], d[:, 0])
    mean = math.atan2(float(np.sin(bearing).mean()), float(np.cos(bearing).mean()))
    off = np.abs((bearing - mean + np.pi) % (2 * np.pi) - np.pi)
    near = off <= math.radians(cone_deg)
    pool = np.nonzero(near)[0] if near.any() else np.arange(len(cells))
    best = pool[int(np.argmin((d[pool] ** 2).sum(axis=1)))]
    return int(cells[best, 0]), int(cells[best, 1])


def lattice_keys(cells: np.ndarray, origin: tuple[float, float], voxel_m: float) -> np.ndarray:
    """Sorted int64 keys of map cells on the world lattice (independent of the map's origin)."""
    off = np.rint(np.asarray(origin) / voxel_m).astype(np.int64)
    g = np.asarray(cells, dtype=np.int64) + off
    return np.unique(g[:, 0] * _KEY + g[:, 1])


def iou(a: np.ndarray, b: np.ndarray) -> float:
    inter = len(np.intersect1d(a, b, assume_unique=True))
    union = len(a) + len(b) - inter
    return inter / union if union else 0.0


def track(
    old: list[MemFrontier],
    regions: list[tuple[np.ndarray, tuple[float, float]]],
    keep_iou: float,
    next_id: int,
) -> tuple[list[MemFrontier], list[MemFrontier]]:
    """(all frontiers now, the new ones among them) from this step's regions ((keys, goal_xy));
    a region overlapping an old frontier with IoU above ``keep_iou`` keeps it (and its glimpse),
    with the region's cells and goal."""
    now, new, taken = [], [], set()
    for keys, goal in regions:
        match = None
        for f in old:
            if f.id not in taken and iou(f.keys, keys) > keep_iou:
                match = f
                break
        if match is not None:
            taken.add(match.id)
            now.append(MemFrontier(match.id, keys, goal, match.glimpse))
        else:
            f = MemFrontier(next_id + len(new), keys, goal)
            new.append(f)
            now.append(f)
    return now, new
