"""``fasteqa bench mapping``: time the mapping core over recorded frames (docs/commands.md).

Input npz keys: ``depth`` (N, H, W) float32 metres, ``K`` (3, 3), ``T_world_camera`` (N, 4, 4),
``bounds`` (3, 2) metres. Each frame is integrated, then one planning step runs with the agent
below the camera: 2D maps, doorways, frontiers and a path to the best goal. Writes a JSON report and,
next to it (same name, ``.npz``), the final 2D maps: ``occupied``, ``explored`` (X, Y) bool,
``origin`` (x, y of cell [0, 0]'s corner), ``voxel`` and ``height_m`` (above the lowest bound).
"""

from __future__ import annotations

import json
import time
import zipfile
from pathlib import Path as FilePath

import numpy as np

from fasteqa.errors import DataFormatError
from fasteqa.mapping.config import MappingConfig
from fasteqa.mapping.mapper import Mapper

REQUIRED_KEYS = ("depth", "K", "T_world_camera", "bounds")


def load_frames(frames_npz: str) -> dict[str, np.ndarray]:
    """The four arrays of a frames file, checked; DataFormatError names the file and the problem."""
    try:
        with np.load(frames_npz, allow_pickle=False) as data:
            missing = [k for k in REQUIRED_KEYS if k not in data.files]
            if missing:
                need = ", ".join(REQUIRED_KEYS)
                raise DataFormatError(f"missing key(s) {', '.join(missing)} (need {need})", path=frames_npz)
            arrays = {k: np.asarray(data[k]) for k in REQUIRED_KEYS}
    except (OSError, ValueError, zipfile.BadZipFile) as e:
        if isinstance(e, DataFormatError):
            raise
        raise DataFormatError(f"cannot read frames npz: {e}", path=frames_npz) from e
    depth, K, T, bounds = arrays["depth"], arrays["K"], arrays["T_world_camera"], arrays["bounds"]
    if depth.ndim != 3 or len(depth) == 0:
        raise DataFormatError(f"depth must be (N, H, W) with N >= 1, got {depth.shape}", path=frames_npz)
    if K.shape != (3, 3):
        raise DataFormatError(f"K must be (3, 3), got {K.shape}", path=frames_npz)
    if T.shape != (len(depth), 4, 4):
        raise DataFormatError(f"T_world_camera must be ({len(depth)}, 4, 4), got {T.shape}", path=frames_npz)
    if bounds.shape != (3, 2):
        raise DataFormatError(f"bounds must be (3, 2), got {bounds.shape}", path=frames_npz)
    return arrays


def warm_up() -> None:
    """Compile (or load from the numba cache) every mapping kernel on a tiny scene."""
    # A 32x24 camera 1.5 m above the floor looking along +x, 30° down, at a flat 2 m depth image.
    tilt = np.radians(-30.0)
    fwd = np.array([np.cos(tilt), 0.0, np.sin(tilt)])
    right = np.array([0.0, -1.0, 0.0])
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = right, np.cross(fwd, right), fwd, (1.0, 0.6, 1.5)
    K = np.array([[16 / np.tan(np.radians(60.0)), 0, 16], [0, 16 / np.tan(np.radians(60.0)), 12], [0, 0, 1]])
    mapper = Mapper(np.array([[0.0, 4.0], [-1.0, 2.0], [0.0, 2.7]]), MappingConfig())
    mapper.integrate(np.full((24, 32), 2.0, dtype=np.float32), K, T)
    mapper.update((1.0, 0.6))
    mapper.doorways()
    mapper.frontiers()
    path = mapper.plan((1.0, 0.6), (1.6, 0.6))
    if path is not None:
        mapper.step_toward(path, 3.0)


def planning_step(mapper: Mapper, agent_xy: tuple[float, float]) -> dict[str, float]:
    """One planning step (2D maps, doorways, frontiers, path to the best goal); times in ms."""
    t0 = time.perf_counter()
    mapper.update(agent_xy)
    t1 = time.perf_counter()
    doors = mapper.doorways()
    t2 = time.perf_counter()
    fronts = mapper.frontiers()
    t3 = time.perf_counter()
    goals = doors or fronts
    path = mapper.plan(agent_xy, goals[0].center_xy) if goals else None
    if path is not None:
        mapper.step_toward(path, 3.0)
    t4 = time.perf_counter()
    return {"maps_ms": 1e3 * (t1 - t0), "doorways_ms": 1e3 * (t2 - t1), "frontiers_ms": 1e3 * (t3 - t2),
            "path_ms": 1e3 * (t4 - t3), "plan_ms": 1e3 * (t4 - t0), "n_doorways": len(doors),
            "n_frontiers": len(fronts)}


def run_mapping_benchmark(frames_npz: str, voxel_size_m: float, out_json: str) -> dict:
    """Integrate every frame, run a planning step after each, write the JSON and the maps npz."""
    frames = load_frames(frames_npz)
    config = MappingConfig(voxel_size_m=float(voxel_size_m))
    warm_up()
    mapper = Mapper(frames["bounds"], config)
    K = frames["K"].astype(np.float64)
    integrate_ms, steps = [], []
    for depth, T in zip(frames["depth"], frames["T_world_camera"], strict=True):
        t0 = time.perf_counter()
        mapper.integrate(depth, K, T)
        integrate_ms.append(1e3 * (time.perf_counter() - t0))
        steps.append(planning_step(mapper, (float(T[0, 3]), float(T[1, 3]))))
    maps = mapper.maps
    out = FilePath(out_json)
    maps_path = out.with_suffix(".npz")
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(maps_path, occupied=maps.occupied, explored=maps.explored,
                        origin=np.array(maps.origin), voxel=np.float64(config.voxel_size_m),
                        height_m=np.float64(config.free_height_m))
    result = {
        "frames": len(integrate_ms),
        "voxel_size_m": config.voxel_size_m,
        "image_size": [int(frames["depth"].shape[2]), int(frames["depth"].shape[1])],
        "grid_shape": list(mapper.volume.shape),
        "integrate_ms": integrate_ms,
        "plan_ms": [s["plan_ms"] for s in steps],
        "integrate_ms_median": float(np.median(integrate_ms)),
        "plan_ms_median": float(np.median([s["plan_ms"] for s in steps])),
    }
    for key in ("maps_ms", "doorways_ms", "frontiers_ms", "path_ms"):
        result[key.replace("_ms", "_ms_median")] = float(np.median([s[key] for s in steps]))
    result["n_doorways"] = steps[-1]["n_doorways"]
    result["n_frontiers"] = steps[-1]["n_frontiers"]
    result["explored_m2"] = float(maps.explored.sum() * config.voxel_size_m ** 2)
    result["maps_npz"] = str(maps_path)
    out.write_text(json.dumps(result, indent=1))
    return result
