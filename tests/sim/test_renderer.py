"""HouseRenderer against tiny hand-built houses with analytically known images."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fasteqa.config import CameraConfig
from fasteqa.errors import ConfigError, RenderError
from fasteqa.sim.procedural.scene import CATEGORIES, House, WallSegment
from fasteqa.types import DoorwayInfo, ObjectInfo, RoomInfo

renderer_mod = pytest.importorskip("fasteqa.sim.procedural.renderer")
HouseRenderer = renderer_mod.HouseRenderer

WALL_H = 2.7
THICK = 0.1
PALETTE = {
    "red": (0.8, 0.1, 0.1),
    "white": (0.9, 0.9, 0.9),
    "oak": (0.7, 0.5, 0.3),
    "pale blue": (0.7, 0.8, 0.9),
    "sage": (0.6, 0.7, 0.6),
    "black": (0.05, 0.05, 0.05),
    "blue": (0.15, 0.3, 0.7),
}
CAM = CameraConfig(width=160, height=120)


def pose(x: float, y: float, yaw: float, height: float = 1.5, tilt_deg: float = 0.0) -> np.ndarray:
    """Camera-to-world (OpenCV axes) at (x, y, height) looking along yaw, pitched by tilt."""
    t = math.radians(tilt_deg)
    fwd = np.array([math.cos(yaw) * math.cos(t), math.sin(yaw) * math.cos(t), math.sin(t)])
    right = np.array([math.sin(yaw), -math.cos(yaw), 0.0])
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = right, np.cross(fwd, right), fwd, (x, y, height)
    return T


def box_walls(x0, y0, x1, y1, room_id, color, skip=()):
    pts = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    return [
        WallSegment(pts[i], pts[(i + 1) % 4], THICK, 0.0, WALL_H, (room_id, -1), (color, None))
        for i in range(4)
        if i not in skip
    ]


def one_room(objects=()) -> House:
    """A 4 x 3 m room (walls centred on its edges), its inner wall faces at x = 3.95 etc."""
    room = RoomInfo(1, "bedroom", "bedroom", ((0, 0), (4, 0), (4, 3), (0, 3)), "oak", "pale blue")
    return House(
        0,
        (room,),
        (),
        tuple(box_walls(0, 0, 4, 3, 1, "pale blue")),
        tuple(objects),
        CATEGORIES,
        np.array([[0.0, 4.0], [0.0, 3.0], [0.0, WALL_H]]),
        WALL_H,
    )


def two_rooms(objects=()) -> House:
    """Room 1 (0..4 x 0..3) and room 2 (4..7 x 0..3), a 1 m door at (4, 1.5), no wall at y = 3 of room 2."""
    r1 = RoomInfo(1, "bedroom", "bedroom", ((0, 0), (4, 0), (4, 3), (0, 3)), "oak", "pale blue")
    r2 = RoomInfo(2, "kitchen", "kitchen", ((4, 0), (7, 0), (7, 3), (4, 3)), "oak", "sage")
    walls = box_walls(0, 0, 4, 3, 1, "pale blue", skip=(1,))
    walls += [
        WallSegment((4, 0), (7, 0), THICK, 0.0, WALL_H, (2, -1), ("sage", None)),
        WallSegment((7, 0), (7, 3), THICK, 0.0, WALL_H, (2, -1), ("sage", None)),
        WallSegment((4, 0), (4, 1.0), THICK, 0.0, WALL_H, (1, 2), ("pale blue", "sage")),
        WallSegment((4, 2.0), (4, 3), THICK, 0.0, WALL_H, (1, 2), ("pale blue", "sage")),
        WallSegment((4, 1.0), (4, 2.0), THICK, 2.05, WALL_H, (1, 2), ("pale blue", "sage")),
    ]
    door = DoorwayInfo(1, (4.0, 1.5), 1.0, (1, 2), "door", "open")
    return House(
        0,
        (r1, r2),
        (door,),
        tuple(walls),
        tuple(objects),
        CATEGORIES,
        np.array([[0.0, 7.0], [0.0, 3.0], [0.0, WALL_H]]),
        WALL_H,
    )


def bed(color="red", model=None) -> ObjectInfo:
    return ObjectInfo(7, "bed", 1, (3.0, 1.5, 0.3), (1.6, 1.2, 0.6), 0.0, color, None, model)


def lamp(state: str) -> ObjectInfo:
    return ObjectInfo(8, "lamp", 1, (3.0, 1.5, 0.8), (0.4, 0.4, 1.6), 0.0, "white", state)


@pytest.fixture
def render():
    made = []

    def _render(house, T, assets="primitive", camera=CAM):
        r = HouseRenderer(house, camera, assets, palette=PALETTE)
        made.append(r)
        return r.render(T)

    yield _render
    for r in made:
        r.close()


def backproject(depth: np.ndarray, K: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(H, W, 3) world points of every pixel (OpenCV pixel centres at integer coordinates)."""
    H, W = depth.shape
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    x = (u - K[0, 2]) / K[0, 0] * depth
    y = (v - K[1, 2]) / K[1, 1] * depth
    p = np.stack([x, y, depth.astype(np.float64)], -1)
    return p @ T[:3, :3].T + T[:3, 3]


