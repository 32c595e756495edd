"""Pure conversions between habitat-sim's y-up frame and our z-up world frame, and the benchmarks'
start-pose formats. No habitat-sim import: everything here is numpy and is tested on its own.

Habitat (and HM3D) is y-up: x right, y up, and an agent at the identity rotation faces -z. Our world
(docs/formats.md §1) is z-up with yaw about +z, 0 = +x. The mapping used throughout is

    world = (x_h, -z_h, y_h)        i.e.  x = x_h,  y = -z_h,  z = y_h

a proper rotation (det +1), so distances and handedness are kept. Habitat's identity-rotation agent
faces -z_h, which is +y in our frame: yaw = π/2. A rotation by θ about habitat +y (the HM-EQA
``init_angle``) gives yaw = θ + π/2.

Quaternions are tuples (w, x, y, z) unless a name says otherwise; habitat's ``quat_from_coeffs``
and ``AgentState`` arrays use the coefficient order (x, y, z, w).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from fasteqa.errors import DataFormatError
from fasteqa.types import HabitatStart, Pose, Question

# world = C_WORLD_HABITAT @ habitat (column vectors).
C_WORLD_HABITAT = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
# OpenGL camera (x right, y up, looks along -z) -> OpenCV camera (x right, y down, looks along +z).
GL_TO_CV = np.diag([1.0, -1.0, -1.0])


def wrap_angle(angle_rad: float) -> float:
    """The same angle in (-π, π]."""
    a = math.atan2(math.sin(angle_rad), math.cos(angle_rad))
    return math.pi if a == -math.pi else a


def habitat_to_world(p_h: Sequence[float] | np.ndarray) -> np.ndarray:
    """(..., 3) habitat points (metres) -> (..., 3) float64 world points: (x_h, -z_h, y_h)."""
    p = np.asarray(p_h, dtype=np.float64)
    return np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1)


def world_to_habitat(p_w: Sequence[float] | np.ndarray) -> np.ndarray:
    """(..., 3) world points (metres) -> (..., 3) float64 habitat points: (x, z, -y)."""
    p = np.asarray(p_w, dtype=np.float64)
    return np.stack([p[..., 0], p[..., 2], -p[..., 1]], axis=-1)


def quaternion_wxyz_to_matrix(q_wxyz: Sequence[float]) -> np.ndarray:
    """(3, 3) rotation matrix of a quaternion (w, x, y, z); normalised first."""
    w, x, y, z = (float(v) for v in q_wxyz)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not n > 1e-12:
        raise DataFormatError(f"quaternion {tuple(q_wxyz)} has zero length")
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quaternion_wxyz_to_yaw(q_wxyz: Sequence[float]) -> float:
    """Our yaw (radians, about +z, 0 = +x) of a habitat agent rotation (w, x, y, z).

    The agent's forward axis (-z_h) is rotated, mapped to our frame and projected on the floor, so
    a quaternion with some pitch or roll still gives the heading. Identity -> π/2.
    """
    fwd_h = quaternion_wxyz_to_matrix(q_wxyz) @ np.array([0.0, 0.0, -1.0])
    fwd_w = C_WORLD_HABITAT @ fwd_h
    if math.hypot(fwd_w[0], fwd_w[1]) < 1e-9:
        raise DataFormatError(f"quaternion {tuple(q_wxyz)} points the agent straight up or down")
    return wrap_angle(math.atan2(fwd_w[1], fwd_w[0]))


def yaw_to_quaternion_wxyz(yaw_rad: float) -> tuple[float, float, float, float]:
    """Habitat agent rotation (w, x, y, z) for our yaw: a turn by yaw - π/2 about habitat +y."""
    half = (yaw_rad - math.pi / 2.0) / 2.0
    return (math.cos(half), 0.0, math.sin(half), 0.0)


def habitat_angle_to_yaw(angle_rad: float) -> float:
    """Our yaw of a rotation by ``angle_rad`` about habitat +y (the HM-EQA ``init_angle``)."""
    return wrap_angle(angle_rad + math.pi / 2.0)


def habitat_angle_to_quaternion_wxyz(angle_rad: float) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of a rotation by ``angle_rad`` about habitat +y."""
    return (math.cos(angle_rad / 2.0), 0.0, math.sin(angle_rad / 2.0), 0.0)


