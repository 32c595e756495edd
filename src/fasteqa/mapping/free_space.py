"""2D maps at agent height from the TSDF volume: occupied, free, reachable island and safe area.

A column (cell) of the volume is
- *occupied* when an observed voxel between ``floor_clearance_m`` and ``obstacle_max_height_m``
  lies behind a surface (tsdf < 0);
- *free* when it is not occupied, the voxel at ``free_height_m`` is observed in front of a surface
  (tsdf > 0) and an observed floor surface lies below (a voxel under ``floor_clearance_m`` with
  tsdf < 0: "ground below").
Unobserved cells are neither; for planning they count as occupied. *Traversable* is free plus the
cells the agent's body is known to have covered (the disc of ``init_clearance_m`` around the first
agent position, the path walked since within ``walked_clearance_m``), less the cells where a move
bumped into something; *reachable* is the 8-connected
traversable island holding the agent; *safe* is the reachable area eroded by ``agent_radius_m``.

Column maps are refreshed only inside the voxel boxes that integration touched, so the cost of an
update follows the camera frustum, not the house. The island is labelled inside the bounding box
of everything observed so far.
"""

from __future__ import annotations

import functools

import numba
import numpy as np
from scipy import ndimage

from fasteqa.mapping.config import MappingConfig
from fasteqa.mapping.tsdf import TSDFVolume, dynamic_chunks

EIGHT = np.ones((3, 3), dtype=bool)  # 8-connectivity for ndimage.label


@numba.njit(parallel=True, cache=True)
def _columns_kernel(tsdf, weight, box, k_ground_end, k_obst_end, k_free, occupied, free):  # pragma: no cover
    """Recompute occupied / free for the columns of box = (i0, i1, j0, j1)."""
    i0, i1, j0, j1 = box[0], box[1], box[2], box[3]
    nj = j1 - j0
    for c in numba.prange((i1 - i0) * nj):
        i = i0 + c // nj
        j = j0 + c % nj
        ground = False
        for k in range(0, k_ground_end):
            if weight[i, j, k] > 0 and tsdf[i, j, k] < 0:
                ground = True
                break
        occ = False
        for k in range(k_ground_end, k_obst_end):
            if weight[i, j, k] > 0 and tsdf[i, j, k] < 0:
                occ = True
                break
        occupied[i, j] = occ
        free[i, j] = (not occ) and ground and weight[i, j, k_free] > 0 and tsdf[i, j, k_free] > 0


def disc_offsets(radius_cells: float) -> np.ndarray:
    """(M, 2) int offsets (di, dj) with di² + dj² <= radius², (0, 0) included (read-only, cached)."""
    return _disc_offsets(float(radius_cells))


@functools.lru_cache(maxsize=64)
def _disc_offsets(radius_cells: float) -> np.ndarray:
    r = int(np.floor(radius_cells + 1e-9))
    di, dj = np.mgrid[-r:r + 1, -r:r + 1]
    keep = di * di + dj * dj <= radius_cells * radius_cells + 1e-9
    out = np.stack([di[keep], dj[keep]], axis=1).astype(np.int64)
    out.setflags(write=False)
    return out


def disc_structure(radius_cells: float) -> np.ndarray:
    """A (2r+1, 2r+1) bool disc for morphology."""
    off = disc_offsets(radius_cells)
    r = int(np.abs(off).max()) if len(off) else 0
    s = np.zeros((2 * r + 1, 2 * r + 1), dtype=bool)
    s[off[:, 0] + r, off[:, 1] + r] = True
    return s


Box = tuple[int, int, int, int]


def grow_box(box: Box, margin: int, shape: tuple[int, int]) -> Box:
    """(i0, i1, j0, j1) grown by ``margin`` cells and clipped to ``shape``."""
    i0, i1, j0, j1 = box
    return max(0, i0 - margin), min(shape[0], i1 + margin), max(0, j0 - margin), min(shape[1], j1 + margin)


def shift_box(box: Box | None, by: tuple[int, int]) -> Box | None:
    """``box`` moved by ``by`` cells (the cells padded in before it); None stays None."""
    if box is None:
        return None
    return box[0] + by[0], box[1] + by[0], box[2] + by[1], box[3] + by[1]


