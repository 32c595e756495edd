"""Shared helpers of the mapping tests: small synthetic cameras and spins."""

from __future__ import annotations

import numpy as np
from synthetic_scenes import BoxScene, camera_pose, intrinsics

W, H = 160, 120


K_SMALL = intrinsics(W, H, 120.0)


def spin(scene: BoxScene, x: float, y: float, K: np.ndarray, n: int = 12, yaw0: float = 0.0):
    """Frames (depth, T_world_camera) of a full turn at (x, y)."""
    out = []
    for yaw in yaw0 + np.linspace(0.0, 2 * np.pi, n, endpoint=False):
        T = camera_pose(x, y, float(yaw))
        out.append((scene.render_depth(T, K, H, W), T))
    return out


def explore(mapper, scene: BoxScene, points, K: np.ndarray, n: int = 12):
    """Spin at each (x, y) of ``points``, integrating every frame and updating the maps."""
    for x, y in points:
        for depth, T in spin(scene, x, y, K, n):
            mapper.integrate(depth, K, T)
        mapper.update((x, y))
    return mapper.maps
