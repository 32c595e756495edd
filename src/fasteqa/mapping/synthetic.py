"""Synthetic box houses with known geometry and an exact depth ray caster.

Used by the mapping tests and benchmark where no simulator is needed (and as a fallback when the
procedural simulator is not installed). A scene is a set of axis-aligned boxes (floor, walls with
door gaps, ceiling, furniture blocks); ``render_depth`` returns the z-depth image an OpenCV
pinhole camera sees, 0 where nothing is hit. Pixel (u, v) looks through the continuous image
point (u, v), the same convention the TSDF projection uses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from fasteqa.errors import ConfigError
from fasteqa.mapping.tsdf import dynamic_chunks


@numba.njit(parallel=True, cache=True)
def _raycast_kernel(boxes, origin, R_world_cam, intr, height_px, width_px, max_depth_m):  # pragma: no cover
    depth = np.zeros((height_px, width_px), dtype=np.float32)
    fx, fy, cx, cy = intr[0], intr[1], intr[2], intr[3]
    for v in numba.prange(height_px):
        for u in range(width_px):
            # Camera-frame direction with z = 1, so the ray parameter is the z-depth.
            dcx = (u - cx) / fx
            dcy = (v - cy) / fy
            d0 = R_world_cam[0, 0] * dcx + R_world_cam[0, 1] * dcy + R_world_cam[0, 2]
            d1 = R_world_cam[1, 0] * dcx + R_world_cam[1, 1] * dcy + R_world_cam[1, 2]
            d2 = R_world_cam[2, 0] * dcx + R_world_cam[2, 1] * dcy + R_world_cam[2, 2]
            best = np.inf
            for b in range(boxes.shape[0]):
                t0 = 0.0
                t1 = best
                ok = True
                for a in range(3):
                    da = d0 if a == 0 else (d1 if a == 1 else d2)
                    lo = boxes[b, 2 * a]
                    hi = boxes[b, 2 * a + 1]
                    if abs(da) < 1e-12:
                        if origin[a] < lo or origin[a] > hi:
                            ok = False
                            break
                    else:
                        ta = (lo - origin[a]) / da
                        tb = (hi - origin[a]) / da
                        if ta > tb:
                            ta, tb = tb, ta
                        t0 = max(t0, ta)
                        t1 = min(t1, tb)
                        if t0 > t1:
                            ok = False
                            break
                if ok and t0 > 1e-6 and t0 < best:
                    best = t0
            if best < max_depth_m:
                depth[v, u] = best
    return depth


def camera_pose(x: float, y: float, yaw_rad: float, height_m: float = 1.5, tilt_deg: float = -30.0,
                floor_z: float = 0.0) -> np.ndarray:
    """T_world_camera (4, 4) of a camera at (x, y, floor_z + height_m) looking along yaw, pitched
    by tilt (OpenCV axes: x right, y down, z forward; no roll)."""
    tilt = math.radians(tilt_deg)
    fwd = np.array([math.cos(yaw_rad) * math.cos(tilt), math.sin(yaw_rad) * math.cos(tilt), math.sin(tilt)])
    right = np.array([math.sin(yaw_rad), -math.cos(yaw_rad), 0.0])
    down = np.cross(fwd, right)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = right, down, fwd
    T[:3, 3] = (x, y, floor_z + height_m)
    return T


def intrinsics(width_px: int = 640, height_px: int = 480, hfov_deg: float = 120.0) -> np.ndarray:
    """K (3, 3) from the horizontal field of view (DESIGN §4.1)."""
    f = (width_px / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
    return np.array([[f, 0.0, width_px / 2.0], [0.0, f, height_px / 2.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True, eq=False)
class BoxScene:
    """A scene of axis-aligned boxes. boxes: (N, 6) [xmin, xmax, ymin, ymax, zmin, zmax] metres.
    bounds: (3, 2) metres, z from the floor (0). doorways: (D, 2) true door centres (x, y)."""

    boxes: np.ndarray
    bounds: np.ndarray
    doorways: np.ndarray
    free_points: np.ndarray  # (P, 2) points known to be free floor, e.g. room centres

    def render_depth(self, T_world_camera: np.ndarray, K: np.ndarray, height_px: int, width_px: int,
                     max_depth_m: float = 10.0) -> np.ndarray:
        """(H, W) float32 z-depth in metres of the boxes seen by the camera, 0 = no hit."""
        T = np.asarray(T_world_camera, dtype=np.float64)
        K = np.asarray(K, dtype=np.float64)
        intr = np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]])
        with dynamic_chunks(8):
            return _raycast_kernel(np.ascontiguousarray(self.boxes, dtype=np.float64), T[:3, 3].copy(),
                                   np.ascontiguousarray(T[:3, :3]), intr, int(height_px), int(width_px),
                                   float(max_depth_m))


def _wall_with_doors(x0, y0, x1, y1, thickness, height, doors):
    """Boxes of an axis-aligned wall from (x0, y0) to (x1, y1) with door gaps (centre, width)
    along it, each gap topped by a lintel from 2.1 m up."""
    horizontal = abs(y1 - y0) < 1e-9
    a0, a1 = (min(x0, x1), max(x0, x1)) if horizontal else (min(y0, y1), max(y0, y1))
    c = y0 if horizontal else x0
    cuts = sorted((dc - dw / 2.0, dc + dw / 2.0) for dc, dw in doors)
    pieces, cur = [], a0
    for lo, hi in cuts:
        pieces.append((cur, lo, 0.0, height))
        pieces.append((lo, hi, min(2.1, height), height))
        cur = hi
    pieces.append((cur, a1, 0.0, height))
    out = []
    for lo, hi, z0, z1 in pieces:
        if hi - lo <= 1e-9 or z1 - z0 <= 1e-9:
            continue
        if horizontal:
            out.append((lo, hi, c - thickness / 2, c + thickness / 2, z0, z1))
        else:
            out.append((c - thickness / 2, c + thickness / 2, lo, hi, z0, z1))
    return out


def grid_house(rooms_x: int, rooms_y: int, room_size_m: float = 5.0, door_width_m: float = 0.9,
               wall_thickness_m: float = 0.15, wall_height_m: float = 2.7, furniture: bool = True,
               seed: int = 0) -> BoxScene:
    """A house of rooms_x x rooms_y square rooms; every pair of neighbouring rooms shares one door
    at a random place along their wall. With ``furniture``, a few low blocks per room."""
    if rooms_x < 1 or rooms_y < 1 or room_size_m < 2 * door_width_m:
        raise ConfigError(f"grid_house needs >= 1x1 rooms larger than two doors, got {rooms_x}x{rooms_y}, "
                          f"{room_size_m} m")
    rng = np.random.default_rng(seed)
    sx, sy, s = rooms_x * room_size_m, rooms_y * room_size_m, room_size_m
    boxes = [(-0.5, sx + 0.5, -0.5, sy + 0.5, -0.3, 0.0), (-0.5, sx + 0.5, -0.5, sy + 0.5, wall_height_m,
                                                           wall_height_m + 0.2)]
    doors = []
    lo_margin = door_width_m / 2 + 0.6
    for ix in range(rooms_x + 1):  # walls of constant x
        x = ix * s
        gaps = []
        for iy in range(rooms_y):
            if 0 < ix < rooms_x:
                yc = iy * s + rng.uniform(lo_margin, s - lo_margin)
                gaps.append((yc, door_width_m))
                doors.append((x, yc))
        boxes += _wall_with_doors(x, 0.0, x, sy, wall_thickness_m, wall_height_m, gaps)
    for iy in range(rooms_y + 1):  # walls of constant y
        y = iy * s
        gaps = []
        for ix in range(rooms_x):
            if 0 < iy < rooms_y:
                xc = ix * s + rng.uniform(lo_margin, s - lo_margin)
                gaps.append((xc, door_width_m))
                doors.append((xc, y))
        boxes += _wall_with_doors(0.0, y, sx, y, wall_thickness_m, wall_height_m, gaps)
    centres = [((ix + 0.5) * s, (iy + 0.5) * s) for ix in range(rooms_x) for iy in range(rooms_y)]
    if furniture:
        for cx, cy in centres:
            for _ in range(2):
                # A block against a random wall, leaving the centre and the doors' surroundings free.
                w, d, h = rng.uniform(0.6, 1.4), rng.uniform(0.4, 0.7), rng.uniform(0.4, 1.0)
                side = rng.integers(4)
                off = rng.uniform(-0.25, 0.25) * s
                half = s / 2 - wall_thickness_m / 2 - 0.05
                if side < 2:
                    bx = cx + off
                    by = cy + (half - d / 2) * (1 if side == 0 else -1)
                    boxes.append((bx - w / 2, bx + w / 2, by - d / 2, by + d / 2, 0.0, h))
                else:
                    by = cy + off
                    bx = cx + (half - d / 2) * (1 if side == 2 else -1)
                    boxes.append((bx - d / 2, bx + d / 2, by - w / 2, by + w / 2, 0.0, h))
    # Drop furniture that would block a door (within 1.2 m of its centre).
    door_arr = np.array(doors, dtype=np.float64).reshape(-1, 2)
    keep = []
    for b in boxes:
        if b[4] == 0.0 and b[5] < 1.5 and len(door_arr):
            bcx, bcy = (b[0] + b[1]) / 2, (b[2] + b[3]) / 2
            reach = 1.2 + max(b[1] - b[0], b[3] - b[2]) / 2
            if np.min(np.hypot(door_arr[:, 0] - bcx, door_arr[:, 1] - bcy)) < reach:
                continue
        keep.append(b)
    bounds = np.array([[-0.1, sx + 0.1], [-0.1, sy + 0.1], [0.0, wall_height_m]])
    return BoxScene(np.array(keep, dtype=np.float64), bounds, door_arr, np.array(centres, dtype=np.float64))


def corridor_house(length_m: float = 8.0, width_m: float = 1.2, wall_height_m: float = 2.7) -> BoxScene:
    """A straight corridor along x, ``width_m`` wide, closed at both ends."""
    t = 0.15
    boxes = [(-0.5, length_m + 0.5, -1.0, width_m + 1.0, -0.3, 0.0),
             (-0.5, length_m + 0.5, -1.0, width_m + 1.0, wall_height_m, wall_height_m + 0.2),
             (0.0, length_m, -t, 0.0, 0.0, wall_height_m),
             (0.0, length_m, width_m, width_m + t, 0.0, wall_height_m),
             (-t, 0.0, -t, width_m + t, 0.0, wall_height_m),
             (length_m, length_m + t, -t, width_m + t, 0.0, wall_height_m)]
    bounds = np.array([[-0.3, length_m + 0.3], [-0.3, width_m + 0.3], [0.0, wall_height_m]])
    return BoxScene(np.array(boxes), bounds, np.zeros((0, 2)), np.array([[length_m / 2, width_m / 2]]))
