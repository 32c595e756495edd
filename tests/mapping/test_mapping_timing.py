"""``run_mapping_benchmark`` (the engine of ``fasteqa bench mapping``)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from mapping_helpers import H, W, spin
from synthetic_scenes import grid_house

from fasteqa.errors import DataFormatError
from fasteqa.mapping.timing import run_mapping_benchmark


def write_frames(path, scene, K, keys=("depth", "K", "T_world_camera", "bounds")):
    frames = spin(scene, 2.0, 2.0, K, n=4) + spin(scene, 5.5, 2.0, K, n=4)
    arrays = {"depth": np.stack([d for d, _ in frames]).astype(np.float32), "K": K,
              "T_world_camera": np.stack([T for _, T in frames]), "bounds": scene.bounds}
    np.savez(path, **{k: arrays[k] for k in keys})
    return len(frames)


def test_benchmark_writes_json_and_maps(tmp_path, K):
    scene = grid_house(2, 1, room_size_m=4.0, furniture=False, seed=5)
    n = write_frames(tmp_path / "frames.npz", scene, K)
    out = tmp_path / "res" / "mapping.json"
    result = run_mapping_benchmark(str(tmp_path / "frames.npz"), 0.1, str(out))
    on_disk = json.loads(out.read_text())
    assert on_disk["frames"] == result["frames"] == n
    assert len(on_disk["integrate_ms"]) == len(on_disk["plan_ms"]) == n
    assert on_disk["integrate_ms_median"] == pytest.approx(float(np.median(on_disk["integrate_ms"])))
    assert on_disk["plan_ms_median"] == pytest.approx(float(np.median(on_disk["plan_ms"])))
    maps = np.load(tmp_path / "res" / "mapping.npz")
    assert maps["occupied"].dtype == bool and maps["occupied"].shape == maps["explored"].shape
    assert maps["occupied"].sum() > 50 and maps["explored"].sum() > 20
    assert float(maps["voxel"]) == 0.1 and float(maps["height_m"]) == 0.4
    assert np.allclose(maps["origin"], scene.bounds[:2, 0])
    # 0.05 m voxels give a grid twice as fine.
    fine = run_mapping_benchmark(str(tmp_path / "frames.npz"), 0.05, str(tmp_path / "fine.json"))
    assert np.load(tmp_path / "fine.npz")["occupied"].shape[0] == 2 * maps["occupied"].shape[0]
    assert fine["frames"] == n


def test_benchmark_reports_missing_keys(tmp_path, K):
    scene = grid_house(1, 1, room_size_m=4.0, furniture=False)
    write_frames(tmp_path / "bad.npz", scene, K, keys=("depth", "K"))
    with pytest.raises(DataFormatError, match=r"bad\.npz: missing key\(s\) T_world_camera, bounds"):
        run_mapping_benchmark(str(tmp_path / "bad.npz"), 0.1, str(tmp_path / "out.json"))
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(DataFormatError, match="junk.npz"):
        run_mapping_benchmark(str(tmp_path / "junk.npz"), 0.1, str(tmp_path / "out.json"))
    np.savez(tmp_path / "shape.npz", depth=np.zeros((2, H, W), np.float32), K=K,
             T_world_camera=np.zeros((3, 4, 4)), bounds=scene.bounds)
    with pytest.raises(DataFormatError, match="T_world_camera must be"):
        run_mapping_benchmark(str(tmp_path / "shape.npz"), 0.1, str(tmp_path / "out.json"))
