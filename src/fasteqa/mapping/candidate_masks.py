"""Doorway candidate masks kept from step to step and recomputed only where the maps changed.

``oriented_candidates`` decides a cell from bounded runs around it:

- its gap width: the free run through it along the gap's axis and the two cells that end that
  run. Only runs up to the loose width W = 2Δ + max(2, Δ // 2) cells matter (2Δ without the
  depth filter): a longer run is neither a gap nor loose. A run of at most W cells holding a cell
  reaches at most W cells from it, ends included, so changing one cell changes the width class of
  cells at most W cells away along that axis, and of no other cells;
- with the depth filter, its depth: the run of loose cells through it along the other axis, which
  matters only up to D = ``max_depth`` cells. The same argument: a change of loose status at one
  cell reaches at most D cells along that axis.

So a change of the occupied or free map at one cell changes the x-bounded candidates at most W
cells away along x and D cells along y (the y-bounded ones: D along x, W along y). Growing the box
of changed cells by ``candidate_margin`` = max(W, D) on both axes gives every cell whose candidate
status may change; recomputing those from a window grown by the margin once more (which holds,
for each of them, every run that decides it) gives exactly what the whole map gives. Cells beyond
the observed window are neither free nor occupied, so the whole-map masks equal those of any
window that holds the observed box with one cell to spare.
"""

from __future__ import annotations

import numpy as np

from fasteqa.mapping.config import MappingConfig
from fasteqa.mapping.doorways import oriented_candidates
from fasteqa.mapping.free_space import Box, grow_box, intersect_box, shift_box, union_box


def doorway_cells(config: MappingConfig) -> tuple[int, int | None, int]:
    """(Δ, max depth or None, min width) of the doorway candidate rule, in cells."""
    v = config.voxel_size_m
    depth = None if config.doorway_max_depth_m is None else int(round(config.doorway_max_depth_m / v))
    return int(round(config.doorway_delta_m / v)), depth, max(1, int(round(config.doorway_min_width_m / v)))


def candidate_margin(delta_cells: int, max_depth_cells: int | None) -> int:
    """How far (cells, along either axis) a change of one cell can change candidates."""
    w = 2 * int(delta_cells)
    if max_depth_cells is None:
        return w
    return max(w + max(2, int(delta_cells) // 2), int(max_depth_cells))


class CandidateMasks:
    """``oriented_candidates`` of a whole (growing) map, kept up to date incrementally.

    ``mark_changed(box)`` notes where the occupied or free map may have changed (the boxes the maps
    were refreshed in); ``update(occupied, free)`` brings ``gap_x`` and ``gap_y`` ((X, Y) bool) up
    to date: it compares the maps with the copy it keeps inside the noted boxes' union and
    recomputes only around the cells that differ."""

    def __init__(self, shape: tuple[int, int], delta_cells: int, max_depth_cells: int | None,
                 min_width_cells: int):
        self.delta, self.depth, self.min_width = int(delta_cells), max_depth_cells, int(min_width_cells)
        self.margin = candidate_margin(self.delta, self.depth)
        self.shape = (int(shape[0]), int(shape[1]))
        self.gap_x = np.zeros(self.shape, dtype=bool)
        self.gap_y = np.zeros(self.shape, dtype=bool)
        self._occupied = np.zeros(self.shape, dtype=bool)  # the maps the masks were computed from
        self._free = np.zeros(self.shape, dtype=bool)
        self._pending: Box | None = None  # where the maps may have changed since the last update
        self.last_box: Box | None = None
        """The box recomputed by the last ``update`` (None when nothing had changed)."""

    def pad(self, before: tuple[int, int], after: tuple[int, int]) -> None:
        """Follow ``GridMaps.pad``: the new cells are unobserved, so they hold no candidate, and a
        run that ended at the old border now ends at an unobserved cell: nothing else changes."""
        pad = ((before[0], after[0]), (before[1], after[1]))
        for name in ("gap_x", "gap_y", "_occupied", "_free"):
            setattr(self, name, np.pad(getattr(self, name), pad, constant_values=False))
        self.shape = self.gap_x.shape
        self._pending = shift_box(self._pending, before)

    def mark_changed(self, box: Box | None) -> None:
        """The maps may have changed inside ``box`` (i0, i1, j0, j1; None: nowhere)."""
        self._pending = union_box(self._pending, box)

    def update(self, occupied: np.ndarray, free: np.ndarray, observed: Box | None = None) -> None:
        """Bring the masks up to date with ``occupied`` / ``free`` ((X, Y) bool, this shape),
        which equal the maps of the last update outside the boxes marked since. ``observed``: a
        box beyond which no cell is free or occupied, so none is a candidate or decides one
        (None: the whole map)."""
        self.last_box = None
        changed = self._changed_box(occupied, free, self._pending)
        self._pending = None
        if changed is None:
            return
        # Beyond the observed box grown by one cell, the cells are as unobserved as those at its
        # border: the windows stop there.
        whole = (0, self.shape[0], 0, self.shape[1])
        within = whole if observed is None else grow_box(observed, 1, self.shape)
        inner = intersect_box(grow_box(changed, self.margin, self.shape), within)
        outer = intersect_box(grow_box(inner, self.margin, self.shape), within)
        o0, o1, p0, p1 = outer
        gx, gy = oriented_candidates(occupied[o0:o1, p0:p1], free[o0:o1, p0:p1], self.delta, self.depth,
                                     self.min_width)
        i0, i1, j0, j1 = inner
        self.gap_x[i0:i1, j0:j1] = gx[i0 - o0:i1 - o0, j0 - p0:j1 - p0]
        self.gap_y[i0:i1, j0:j1] = gy[i0 - o0:i1 - o0, j0 - p0:j1 - p0]
        self.last_box = inner

    def _changed_box(self, occupied: np.ndarray, free: np.ndarray, box: Box | None) -> Box | None:
        """The bounding box of the cells of ``box`` that differ from the kept copy (None: none);
        the copy takes the new values."""
        if box is None:
            return None
        i0, i1, j0, j1 = grow_box(box, 0, self.shape)
        if i1 <= i0 or j1 <= j0:
            return None
        occ, fr = occupied[i0:i1, j0:j1], free[i0:i1, j0:j1]
        diff = (occ != self._occupied[i0:i1, j0:j1]) | (fr != self._free[i0:i1, j0:j1])
        rows = np.flatnonzero(diff.any(axis=1))
        if len(rows) == 0:
            return None
        cols = np.flatnonzero(diff.any(axis=0))
        self._occupied[i0:i1, j0:j1] = occ
        self._free[i0:i1, j0:j1] = fr
        return i0 + int(rows[0]), i0 + int(rows[-1]) + 1, j0 + int(cols[0]), j0 + int(cols[-1]) + 1