def test_depth_at_centre_is_analytic_distance(render):
    rgb, depth, inst, sem, room = render(one_room(), pose(1.0, 1.5, 0.0))
    assert rgb.shape == (120, 160, 3) and rgb.dtype == np.uint8
    assert depth.dtype == np.float32 and inst.dtype == sem.dtype == room.dtype == np.int32
    assert depth[60, 80] == pytest.approx(2.95, abs=3e-3)  # inner face of the wall at x = 4
    assert sem[60, 80] == CATEGORIES.index("wall") and inst[60, 80] == 0 and room[60, 80] == 1
    # looking down 30 degrees from 1.5 m: the optical axis meets the floor 3 m away
    _, depth, _, sem, _ = render(one_room(), pose(0.5, 1.5, 0.0, tilt_deg=-30.0))
    assert depth[60, 80] == pytest.approx(3.0, abs=3e-3)
    assert sem[60, 80] == CATEGORIES.index("floor")


def test_projection_matches_K(render):
    """Back-projected wall and floor pixels lie on their planes: the image follows K exactly."""
    T = pose(1.0, 1.5, 0.3, tilt_deg=-20.0)
    _, depth, _, sem, _ = render(one_room(), T)
    P = backproject(depth, CAM.intrinsics.K, T)
    floor = sem == CATEGORIES.index("floor")
    assert floor.sum() > 1000
    assert np.abs(P[floor][:, 2]).max() < 5e-3
    far_wall = (np.abs(P[..., 0] - 3.95) < 0.1) & (P[..., 1] > 0.2) & (P[..., 1] < 2.8)
    wall = (sem == CATEGORIES.index("wall")) & far_wall
    assert wall.sum() > 500
    assert np.abs(P[wall][:, 0] - 3.95).max() < 5e-3


def test_known_point_projects_where_K_says(render):
    """A small cube's image is centred on K @ X of its centre (right/left not mirrored)."""
    X = np.array([2.5, 2.0, 1.8])  # ahead, left and above a camera looking along +x
    card = ObjectInfo(5, "rug", 1, tuple(X), (0.01, 0.2, 0.2), 0.0, "red")  # a square facing the camera
    T = pose(0.5, 1.5, 0.0)
    cam = CameraConfig()
    _, _, inst, _, _ = render(one_room([card]), T, camera=cam)
    p = np.linalg.inv(T)[:3, :3] @ X + np.linalg.inv(T)[:3, 3]
    uv = (cam.intrinsics.K @ p)[:2] / p[2]
    vs, us = np.nonzero(inst == 5)
    assert len(us) > 200
    assert us.mean() == pytest.approx(uv[0], abs=0.3) and vs.mean() == pytest.approx(uv[1], abs=0.3)
    assert uv[0] < cam.width / 2 and uv[1] < cam.height / 2  # +y is left, up is up


def test_label_ids_at_known_pixels(render):
    T = pose(1.0, 1.5, 0.0, tilt_deg=-30.0)
    obj = bed()
    _, depth, inst, sem, room = render(one_room([obj]), T)
    # the ray through the image centre meets the duvet top (z = 0.53 * 0.6 m) first
    assert inst[60, 80] == 7 and sem[60, 80] == CATEGORIES.index("bed") and room[60, 80] == 1
    assert depth[60, 80] == pytest.approx((1.5 - 0.53 * 0.6) / math.sin(math.radians(30)), abs=5e-3)
    assert set(np.unique(inst)) == {0, 7}
    assert sem[119, 80] == CATEGORIES.index("floor") and room[119, 80] == 1 and inst[119, 80] == 0


