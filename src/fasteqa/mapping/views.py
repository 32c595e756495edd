"""What a view from where the agent stands would add to the map: unexplored floor in line of sight.

Rays fan out from the agent over the 2D maps (``n_rays`` bearings, samples every half cell up to
``max_range_m``); each ray stops at the first occupied cell or the map edge. A sample on a cell
not yet explored adds the area it sweeps (bearing step x distance x sample step), so the gain of a
heading is the unexplored area its horizontal field of view would see, in m². Used to turn an
in-room look-around toward what is still unseen, and to stop turning once nothing is.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from fasteqa.mapping.maps import Maps2D


@numba.njit(cache=True)
def _ray_gains(occupied, explored, ci, cj, n_rays, n_samples, step_cells, cell_m):  # pragma: no cover
    """(n_rays,) unexplored area (m²) seen along each bearing from the continuous cell position
    (ci, cj) (cell units, cell [i, j] spans [i, i+1) x [j, j+1))."""
    nx, ny = occupied.shape
    d_theta = 2.0 * math.pi / n_rays
    out = np.zeros(n_rays)
    for k in range(n_rays):
        a = k * d_theta
        di, dj = math.cos(a) * step_cells, math.sin(a) * step_cells
        gain = 0.0
        for s in range(1, n_samples + 1):
            i = int(math.floor(ci + s * di))
            j = int(math.floor(cj + s * dj))
            if i < 0 or j < 0 or i >= nx or j >= ny or occupied[i, j]:
                break
            if not explored[i, j]:
                r = s * step_cells * cell_m
                gain += d_theta * r * step_cells * cell_m
        out[k] = gain
    return out


def ray_gains(maps: Maps2D, xy: tuple[float, float], max_range_m: float, n_rays: int = 72) -> np.ndarray:
    """(n_rays,) unexplored area in m² in line of sight along bearings 2πk/n_rays (world frame,
    counter-clockwise from +x) from ``xy``, up to ``max_range_m``."""
    v = maps.voxel_size_m
    ci = (xy[0] - maps.origin[0]) / v
    cj = (xy[1] - maps.origin[1]) / v
    n_samples = max(1, int(max_range_m / (0.5 * v)))
    return _ray_gains(maps.occupied, maps.explored, float(ci), float(cj), int(n_rays), n_samples, 0.5,
                      float(v))


def heading_gains(ray_gain: np.ndarray, hfov_rad: float) -> np.ndarray:
    """(n_rays,) for each bearing 2πk/n as the view's heading: the summed gain of the rays inside
    its horizontal field of view (a circular window sum)."""
    n = len(ray_gain)
    half = int(round(hfov_rad / 2 / (2 * math.pi / n)))
    if 2 * half + 1 > n:  # the view sees all round: every ray once
        return np.full(n, ray_gain.sum())
    padded = np.concatenate([ray_gain[-half:] if half else ray_gain[:0], ray_gain, ray_gain[:half]])
    return np.convolve(padded, np.ones(2 * half + 1), mode="valid")  # n sums of 2·half + 1 rays


def best_turn(maps: Maps2D, xy: tuple[float, float], yaw_rad: float, hfov_rad: float,
              max_range_m: float, n_rays: int = 72) -> tuple[float, float]:
    """(turn_rad in (-π, π], gain_m2): the turn from ``yaw_rad`` to the heading whose view would see
    the most unexplored area, and that area. Ties go to the smaller turn."""
    gains = heading_gains(ray_gains(maps, xy, max_range_m, n_rays), hfov_rad)
    bearings = 2 * math.pi * np.arange(n_rays) / n_rays
    turns = (bearings - yaw_rad + math.pi) % (2 * math.pi) - math.pi
    order = np.lexsort((np.abs(turns), -np.round(gains, 9)))
    k = int(order[0])
    return float(turns[k]), float(gains[k])
