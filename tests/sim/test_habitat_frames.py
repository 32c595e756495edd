"""Habitat y-up <-> our z-up conversions and start-pose parsers against hand-computed values."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from fasteqa.errors import DataFormatError
from fasteqa.sim.habitat_frames import (
    C_WORLD_HABITAT,
    T_world_camera_from_habitat,
    habitat_angle_to_yaw,
    habitat_start_from_init_pose,
    habitat_start_from_position_rotation,
    habitat_start_to_pose,
    habitat_to_world,
    parse_quaternion,
    quaternion_wxyz_to_matrix,
    quaternion_wxyz_to_yaw,
    read_init_poses_csv,
    start_pose,
    world_to_habitat,
    wrap_angle,
    yaw_to_quaternion_wxyz,
)
from fasteqa.types import HabitatStart, Pose, Question

SHARED = Path(__file__).resolve().parents[2] / ".." / "shared" / "benchmarks"
S = math.sqrt(0.5)


def test_points_map_x_minus_z_y():
    assert np.allclose(habitat_to_world([1.0, 2.0, 3.0]), [1.0, -3.0, 2.0])
    assert np.allclose(world_to_habitat([1.0, -3.0, 2.0]), [1.0, 2.0, 3.0])
    # habitat up (+y) is our up (+z); habitat forward of the identity agent (-z) is our +y.
    assert np.allclose(habitat_to_world([0, 1, 0]), [0, 0, 1])
    assert np.allclose(habitat_to_world([0, 0, -1]), [0, 1, 0])
    assert np.isclose(np.linalg.det(C_WORLD_HABITAT), 1.0)


def test_point_round_trip_batched():
    p = np.random.default_rng(0).normal(size=(4, 5, 3))
    assert habitat_to_world(p).shape == (4, 5, 3)
    assert np.allclose(world_to_habitat(habitat_to_world(p)), p)
    assert np.allclose(habitat_to_world(world_to_habitat(p)), p)


@pytest.mark.parametrize(
    "q_wxyz, yaw",
    [
        ((1.0, 0.0, 0.0, 0.0), math.pi / 2),  # identity faces -z_h = +y
        ((S, 0.0, S, 0.0), math.pi),  # +90° about +y_h: faces -x_h = -x
        ((S, 0.0, -S, 0.0), 0.0),  # -90° about +y_h: faces +x_h = +x
        ((0.0, 0.0, 1.0, 0.0), -math.pi / 2),  # 180°: faces +z_h = -y
    ],
)
def test_quaternion_to_yaw_hand_values(q_wxyz, yaw):
    assert wrap_angle(quaternion_wxyz_to_yaw(q_wxyz) - yaw) == pytest.approx(0.0, abs=1e-12)


def test_yaw_to_quaternion_hand_values_and_round_trip():
    assert np.allclose(yaw_to_quaternion_wxyz(math.pi / 2), (1, 0, 0, 0))
    assert np.allclose(yaw_to_quaternion_wxyz(0.0), (S, 0, -S, 0))
    assert np.allclose(yaw_to_quaternion_wxyz(math.pi), (S, 0, S, 0))
    for yaw in np.linspace(-3.1, 3.1, 13):
        assert quaternion_wxyz_to_yaw(yaw_to_quaternion_wxyz(yaw)) == pytest.approx(yaw, abs=1e-12)


def test_habitat_angle_is_yaw_plus_quarter_turn():
    assert habitat_angle_to_yaw(0.0) == pytest.approx(math.pi / 2)
    assert habitat_angle_to_yaw(math.pi / 2) == pytest.approx(math.pi)
    assert habitat_angle_to_yaw(3 * math.pi / 2) == pytest.approx(0.0, abs=1e-12)


def test_yaw_ignores_pitch_in_the_quaternion():
    # Explore-EQA style: yaw θ about y, then pitch -30° about x (q_yaw * q_pitch).
    theta, pitch = 0.7, math.radians(-30)
    q_yaw = np.array([math.cos(theta / 2), 0, math.sin(theta / 2), 0])
    q_pitch = np.array([math.cos(pitch / 2), math.sin(pitch / 2), 0, 0])
    w1, x1, y1, z1 = q_yaw
    w2, x2, y2, z2 = q_pitch
    q = (
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )
    assert quaternion_wxyz_to_yaw(q) == pytest.approx(theta + math.pi / 2)
    with pytest.raises(DataFormatError, match="straight up or down"):
        quaternion_wxyz_to_yaw((math.cos(math.pi / 4), math.sin(math.pi / 4), 0, 0))  # looks up


def test_quaternion_matrix_is_a_rotation():
    R = quaternion_wxyz_to_matrix((S, 0, S, 0))  # 90° about +y: x -> -z
    assert np.allclose(R @ [1, 0, 0], [0, 0, -1])
    with pytest.raises(DataFormatError, match="zero length"):
        quaternion_wxyz_to_matrix((0, 0, 0, 0))


def test_T_world_camera_identity_agent_level_camera():
    T = T_world_camera_from_habitat([1.0, 0.2, -3.0], (1, 0, 0, 0), (0, 1.5, 0), (0, 0, 0))
    # camera at (x_h, -z_h, y_h + 1.5); OpenCV x (right) = +x, y (down) = -z, z (forward) = +y.
    assert np.allclose(T[:3, 3], [1.0, 3.0, 1.7])
    assert np.allclose(T[:3, :3], [[1, 0, 0], [0, 0, 1], [0, -1, 0]])
    assert np.allclose(T[3], [0, 0, 0, 1])


def test_T_world_camera_tilt_and_turn():
    tilt = math.radians(-30)
    T = T_world_camera_from_habitat([0, 0, 0], yaw_to_quaternion_wxyz(0.0), (0, 1.5, 0), (tilt, 0, 0))
    assert np.allclose(T[:3, 2], [math.cos(tilt), 0.0, math.sin(tilt)])  # looks along +x, down 30°
    assert np.allclose(T[:3, 0], [0, -1, 0])  # right of +x is -y
    assert np.isclose(np.linalg.det(T[:3, :3]), 1.0)
    # A sensor yawed +90° about y_h on an identity agent looks along -x_h = -x.
    T2 = T_world_camera_from_habitat([0, 0, 0], (1, 0, 0, 0), (0, 1.5, 0), (0, math.pi / 2, 0))
    assert np.allclose(T2[:3, 2], [-1, 0, 0])
    # A sensor offset along +x_h of a +90°-turned agent ends up at -z_h = +y.
    T3 = T_world_camera_from_habitat([0, 0, 0], (S, 0, S, 0), (1.0, 1.5, 0), (0, 0, 0))
    assert np.allclose(T3[:3, 3], [0.0, 1.0, 1.5])


def test_parse_quaternion_orders():
    assert np.allclose(parse_quaternion([S, 0, S, 0]), (S, 0, S, 0))
    assert np.allclose(parse_quaternion([0, S, 0, S], order="xyzw"), (S, 0, S, 0))
    assert np.allclose(parse_quaternion([0, S, 0, S], order="auto"), (S, 0, S, 0))
    assert np.allclose(parse_quaternion([S, 0, S, 0], order="auto"), (S, 0, S, 0))
    assert np.allclose(parse_quaternion([2, 0, 0, 0]), (1, 0, 0, 0))  # normalised
    with pytest.raises(DataFormatError, match="4 finite numbers"):
        parse_quaternion([1, 0, 0])
    with pytest.raises(DataFormatError, match="zero length"):
        parse_quaternion([0, 0, 0, 0])
    with pytest.raises(DataFormatError, match="unknown quaternion order"):
        parse_quaternion([1, 0, 0, 0], order="zyxw")
    with pytest.raises(DataFormatError, match="4 numbers"):
        parse_quaternion(["a", 0, 0, 0])


def test_start_parsers_and_start_pose():
    s = habitat_start_from_init_pose(2.0, 0.1, -1.5, math.pi / 2)
    assert s.position == (2.0, 0.1, -1.5)
    assert np.allclose(s.rotation_wxyz, (S, 0, S, 0))
    assert habitat_start_to_pose(s) == Pose(2.0, 1.5, pytest.approx(math.pi))
    a = habitat_start_from_position_rotation([6.89, 0.07, 1.49], [0.3714, 0.0, 0.9285, 0.0])
    p = habitat_start_to_pose(a)
    theta = 2 * math.atan2(0.9285, 0.3714)
    assert (p.x, p.y) == pytest.approx((6.89, -1.49))
    assert p.yaw_rad == pytest.approx(wrap_angle(theta + math.pi / 2), abs=1e-9)
    q = Question("q", "00001-x", "?", habitat_start=s)
    assert start_pose(q).x == 2.0
    assert start_pose(Question("q", "s", "?", init_pose=Pose(1, 2, 3))) == Pose(1, 2, 3)
    with pytest.raises(DataFormatError, match="no start pose"):
        start_pose(Question("q", "s", "?"))
    with pytest.raises(DataFormatError, match="3 finite numbers"):
        habitat_start_from_position_rotation([1, 2], [1, 0, 0, 0])


def test_read_init_poses_csv(tmp_path):
    f = tmp_path / "poses.csv"
    f.write_text(
        "scene_floor,init_x,init_y,init_z,init_angle\n"
        "00001-UVdNNRcVyV1_0,-0.3,0.12,-0.1,0.0\n"
        "00001-UVdNNRcVyV1_1,-3.2,4.12,2.05,1.5707963267948966\n"
    )
    poses = read_init_poses_csv(f)
    assert set(poses) == {"00001-UVdNNRcVyV1_0", "00001-UVdNNRcVyV1_1"}
    assert poses["00001-UVdNNRcVyV1_1"].position == (-3.2, 4.12, 2.05)
    assert habitat_start_to_pose(poses["00001-UVdNNRcVyV1_0"]).yaw_rad == pytest.approx(math.pi / 2)
    assert habitat_start_to_pose(poses["00001-UVdNNRcVyV1_1"]).yaw_rad == pytest.approx(math.pi)
    bad = tmp_path / "bad.csv"
    bad.write_text("scene_floor,init_x,init_y,init_z,init_angle\na_0,1,2,3,4\nb_0,1,x,3,4\n")
    with pytest.raises(DataFormatError, match=r"bad\.csv:3"):
        read_init_poses_csv(bad)
    cols = tmp_path / "cols.csv"
    cols.write_text("scene_floor,init_x\na_0,1\n")
    with pytest.raises(DataFormatError, match="missing columns"):
        read_init_poses_csv(cols)
    with pytest.raises(DataFormatError, match="cannot read"):
        read_init_poses_csv(tmp_path / "none.csv")


@pytest.mark.skipif(not (SHARED / "hm-eqa" / "scene_init_poses.csv").exists(), reason="no shared benchmarks")
def test_real_hm_eqa_init_angles_are_radians():
    poses = read_init_poses_csv(SHARED / "hm-eqa" / "scene_init_poses.csv")
    assert len(poses) > 1000
    angles = [2 * math.atan2(s.rotation_wxyz[2], s.rotation_wxyz[0]) % (2 * math.pi) for s in poses.values()]
    # Radians: the released values fill [0, 2π) (degrees would reach far beyond 2π).
    assert max(angles) > 6.0 and min(angles) >= 0.0


@pytest.mark.skipif(not (SHARED / "a-eqa" / "aeqa_questions-41.json").exists(), reason="no shared benchmarks")
def test_real_a_eqa_rotations_are_wxyz_yaw_turns():
    items = json.loads((SHARED / "a-eqa" / "aeqa_questions-41.json").read_text())
    for it in items:
        q = parse_quaternion(it["rotation"], order="auto")
        assert np.allclose(q, parse_quaternion(it["rotation"], order="wxyz"))
        assert abs(q[1]) < 1e-6 and abs(q[3]) < 1e-6
        start = habitat_start_from_position_rotation(it["position"], it["rotation"])
        assert isinstance(start, HabitatStart)
        pose = habitat_start_to_pose(start)
        assert pose.x == pytest.approx(it["position"][0]) and pose.y == pytest.approx(-it["position"][2])