def euler_xyz_to_matrix(orientation_rad: Sequence[float]) -> np.ndarray:
    """(3, 3) rotation of a habitat sensor spec ``orientation`` [rx, ry, rz] (radians).

    habitat-sim applies rotateX, rotateY, rotateZ in that order to the sensor node, each rotation
    composed on the left: R = Rz @ Ry @ Rx.
    """
    rx, ry, rz = (float(v) for v in orientation_rad)
    cx, sx = math.cos(rx), math.sin(rx)
    cy, sy = math.cos(ry), math.sin(ry)
    cz, sz = math.cos(rz), math.sin(rz)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def T_world_camera_from_habitat(
    agent_position_h: Sequence[float],
    agent_rotation_wxyz: Sequence[float],
    sensor_position_h: Sequence[float] = (0.0, 1.5, 0.0),
    sensor_orientation_rad: Sequence[float] = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """(4, 4) camera-to-world matrix, OpenCV camera, our z-up world, of a habitat sensor.

    agent_position_h: the agent's position in habitat coordinates (metres); agent_rotation_wxyz:
    its rotation; sensor_position_h / sensor_orientation_rad: the sensor spec's ``position``
    (relative to the agent, habitat axes) and ``orientation`` (Euler x, y, z, radians).
    """
    R_agent = quaternion_wxyz_to_matrix(agent_rotation_wxyz)
    p_sensor_h = np.asarray(agent_position_h, dtype=np.float64) + R_agent @ np.asarray(
        sensor_position_h, dtype=np.float64
    )
    R_h_gl = R_agent @ euler_xyz_to_matrix(sensor_orientation_rad)
    T = np.eye(4)
    T[:3, :3] = C_WORLD_HABITAT @ R_h_gl @ GL_TO_CV
    T[:3, 3] = C_WORLD_HABITAT @ p_sensor_h
    return T


# ----------------------------------------------------------------------------- start poses


def parse_quaternion(values: Sequence[float], order: str = "wxyz", where: str = "rotation") -> tuple[
    float, float, float, float
]:
    """Normalised (w, x, y, z) from four numbers in ``order`` ("wxyz", "xyzw" or "auto").

    "auto" is for files whose convention is not documented: benchmark start rotations are turns
    about habitat +y, which have x = z = 0; the order under which the numbers read as such a turn
    is taken (wxyz when both or neither do).
    """
    try:
        q = [float(v) for v in values]
    except (TypeError, ValueError) as e:
        raise DataFormatError(f"{where} must be 4 numbers, got {values!r}") from e
    if len(q) != 4 or not all(math.isfinite(v) for v in q):
        raise DataFormatError(f"{where} must be 4 finite numbers, got {values!r}")
    if order == "auto":
        as_wxyz_yaw = abs(q[1]) < 1e-6 and abs(q[3]) < 1e-6
        as_xyzw_yaw = abs(q[0]) < 1e-6 and abs(q[2]) < 1e-6
        order = "xyzw" if as_xyzw_yaw and not as_wxyz_yaw else "wxyz"
    if order == "wxyz":
        w, x, y, z = q
    elif order == "xyzw":
        x, y, z, w = q
    else:
        raise DataFormatError(f"unknown quaternion order {order!r}; valid: wxyz, xyzw, auto")
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not n > 1e-9:
        raise DataFormatError(f"{where} {values!r} has zero length")
    return (w / n, x / n, y / n, z / n)


def parse_position(values: Sequence[float], where: str = "position") -> tuple[float, float, float]:
    """(x, y, z) habitat position from three finite numbers."""
    try:
        p = tuple(float(v) for v in values)
    except (TypeError, ValueError) as e:
        raise DataFormatError(f"{where} must be 3 numbers, got {values!r}") from e
    if len(p) != 3 or not all(math.isfinite(v) for v in p):
        raise DataFormatError(f"{where} must be 3 finite numbers, got {values!r}")
    return p  # type: ignore[return-value]


def habitat_start_from_init_pose(x: float, y: float, z: float, angle_rad: float) -> HabitatStart:
    """HM-EQA / MT-HM3D ``init_x, init_y, init_z, init_angle``: a habitat position and a turn in
    radians about habitat +y (the values in the released CSV span [0, 2π); Explore-EQA builds the
    agent rotation with ``quat_from_angle_axis(init_angle, [0, 1, 0])``)."""
    return HabitatStart(
        position=parse_position((x, y, z), "init position"),
        rotation_wxyz=habitat_angle_to_quaternion_wxyz(float(angle_rad)),
    )


def habitat_start_from_position_rotation(
    position: Sequence[float], rotation: Sequence[float], order: str = "wxyz"
) -> HabitatStart:
    """A-EQA ``position`` + ``rotation`` [w, x, y, z], EXPRESS-Bench ``start_position`` +
    ``start_rotation`` (pass order="auto" where the file's convention is unsure)."""
    return HabitatStart(position=parse_position(position), rotation_wxyz=parse_quaternion(rotation, order))


def read_init_poses_csv(path: str | Path) -> dict[str, HabitatStart]:
    """The HM-EQA / MT-HM3D init-pose CSV (scene_floor, init_x, init_y, init_z, init_angle),
    keyed by ``scene_floor`` such as "00001-UVdNNRcVyV1_0". Malformed rows raise DataFormatError
    naming the file and line."""
    path = Path(path)
    out: dict[str, HabitatStart] = {}
    try:
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            need = {"scene_floor", "init_x", "init_y", "init_z", "init_angle"}
            missing = need - set(reader.fieldnames or ())
            if missing:
                raise DataFormatError(f"missing columns {sorted(missing)}", str(path), 1)
            for row in reader:
                line = reader.line_num
                try:
                    out[row["scene_floor"]] = habitat_start_from_init_pose(
                        float(row["init_x"]), float(row["init_y"]), float(row["init_z"]),
                        float(row["init_angle"]),
                    )
                except (TypeError, ValueError) as e:
                    raise DataFormatError(f"bad init pose row: {e}", str(path), line) from e
    except OSError as e:
        raise DataFormatError(f"cannot read init poses: {e}", str(path)) from e
    return out


def habitat_start_to_pose(start: HabitatStart) -> Pose:
    """Our floor pose (x, y, yaw) of a habitat start; its height is the floor of the storey."""
    p = habitat_to_world(start.position)
    return Pose(float(p[0]), float(p[1]), quaternion_wxyz_to_yaw(start.rotation_wxyz))


def start_pose(question: Question) -> Pose:
    """The start pose of a benchmark question in our frame: ``habitat_start`` converted, else
    ``init_pose``. Raises DataFormatError when the question has neither."""
    if question.habitat_start is not None:
        return habitat_start_to_pose(question.habitat_start)
    if question.init_pose is not None:
        return question.init_pose
    raise DataFormatError(f"question {question.question_id!r} has no start pose")
