"""The straightforward whole-volume numpy TSDF integration of the research code (the reference).

Every voxel of the volume is projected into the image on every frame, gathered and scattered with
numpy, exactly as tsdf-fusion-python does in Explore-EQA / FAST-EQA. It exists to check that the
frustum kernel of ``tsdf.py`` gives the same volume and to measure how much faster the kernel is.
It uses the same arithmetic (float64, nearest pixel, same evaluation order) so that both agree
bit for bit. Voxels are processed in chunks only to bound the memory of the temporaries.
"""

from __future__ import annotations

import numpy as np

from fasteqa.mapping.tsdf import TSDFVolume, check_frame, explore_rule, world_to_camera

_CHUNK_VOXELS = 2_000_000


def integrate_reference(volume: TSDFVolume, depth: np.ndarray, K: np.ndarray, T_world_camera: np.ndarray,
                        obs_weight: float = 1.0) -> int:
    """Fuse one frame into ``volume`` by visiting all of its voxels; returns the number updated."""
    depth, K, T = check_frame(depth, K, T_world_camera)
    volume.check_camera(T)
    volume.n_frames += 1
    cfg = volume.config
    h, w = depth.shape
    d_img = depth.astype(np.float64)
    valid = np.isfinite(d_img) & (d_img > 0.0) & (d_img <= cfg.integrate_max_depth_m)
    d_img = np.where(valid, d_img, 0.0)
    R, t = world_to_camera(T)
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    row0, col0, col1, explore_depth = explore_rule(cfg, h, w)
    trunc = cfg.truncation_m
    v = volume.voxel_size_m
    nx, ny, nz = volume.shape
    tsdf = volume.tsdf.reshape(-1)
    weight = volume.weight.reshape(-1)
    explored = volume.explored.reshape(-1)
    n_updated = 0
    for start in range(0, nx * ny * nz, _CHUNK_VOXELS):
        flat = np.arange(start, min(start + _CHUNK_VOXELS, nx * ny * nz), dtype=np.int64)
        ii, rest = np.divmod(flat, ny * nz)
        jj, kk = np.divmod(rest, nz)
        xw = volume.origin[0] + (ii + 0.5) * v
        yw = volume.origin[1] + (jj + 0.5) * v
        zw = volume.origin[2] + (kk + 0.5) * v
        xc = R[0, 0] * xw + R[0, 1] * yw + R[0, 2] * zw + t[0]
        yc = R[1, 0] * xw + R[1, 1] * yw + R[1, 2] * zw + t[1]
        zc = R[2, 0] * xw + R[2, 1] * yw + R[2, 2] * zw + t[2]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            uf = np.floor(xc * fx / zc + cx + 0.5)
            vf = np.floor(yc * fy / zc + cy + 0.5)
        in_view = (zc > 0) & (uf >= 0) & (uf < w) & (vf >= 0) & (vf < h)
        u = np.where(in_view, uf, 0).astype(np.int64)
        r = np.where(in_view, vf, 0).astype(np.int64)
        d = np.where(in_view, d_img[r, u], 0.0)
        diff = d - zc
        upd = (d > 0) & (diff >= -trunc)
        idx = flat[upd]
        dist = np.minimum(1.0, diff[upd] / trunc)
        w_old = weight[idx].astype(np.float64)
        t_old = tsdf[idx].astype(np.float64)
        w_new = w_old + obs_weight
        tsdf[idx] = (w_old * t_old + obs_weight * dist) / w_new
        weight[idx] = w_new
        n_updated += int(idx.size)
        expl = upd & (r >= row0) & (u >= col0) & (u < col1) & (zc < explore_depth)
        explored[(ii[expl] * ny + jj[expl])] = True
    return n_updated