def lattice_box(bounds: np.ndarray, voxel_size_m: float) -> np.ndarray:
    """``bounds`` widened in x and y to whole cells of the world lattice (multiples of the voxel)."""
    b = np.asarray(bounds, dtype=np.float64).copy()
    b[:2, 0] = np.floor(b[:2, 0] / voxel_size_m + 1e-9) * voxel_size_m
    b[:2, 1] = np.ceil(b[:2, 1] / voxel_size_m - 1e-9) * voxel_size_m
    return b


def intersect_box(a: Box, b: Box) -> Box:
    """The cells both boxes hold (empty, i1 <= i0 or j1 <= j0, when they do not overlap)."""
    return max(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), min(a[3], b[3])


def union_box(a: tuple[int, int, int, int] | None, b: tuple[int, int, int, int] | None):
    """Smallest box holding both (None is empty)."""
    if a is None:
        return b
    if b is None:
        return a
    return min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3])


class GridMaps:
    """The persistent 2D maps of one volume, refreshed incrementally (see the module docstring)."""

    def __init__(self, volume: TSDFVolume, config: MappingConfig):
        self.volume = volume
        self.config = config
        self.shape = volume.shape[:2]
        self.occupied = np.zeros(self.shape, dtype=bool)
        self.free = np.zeros(self.shape, dtype=bool)
        self.walked = np.zeros(self.shape, dtype=bool)  # where the agent's body has been
        self.blocked = np.zeros(self.shape, dtype=bool)  # where a move bumped into something
        self.clear = np.zeros(self.shape, dtype=bool)  # traversable eroded by the agent radius
        self.observed_box: tuple[int, int, int, int] | None = None
        self._k_ground_end = volume.height_to_index(config.floor_clearance_m)
        self._k_obst_end = volume.height_to_index(config.obstacle_max_height_m) + 1
        self._k_free = volume.height_to_index(config.free_height_m)
        # Centre-to-centre radius: a safe cell's centre is >= agent_radius_m from the near edge of
        # every non-free cell (which lies half a cell closer than that cell's centre).
        self._radius_cells = config.agent_radius_m / config.voxel_size_m + 0.5
        self._erosion = disc_structure(self._radius_cells)

    def pad(self, before: tuple[int, int], after: tuple[int, int]) -> None:
        """Follow ``TSDFVolume.pad_xy``: grow every map by the same cells (new cells unobserved).
        The erosion next to the old border stays exact: outside was not traversable either."""
        pad = ((before[0], after[0]), (before[1], after[1]))
        for name in ("occupied", "free", "walked", "blocked", "clear"):
            setattr(self, name, np.pad(getattr(self, name), pad, constant_values=False))
        self.shape = self.occupied.shape
        self.observed_box = shift_box(self.observed_box, before)

    def set_init_disc(self, cell: tuple[int, int]) -> tuple[int, int, int, int]:
        """Mark the disc of ``init_clearance_m`` around ``cell`` traversable; returns its box."""
        radius = self.config.init_clearance_m / self.config.voxel_size_m
        box = self._stamp(self.walked, np.asarray([cell]), radius)
        self.observed_box = union_box(self.observed_box, box)
        return box

    def set_walked(self, cells: np.ndarray, radius_cells: float) -> tuple[int, int, int, int] | None:
        """Mark the cells within ``radius_cells`` of the polyline through ``cells`` ((N, 2) float
        cell coordinates, N >= 1) traversable; returns their box (None when nothing was marked)."""
        p = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
        if len(p) == 0 or radius_cells <= 0:
            return None
        pts = [p[:1]]
        for a, b in zip(p[:-1], p[1:], strict=True):  # points at most half a cell apart
            n = max(1, int(np.ceil(2.0 * np.hypot(*(b - a)))))
            pts.append(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
        centres = np.unique(np.floor(np.vstack(pts)).astype(np.int64), axis=0)
        box = self._stamp(self.walked, centres, radius_cells)
        self.observed_box = union_box(self.observed_box, box)
        return box

    def _stamp(self, mask: np.ndarray, centres: np.ndarray, radius_cells: float) -> tuple[int, int, int, int]:
        """Set the disc of ``radius_cells`` around each of ``centres`` ((K, 2) int) in ``mask``;
        returns the box of the discs, clipped to the grid."""
        off = (disc_offsets(radius_cells)[None, :, :] + centres[:, None, :]).reshape(-1, 2)
        ok = (off[:, 0] >= 0) & (off[:, 0] < self.shape[0]) & (off[:, 1] >= 0) & (off[:, 1] < self.shape[1])
        off = off[ok]
        mask[off[:, 0], off[:, 1]] = True
        lo, hi = centres.min(axis=0), centres.max(axis=0)
        return grow_box((int(lo[0]), int(hi[0]) + 1, int(lo[1]), int(hi[1]) + 1),
                        int(np.ceil(radius_cells)), self.shape)

    def set_blocked(self, cell: tuple[int, int], radius_cells: float) -> tuple[int, int, int, int]:
        """Mark the disc of ``radius_cells`` around ``cell`` not traversable (a move bumped into
        an obstacle the map does not show); returns its box, to be refreshed."""
        return self._stamp(self.blocked, np.asarray([cell], dtype=np.int64), radius_cells)

    def traversable(self, box: tuple[int, int, int, int]) -> np.ndarray:
        """(free or walked) and not blocked, inside ``box``."""
        i0, i1, j0, j1 = box
        return (self.free[i0:i1, j0:j1] | self.walked[i0:i1, j0:j1]) & ~self.blocked[i0:i1, j0:j1]

    def refresh(self, box: tuple[int, int, int, int]) -> None:
        """Recompute column maps inside ``box`` (i0, i1, j0, j1) and the safe erosion around it."""
        i0, i1, j0, j1 = box
        if i1 <= i0 or j1 <= j0:
            return
        with dynamic_chunks():
            _columns_kernel(self.volume.tsdf, self.volume.weight, np.array(box, dtype=np.int64),
                            self._k_ground_end, self._k_obst_end, self._k_free, self.occupied, self.free)
        self.observed_box = union_box(self.observed_box, box)
        r = int(np.ceil(self._radius_cells))
        outer = grow_box(box, 2 * r, self.shape)
        oi0, oi1, oj0, oj1 = outer
        trav = self.traversable(outer)
        eroded = ndimage.binary_erosion(trav, structure=self._erosion, border_value=0) if r > 0 else trav
        # Cells within r of the outer edge may be wrong (the window hides their neighbours): keep
        # only the box grown by r, which is exact because the window extends r beyond it.
        inner = grow_box(box, r, self.shape)
        ii0, ii1, ij0, ij1 = inner
        self.clear[ii0:ii1, ij0:ij1] = eroded[ii0 - oi0:ii1 - oi0, ij0 - oj0:ij1 - oj0]
        # At the map border the grid edge is a real edge: erosion there is exact as well.

    def reachable(self, cell: tuple[int, int], search_radius_cells: int) -> np.ndarray:
        """(X, Y) bool island of traversable cells 8-connected to ``cell`` (or to the nearest
        traversable cell within ``search_radius_cells``); all False when there is none."""
        out = np.zeros(self.shape, dtype=bool)
        if self.observed_box is None:
            return out
        i0, i1, j0, j1 = self.observed_box
        trav = self.traversable(self.observed_box)
        seed = nearest_true(trav, (cell[0] - i0, cell[1] - j0), search_radius_cells)
        if seed is None:
            return out
        labels, _ = ndimage.label(trav, structure=EIGHT)
        out[i0:i1, j0:j1] = labels == labels[seed]
        return out


def nearest_true(mask: np.ndarray, cell: tuple[int, int], radius_cells: int) -> tuple[int, int] | None:
    """The True cell of ``mask`` nearest to ``cell`` (Euclidean) within ``radius_cells``, or None."""
    ci, cj = int(cell[0]), int(cell[1])
    if 0 <= ci < mask.shape[0] and 0 <= cj < mask.shape[1] and mask[ci, cj]:
        return ci, cj
    i0, i1 = max(0, ci - radius_cells), min(mask.shape[0], ci + radius_cells + 1)
    j0, j1 = max(0, cj - radius_cells), min(mask.shape[1], cj + radius_cells + 1)
    if i1 <= i0 or j1 <= j0:
        return None
    idx = np.argwhere(mask[i0:i1, j0:j1])
    if len(idx) == 0:
        return None
    d2 = (idx[:, 0] + i0 - ci) ** 2 + (idx[:, 1] + j0 - cj) ** 2
    best = int(np.argmin(d2))
    if d2[best] > radius_cells * radius_cells:
        return None
    return int(idx[best, 0] + i0), int(idx[best, 1] + j0)
