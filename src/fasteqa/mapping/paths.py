"""8-connected A* on the reachable grid, line-of-sight path simplification and bounded steps.

Cells that are reachable but not safe (closer than the agent radius to an obstacle or to
unobserved space) cost ``unsafe_cost`` times more, so paths keep their distance from walls where
they can and still squeeze through where they must. Diagonal moves may not cut a blocked corner.
Everything that is not reachable, unobserved space included, is an obstacle.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_SQRT2 = math.sqrt(2.0)


@numba.njit(cache=True)
def _heap_pop(heap_f, heap_n, size):  # pragma: no cover - compiled
    """Remove the minimum of the binary heap of ``size`` entries; returns (node, new size)."""
    node = heap_n[0]
    size -= 1
    if size > 0:
        lf = heap_f[size]
        ln = heap_n[size]
        pos = 0
        while True:
            c = 2 * pos + 1
            if c >= size:
                break
            if c + 1 < size and heap_f[c + 1] < heap_f[c]:
                c += 1
            if heap_f[c] < lf:
                heap_f[pos] = heap_f[c]
                heap_n[pos] = heap_n[c]
                pos = c
            else:
                break
        heap_f[pos] = lf
        heap_n[pos] = ln
    return node, size


@numba.njit(cache=True)
def _heap_push(heap_f, heap_n, size, f, node):  # pragma: no cover - compiled
    """Add (f, node) to the heap, growing its arrays when full; returns (heap_f, heap_n, size)."""
    if size >= heap_f.shape[0]:
        cap = 2 * heap_f.shape[0]
        nf = np.empty(cap)
        nn = np.empty(cap, dtype=np.int64)
        nf[:size] = heap_f[:size]
        nn[:size] = heap_n[:size]
        heap_f = nf
        heap_n = nn
    pos = size
    while pos > 0:
        p = (pos - 1) // 2
        if heap_f[p] > f:
            heap_f[pos] = heap_f[p]
            heap_n[pos] = heap_n[p]
            pos = p
        else:
            break
    heap_f[pos] = f
    heap_n[pos] = node
    return heap_f, heap_n, size + 1


@numba.njit(cache=True)
def _trace_back(parent, s, t, ny):  # pragma: no cover - compiled
    """The cells (N, 2) from node s to node t following ``parent`` links back from t."""
    length = 1
    k = t
    while k != s:
        k = parent[k]
        length += 1
    out = np.empty((length, 2), dtype=np.int64)
    k = t
    for idx in range(length - 1, -1, -1):
        out[idx, 0] = k // ny
        out[idx, 1] = k % ny
        if idx > 0:
            k = parent[k]
    return out


@numba.njit(cache=True)
def _astar_kernel(passable, safe, unsafe_cost, start, goal):  # pragma: no cover - compiled
    """Cell path (N, 2) int64 from start to goal (empty when unreachable)."""
    nx, ny = passable.shape
    n = nx * ny
    g = np.full(n, np.inf)
    parent = -np.ones(n, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    heap_f = np.empty(16 * 1024)
    heap_n = np.empty(16 * 1024, dtype=np.int64)
    s = start[0] * ny + start[1]
    t = goal[0] * ny + goal[1]
    g[s] = 0.0
    heap_f[0] = 0.0
    heap_n[0] = s
    size = 1
    di = (1, -1, 0, 0, 1, 1, -1, -1)
    dj = (0, 0, 1, -1, 1, -1, 1, -1)
    gi, gj = goal[0], goal[1]
    while size > 0:
        node, size = _heap_pop(heap_f, heap_n, size)
        if closed[node]:
            continue
        closed[node] = True
        if node == t:
            break
        ci = node // ny
        cj = node % ny
        for d in range(8):
            ni = ci + di[d]
            nj = cj + dj[d]
            if ni < 0 or ni >= nx or nj < 0 or nj >= ny or not passable[ni, nj]:
                continue
            step = 1.0
            if d >= 4:
                if not passable[ci, nj] or not passable[ni, cj]:
                    continue
                step = _SQRT2
            if not safe[ni, nj]:
                step *= unsafe_cost
            m = ni * ny + nj
            ng = g[node] + step
            if ng < g[m] and not closed[m]:
                g[m] = ng
                parent[m] = node
                ai = abs(ni - gi)
                aj = abs(nj - gj)
                h = max(ai, aj) + (_SQRT2 - 1.0) * min(ai, aj)
                heap_f, heap_n, size = _heap_push(heap_f, heap_n, size, ng + h, m)
    if not closed[t]:
        return np.zeros((0, 2), dtype=np.int64)
    return _trace_back(parent, s, t, ny)


@numba.njit(cache=True)
def _line_clear(mask, a0, a1, b0, b1):  # pragma: no cover - compiled
    """Whether every cell the segment between cell centres a and b passes through is True."""
    n = int(math.ceil(max(abs(b0 - a0), abs(b1 - a1)) * 4.0)) + 1
    for s in range(n + 1):
        f = s / n
        x = a0 + 0.5 + (b0 - a0) * f
        y = a1 + 0.5 + (b1 - a1) * f
        i = int(math.floor(x))
        j = int(math.floor(y))
        if i < 0 or j < 0 or i >= mask.shape[0] or j >= mask.shape[1] or not mask[i, j]:
            return False
    return True


@numba.njit(cache=True)
def _simplify_kernel(cells, mask):  # pragma: no cover - compiled
    """Indices of the cells kept by greedy line-of-sight shortcutting (first and last included)."""
    n = cells.shape[0]
    keep = np.zeros(n, dtype=np.int64)
    m = 0
    keep[m] = 0
    m += 1
    i = 0
    while i < n - 1:
        j = i + 1
        while j + 1 < n and _line_clear(mask, cells[i, 0], cells[i, 1], cells[j + 1, 0], cells[j + 1, 1]):
            j += 1
        keep[m] = j
        m += 1
        i = j
    return keep[:m]


def astar(passable: np.ndarray, safe: np.ndarray, unsafe_cost: float, start: tuple[int, int],
          goal: tuple[int, int]) -> np.ndarray:
    """Cell path (N, 2) int64 from ``start`` to ``goal`` on ``passable`` (empty if none)."""
    if not (passable[start] and passable[goal]):
        return np.zeros((0, 2), dtype=np.int64)
    return _astar_kernel(np.ascontiguousarray(passable), np.ascontiguousarray(safe), float(unsafe_cost),
                         np.asarray(start, dtype=np.int64), np.asarray(goal, dtype=np.int64))


def simplify(cells: np.ndarray, passable: np.ndarray, safe: np.ndarray) -> np.ndarray:
    """Waypoint cells (M, 2) of ``cells`` after line-of-sight shortcuts that stay on safe cells or
    on cells the original path used (so shortcuts never come closer to obstacles than it did)."""
    if len(cells) <= 2:
        return cells
    mask = safe & passable
    mask = mask.copy()
    mask[cells[:, 0], cells[:, 1]] = True
    return cells[_simplify_kernel(np.ascontiguousarray(cells), mask)]


def line_clear(mask: np.ndarray, a: tuple[int, int], b: tuple[int, int]) -> bool:
    """Whether the straight segment between the centres of cells a and b stays on True cells."""
    return bool(_line_clear(mask, int(a[0]), int(a[1]), int(b[0]), int(b[1])))


def walk(waypoints_xy: np.ndarray, max_step_m: float) -> tuple[float, float, float]:
    """(x, y, yaw_rad) at most ``max_step_m`` along the first segment of a simplified path (the
    part a straight move can follow); yaw is the direction of motion (0 for a one-point path)."""
    p = np.asarray(waypoints_xy, dtype=np.float64)
    if len(p) < 2:
        return float(p[0, 0]), float(p[0, 1]), 0.0
    k = 1
    while k < len(p) - 1 and np.hypot(*(p[k] - p[0])) < 1e-9:
        k += 1
    d = p[k] - p[0]
    seg = float(np.hypot(d[0], d[1]))
    if seg < 1e-9:
        return float(p[0, 0]), float(p[0, 1]), 0.0
    f = min(1.0, max_step_m / seg)
    end = p[0] + f * d
    return float(end[0]), float(end[1]), float(math.atan2(d[1], d[0]))