def test_outside_is_background(render):
    """Through a doorway to nowhere: depth 0, semantic background, room -1."""
    house = two_rooms()
    T = pose(2.0, 1.5, 0.0)  # looks through the door into room 2 whose far wall at y=3 is missing
    _, depth, _, sem, room = render(house, T)
    assert room[60, 80] == 2 and depth[60, 80] == pytest.approx(4.95, abs=3e-3)  # room 2's wall x=7
    _, depth, _, sem, room = render(house, pose(5.5, 1.5, math.pi / 2))  # into the missing wall
    assert depth[60, 80] == 0.0 and sem[60, 80] == 0 and room[60, 80] == -1


def test_max_depth_is_zeroed(render):
    cam = CameraConfig(width=160, height=120, max_depth_m=2.0)
    _, depth, _, _, _ = render(one_room(), pose(1.0, 1.5, 0.0), camera=cam)
    assert depth[60, 80] == 0.0 and depth.max() <= 2.0


def test_culling_is_conservative(render):
    """Drawing only the visible rooms and objects gives the same image as drawing everything."""
    other = ObjectInfo(9, "sofa", 2, (5.5, 2.5, 0.4), (0.9, 2.0, 0.8), math.pi, "red")
    behind = ObjectInfo(4, "plant", 1, (0.4, 0.4, 0.5), (0.4, 0.4, 1.0), 0.0, "white")
    house = two_rooms([bed(), other, behind])
    r = HouseRenderer(house, CAM, "primitive", palette=PALETTE)
    try:
        poses = (
            pose(1.0, 1.5, 0.0),
            pose(1.0, 0.5, 0.4),
            pose(6.5, 1.0, math.pi),
            pose(1, 1.5, math.pi),
            pose(2.0, 2.0, -2.0, tilt_deg=-30.0),
        )
        for T in poses:
            culled = r.render(T)
            r.visible_objects = lambda T: None  # draw everything
            full = r.render(T)
            del r.visible_objects
            for a, b in zip(culled, full, strict=True):
                np.testing.assert_array_equal(a, b)
        assert r.visible_rooms(pose(1.0, 1.5, math.pi)) == {1}  # facing away from the door
        assert r.visible_rooms(pose(1.0, 1.5, 0.0)) == {1, 2}
        assert r.visible_rooms(pose(-3.0, 1.5, 0.0)) is None  # outside every room: draw all
        # looking along +x from (1, 1.5): the plant behind the camera is culled, the bed is not
        assert r.visible_objects(pose(1.0, 1.5, 0.0)).tolist() == [True, True, False]
        assert r.visible_objects(pose(1.0, 1.5, math.pi)).tolist() == [False, False, True]
    finally:
        r.close()


def test_lamp_on_is_bright(render):
    T = pose(1.0, 1.5, 0.0, tilt_deg=-10.0)
    on = render(one_room([lamp("on")]), T)
    off = render(one_room([lamp("off")]), T)
    shade = on[2] == 8
    assert shade.sum() > 20
    assert on[0][shade].mean() > off[0][shade].mean() + 20
    np.testing.assert_array_equal(on[2], off[2])  # same geometry, only the light differs


def test_tv_on_shows_a_bright_screen(render):
    tv = [
        ObjectInfo(3, "tv", 1, (3.8, 1.5, 1.2), (0.1, 1.0, 0.6), math.pi, "black", s) for s in ("on", "off")
    ]
    T = pose(1.0, 1.5, 0.0)
    on, off = render(one_room([tv[0]]), T), render(one_room([tv[1]]), T)
    screen = (on[2] == 3) & (on[0].astype(int).sum(-1) > 300)
    assert screen.sum() > 50
    assert off[0][screen].astype(int).sum(-1).max() < 100


def test_object_colour_is_applied(render):
    T = pose(1.0, 1.5, 0.0, tilt_deg=-30.0)
    rgb = render(one_room([bed("red")]), T)[0][60, 80].astype(int)
    assert rgb[0] > 2 * rgb[1] and rgb[0] > 2 * rgb[2]


def test_furnished_tier_without_model_draws_primitive(render):
    T = pose(1.0, 1.5, 0.0, tilt_deg=-30.0)
    a = render(one_room([bed()]), T, assets="furnished")
    b = render(one_room([bed()]), T, assets="primitive")
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


def test_deterministic(render):
    house = two_rooms([bed(), lamp("on")])
    T = pose(1.0, 1.0, 0.2, tilt_deg=-30.0)
    r = HouseRenderer(house, CAM, "primitive", palette=PALETTE)
    try:
        a, b = r.render(T), r.render(T)
    finally:
        r.close()
    c = render(house, T)
    for x, y, z in zip(a, b, c, strict=True):
        np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(x, z)


