"""ProceduralSimulator: the Simulator contract for both asset tiers, determinism of metadata and
frames, pose validation, the camera frame and ``make_simulator``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fasteqa.config import CameraConfig
from fasteqa.errors import ConfigError, SceneError
from fasteqa.sim import make_simulator
from fasteqa.sim.base import Simulator, check_simulator
from fasteqa.sim.procedural import HouseConfig, ProceduralSimulator
from fasteqa.sim.procedural.scene import CATEGORIES
from fasteqa.sim.procedural.simulator import camera_pose
from fasteqa.types import Pose

SMALL = CameraConfig(width=160, height=120)


@pytest.mark.parametrize("assets", ["furnished", "primitive"])
def test_check_simulator_passes(assets):
    with ProceduralSimulator(5, assets=assets, camera=SMALL) as sim:
        assert isinstance(sim, Simulator)
        check_simulator(sim, n_moves=6)
        meta = sim.metadata
        assert meta.scene_id == "procedural:5" and meta.categories == CATEGORIES
        assert meta.nav_grid is sim.house.nav_grid and len(meta.objects) > 10
        assert meta.bounds.shape == (3, 2) and meta.bounds[2, 1] == pytest.approx(2.7)


def test_same_seed_gives_identical_metadata_and_frames():
    a = ProceduralSimulator(8, camera=SMALL)
    b = ProceduralSimulator(8, camera=SMALL)
    prim = ProceduralSimulator(8, assets="primitive", camera=SMALL)
    try:
        for m in (a.metadata, b.metadata):
            assert m.rooms == prim.metadata.rooms and m.doorways == prim.metadata.doorways
        assert a.metadata.objects == b.metadata.objects
        assert [o.category for o in a.metadata.objects] == [o.category for o in prim.metadata.objects]
        assert np.array_equal(a.metadata.nav_grid.navigable, prim.metadata.nav_grid.navigable)
        rng_a, rng_b = np.random.default_rng(1), np.random.default_rng(1)
        frames = []
        for sim, rng in ((a, rng_a), (b, rng_b)):
            obs = [sim.reset()]
            obs.append(sim.turn(0.7))
            sim.move_to(*sim.sample_navigable_point(rng), max_step_m=2.0)
            obs.append(sim.observe())
            frames.append(obs)
        for oa, ob in zip(*frames, strict=True):
            for name in ("rgb", "depth", "instance", "semantic", "room", "T_world_camera"):
                assert np.array_equal(getattr(oa, name), getattr(ob, name)), name
            assert oa.pose == ob.pose
    finally:
        for s in (a, b, prim):
            s.close()


def test_default_camera_frame_shows_the_house():
    with ProceduralSimulator(2) as sim:
        obs = sim.reset()
        assert obs.rgb.shape == (480, 640, 3) and obs.depth.shape == (480, 640)
        assert (obs.depth > 0).mean() > 0.9  # indoors: walls, floor and furniture everywhere
        here = sim.metadata.room_at(obs.pose.x, obs.pose.y)
        assert here is not None and here.id in set(np.unique(obs.room).tolist())
        assert obs.depth.max() <= sim.camera.max_depth_m
        sim.close()
        sim.close()  # closing twice is fine


def test_camera_pose_follows_the_opencv_convention():
    cam = CameraConfig(tilt_deg=0.0, height_m=1.2)
    T = camera_pose(Pose(1.0, 2.0, 0.0), cam)
    assert T[:3, 3].tolist() == [1.0, 2.0, 1.2]
    assert np.allclose(T[:3, 2], [1, 0, 0]) and np.allclose(T[:3, 0], [0, -1, 0])
    assert np.allclose(T[:3, 1], [0, 0, -1])
    T = camera_pose(Pose(0.0, 0.0, math.pi / 2), CameraConfig(tilt_deg=-30.0))
    assert np.allclose(T[:3, 2], [0, math.cos(math.radians(30)), -0.5])
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)


def test_invalid_poses_raise_scene_error():
    sim = ProceduralSimulator(3, assets="primitive")
    b = sim.metadata.bounds
    with pytest.raises(SceneError, match="outside the house"):
        sim.reset(Pose(b[0, 1] + 5.0, b[1, 1] + 5.0))
    with pytest.raises(SceneError, match="outside the house"):
        sim.reset(Pose(-3.0, 1.0))
    room = sim.metadata.rooms[1]
    x0, cy = float(np.asarray(room.polygon)[:, 0].min()), room.center[1]
    with pytest.raises(SceneError, match="not navigable"):  # inside the room, against its wall
        sim.reset(Pose(x0 + 0.1, cy))
    bed_or_any = max(sim.metadata.objects, key=lambda o: o.size_m[0] * o.size_m[1] * (o.category != "rug"))
    with pytest.raises(SceneError, match="not navigable"):
        sim.reset(Pose(bed_or_any.position[0], bed_or_any.position[1]))
    with pytest.raises(SceneError, match="non-finite"):
        sim.reset(Pose(float("nan"), 1.0))
    with pytest.raises(SceneError, match="must be a fasteqa.types.Pose"):
        sim.reset((1.0, 2.0))
    with pytest.raises(ConfigError, match="max_step_m"):
        sim.move_to(1.0, 1.0, max_step_m=-1.0)


def test_move_to_limits_and_yaw():
    sim = ProceduralSimulator(6, assets="primitive")
    start = sim.default_start_pose()
    sim._pose = start  # no rendering needed for moves
    rng = np.random.default_rng(3)
    for _ in range(20):
        p = sim.pose
        tx, ty = sim.sample_navigable_point(rng)
        res = sim.move_to(tx, ty, max_step_m=1.0)
        assert res.distance_m <= 1.0 + 1e-9 and res.pose == sim.pose
        if math.hypot(tx - p.x, ty - p.y) > 1e-6:
            assert res.pose.yaw_rad == pytest.approx(math.atan2(ty - p.y, tx - p.x))
    res = sim.move_to(sim.pose.x, sim.pose.y, yaw_rad=1.0)
    assert res.distance_m == 0.0 and res.pose.yaw_rad == pytest.approx(1.0)


@pytest.mark.parametrize("seed", ["3", 2.0, True, -4])
def test_seed_must_be_an_integer(seed):
    with pytest.raises(SceneError, match="seed must be"):
        ProceduralSimulator(seed)


def test_bad_arguments():
    with pytest.raises(ConfigError, match="unknown assets tier 'shiny'"):
        ProceduralSimulator(1, assets="shiny")
    with pytest.raises(ConfigError, match="unknown room type 'attic'"):
        ProceduralSimulator(1, house=HouseConfig(room_types=("hallway", "attic")))


def test_make_simulator(monkeypatch):
    sim = make_simulator("procedural:4", assets="primitive", camera=SMALL, house=HouseConfig())
    assert isinstance(sim, ProceduralSimulator) and sim.scene_id == "procedural:4" and sim.camera == SMALL
    assert sim.metadata.objects == ProceduralSimulator(4, assets="primitive").metadata.objects
    for bad in ("procedural:abc", "procedural:1.5", "procedural:", "procedural:-2"):
        with pytest.raises(SceneError, match="expected procedural:SEED"):
            make_simulator(bad)
    for bad in ("kitchen:3", "", "7", "habitat:"):
        with pytest.raises(SceneError, match="unknown scene"):
            make_simulator(bad)
    with pytest.raises(SceneError, match="unknown options"):
        make_simulator("procedural:1", hm3d_root="/nowhere")
    monkeypatch.delenv("FASTEQA_HM3D_ROOT", raising=False)
    with pytest.raises(SceneError, match="FASTEQA_HM3D_ROOT"):
        make_simulator("habitat:00800-TEEsavR23oF")
