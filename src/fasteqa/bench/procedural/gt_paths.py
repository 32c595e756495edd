"""Ground-truth path lengths for procedural questions, on the simulator's navigation grid.

Approximation (documented in the benchmark rows as ``gt_path_length_m``): the evidence of an object
is "in view" from any navigable point within ``view_radius_m`` (1.5 m) of the object's footprint and
in the object's room; a room is "seen" from any navigable point inside it. Distances are shortest
paths on an 8-connected grid coarsened to about 0.1 m (a cell is free when any of its fine cells
is; diagonal steps need both side cells free), so they overestimate the true geodesic by at most
~8 %. With several things to reach (counting, comparisons, "not in the house"), the path is the
greedy nearest-first tour over their view regions: each leg goes to the nearest region not yet
reached and ends where the shortest path enters it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from fasteqa.errors import SceneError
from fasteqa.types import ObjectInfo, RoomInfo, SceneMetadata

VIEW_RADIUS_M = 1.5


def rooms_at(rooms: Sequence[RoomInfo], x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Room id of each point (even-odd rule on the room polygons), -1 outside every room."""
    out = np.full(x.shape, -1, dtype=np.int32)
    for room in rooms:
        inside = np.zeros(x.shape, dtype=bool)
        pts = room.polygon
        for i in range(len(pts)):
            (xi, yi), (xj, yj) = pts[i], pts[i - 1]
            if yi == yj:
                continue
            crosses = (yi > y) != (yj > y)
            x_cross = (xj - xi) * (y - yi) / (yj - yi) + xi
            inside ^= crosses & (x < x_cross)
        out[inside & (out < 0)] = room.id
    return out


class NavField:
    """Geodesic distance fields over a coarsened copy of ``metadata.nav_grid``."""

    def __init__(self, metadata: SceneMetadata, cell_m: float = 0.1):
        grid = metadata.nav_grid
        if grid is None:
            raise SceneError(f"{metadata.scene_id} has no navigation grid; cannot compute ground-truth paths")
        f = max(1, int(round(cell_m / grid.resolution_m)))
        nav = np.asarray(grid.navigable, dtype=bool)
        nx, ny = -(-nav.shape[0] // f), -(-nav.shape[1] // f)
        padded = np.zeros((nx * f, ny * f), dtype=bool)
        padded[: nav.shape[0], : nav.shape[1]] = nav
        self.free = padded.reshape(nx, f, ny, f).any(axis=(1, 3))
        self.res_m = grid.resolution_m * f
        self.origin = grid.origin
        self.metadata = metadata
        ii, jj = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
        self.cx = self.origin[0] + (ii + 0.5) * self.res_m
        self.cy = self.origin[1] + (jj + 0.5) * self.res_m
        self.room = rooms_at(metadata.rooms, self.cx, self.cy)
        self.node = np.full(self.free.shape, -1, dtype=np.int64)
        self.node[self.free] = np.arange(int(self.free.sum()))
        self.graph = self._graph()
        self._cache: dict[tuple, np.ndarray] = {}

    def _graph(self):
        free, node = self.free, self.node
        nx, ny = free.shape
        rows, cols, weights = [], [], []
        for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
            j0, j1 = max(0, -dj), ny - max(0, dj)  # j range such that j + dj stays on the grid
            here = (slice(0, nx - di), slice(j0, j1))
            there = (slice(di, nx), slice(j0 + dj, j1 + dj))
            ok = free[here] & free[there]
            if di and dj:  # no corner cutting: both side cells must be free
                ok &= free[slice(di, nx), slice(j0, j1)] & free[slice(0, nx - di), slice(j0 + dj, j1 + dj)]
            rows.append(node[here][ok])
            cols.append(node[there][ok])
            weights.append(np.full(int(ok.sum()), self.res_m * math.hypot(di, dj)))
        r, c, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(weights)
        n = int(free.sum())
        sym = (np.concatenate([w, w]), (np.concatenate([r, c]), np.concatenate([c, r])))
        return coo_matrix(sym, shape=(n, n)).tocsr()

    def cell(self, x: float, y: float) -> tuple[int, int] | None:
        i = int(math.floor((x - self.origin[0]) / self.res_m))
        j = int(math.floor((y - self.origin[1]) / self.res_m))
        if 0 <= i < self.free.shape[0] and 0 <= j < self.free.shape[1] and self.free[i, j]:
            return i, j
        return None

    def object_region(self, obj: ObjectInfo, radius_m: float = VIEW_RADIUS_M) -> np.ndarray:
        """(X, Y) bool: free cells in the object's room within radius_m of its rotated footprint."""
        c, s = math.cos(obj.yaw_rad), math.sin(obj.yaw_rad)
        dx, dy = self.cx - obj.position[0], self.cy - obj.position[1]
        u, v = c * dx + s * dy, -s * dx + c * dy
        d = np.hypot(
            np.maximum(np.abs(u) - obj.size_m[0] / 2, 0), np.maximum(np.abs(v) - obj.size_m[1] / 2, 0)
        )
        return self.free & (self.room == obj.room_id) & (d <= radius_m)

    def room_region(self, room_id: int) -> np.ndarray:
        return self.free & (self.room == room_id)

    def field(self, key: tuple, region: np.ndarray) -> np.ndarray:
        """(X, Y) float64 geodesic distance in metres to the nearest cell of ``region`` (inf where
        unreachable); cached under ``key``."""
        if key not in self._cache:
            src = self.node[region]
            out = np.full(self.free.shape, np.inf)
            if src.size:
                dist = dijkstra(self.graph, directed=False, indices=src, min_only=True)
                out[self.free] = dist
            self._cache[key] = out
        return self._cache[key]

    def targets(self, objects: Sequence[int], rooms: Sequence[int]) -> list[tuple[np.ndarray, np.ndarray]]:
        """(region, field) per object id and room id to reach; empty regions are left out."""
        out = []
        for oid in objects:
            region = self.object_region(self.metadata.object(oid))
            if region.any():
                out.append((region, self.field(("obj", oid), region)))
        for rid in rooms:
            region = self.room_region(rid)
            if region.any():
                out.append((region, self.field(("room", rid), region)))
        return out

    def _descend(self, fld: np.ndarray, cell: tuple[int, int]) -> tuple[int, int]:
        """Follow ``fld`` downhill from ``cell`` to the region it measures (where it is 0)."""
        i, j = cell
        nx, ny = fld.shape
        while fld[i, j] > 0:
            best = (fld[i, j], i, j)
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    a, b = i + di, j + dj
                    if 0 <= a < nx and 0 <= b < ny and fld[a, b] < best[0]:
                        best = (fld[a, b], a, b)
            if (best[1], best[2]) == (i, j):
                break
            i, j = best[1], best[2]
        return i, j

    def tour_length(
        self, start_xy: tuple[float, float], targets: list[tuple[np.ndarray, np.ndarray]]
    ) -> float:
        """Greedy nearest-first tour from ``start_xy`` over the targets' regions, metres: each leg
        goes to the nearest region not yet reached and ends where the shortest path enters it
        (inf if a target cannot be reached or the start is off the grid)."""
        cell = self.cell(*start_xy)
        if cell is None or not targets:
            return math.inf
        total, left = 0.0, list(targets)
        while left:
            legs = [float(fld[cell]) for _, fld in left]
            k = int(np.argmin(legs))
            if not math.isfinite(legs[k]):
                return math.inf
            total += legs[k]
            cell = self._descend(left[k][1], cell)
            left.pop(k)
        return total