def test_bad_arguments():
    with pytest.raises(ConfigError, match="assets"):
        HouseRenderer(one_room(), CAM, "fancy", palette=PALETTE)
    r = HouseRenderer(one_room(), CAM, "primitive", palette=PALETTE)
    with pytest.raises(ConfigError, match="4, 4"):
        r.render(np.eye(3))
    r.close()
    r.close()  # idempotent


def test_egl_failure_is_one_clear_line(monkeypatch):
    import moderngl

    def broken(*args, **kwargs):
        raise Exception("eglGetDisplay failed")  # what glcontext raises without libEGL

    monkeypatch.setattr(moderngl, "create_standalone_context", broken)
    r = HouseRenderer(one_room(), CAM, "primitive", palette=PALETTE)
    with pytest.raises(RenderError, match="libegl1") as info:
        r.render(pose(1.0, 1.5, 0.0))
    assert "\n" not in str(info.value) and "EGL" in str(info.value)


def asset_key(category: str, textured: bool | None = None) -> str:
    from fasteqa.sim.procedural import assets

    keys = assets.model_keys(category)
    if textured is not None:
        keys = tuple(
            k for k in keys if any(m.texture is not None for m in assets.load_model(k).materials) == textured
        )
    if not keys:
        pytest.skip(f"no {category} asset model")
    return keys[0]


def test_furnished_model_fills_its_box(render):
    """Every pixel of a furnished object back-projects into its box; it covers much of the box's view."""
    obj = ObjectInfo(7, "sofa", 1, (3.0, 1.5, 0.4), (0.9, 2.0, 0.8), math.pi, "blue", None, asset_key("sofa"))
    T = pose(0.8, 1.2, 0.15, tilt_deg=-20.0)
    house = one_room([obj])
    _, depth, inst, _, _ = render(house, T, assets="furnished")
    _, _, inst_prim, _, _ = render(house, T, assets="primitive")
    mask = inst == 7
    assert mask.sum() > 0.4 * (inst_prim == 7).sum()
    P = backproject(depth, CAM.intrinsics.K, T)[mask]
    local = P - np.array(obj.position)
    c, s = math.cos(obj.yaw_rad), math.sin(obj.yaw_rad)
    lx, ly = c * local[:, 0] + s * local[:, 1], -s * local[:, 0] + c * local[:, 1]
    half = np.array(obj.size_m) / 2 + 0.01
    assert np.abs(lx).max() < half[0] and np.abs(ly).max() < half[1] and np.abs(local[:, 2]).max() < half[2]


def test_furnished_states_are_visible(render):
    T = pose(1.0, 1.5, 0.0, tilt_deg=-10.0)
    lamp_key, tv_key = asset_key("lamp"), asset_key("tv")
    for category, size, key in (("lamp", (0.5, 0.5, 1.4), lamp_key), ("tv", (0.15, 1.2, 0.75), tv_key)):
        imgs = {}
        for state in ("on", "off"):
            obj = ObjectInfo(
                5, category, 1, (3.0, 1.5, size[2] / 2 + 0.4), size, math.pi, "black", state, key
            )
            imgs[state] = render(one_room([obj]), T, assets="furnished")
        mask = imgs["on"][2] == 5
        np.testing.assert_array_equal(mask, imgs["off"][2] == 5)
        brightness = {s: imgs[s][0][mask].astype(float).sum(-1) for s in imgs}
        assert (brightness["on"] > brightness["off"] + 150).mean() > 0.1, category  # a lit part


def test_tint_keeps_texture(render):
    key = asset_key("bed", textured=True)
    T = pose(0.6, 1.5, 0.0, tilt_deg=-35.0)
    obj = ObjectInfo(7, "bed", 1, (2.9, 1.5, 0.3), (2.0, 1.6, 0.6), math.pi, "red", None, key)
    rgb, _, inst, _, _ = render(one_room([obj]), T, assets="furnished")
    px = rgb[inst == 7].astype(float)
    assert len(px) > 500
    assert px[:, 0].mean() > 1.5 * px[:, 1].mean()  # red overall
    assert px.std(0).max() > 10  # but not flat: the texture is still there


def test_context_refuses_use_after_fork(monkeypatch):
    from fasteqa.sim.procedural import gl

    r = HouseRenderer(one_room(), CAM, "primitive", palette=PALETTE)
    r.render(pose(1.0, 1.5, 0.0))
    real_pid = gl.os.getpid()
    monkeypatch.setattr(gl.os, "getpid", lambda: real_pid + 1)  # as seen from a forked child
    with pytest.raises(RenderError, match="fork"):
        r.render(pose(1.0, 1.5, 0.0))
    monkeypatch.undo()
    r.close()
