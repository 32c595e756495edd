"""Navigation grid, geodesic distances and collision-checked motion on a hand-made two-room house
and on generated houses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fasteqa.sim.procedural.config import HouseConfig
from fasteqa.sim.procedural.layout import Rect, _Opening, _walls
from fasteqa.sim.procedural.navigation import BODY_HEIGHT_M, Navigator, build_nav_grid, mark_box
from fasteqa.sim.procedural.scene import CATEGORIES, House
from fasteqa.sim.procedural.simulator import ProceduralSimulator
from fasteqa.types import DoorwayInfo, ObjectInfo, RoomInfo

CFG = HouseConfig()


def two_rooms(objects=()) -> House:
    """Rooms [0, 4] x [0, 3] and [4, 8] x [0, 3] joined by a 1 m door centred at (4, 1.5)."""
    rects = [Rect(0, 0, 400, 300), Rect(400, 0, 800, 300)]
    rooms = tuple(
        RoomInfo(i, "bedroom", f"room {i}", tuple((x / 100, y / 100) for x, y in
                                                  ((r.x0, r.y0), (r.x1, r.y0), (r.x1, r.y1), (r.x0, r.y1))),
                 "oak", "cream")
        for i, r in enumerate(rects)
    )
    opens = [_Opening((0, 1), "x", 400, 150, 100, "door")]
    walls = _walls(rects, opens, rooms, CFG)
    doors = (DoorwayInfo(0, (4.0, 1.5), 1.0, (0, 1), "door", "open"),)
    bounds = np.array([[-0.05, 8.05], [-0.05, 3.05], [0.0, 2.7]])
    return House(0, rooms, doors, walls, tuple(objects), CATEGORIES, bounds, 2.7)


def test_grid_is_eroded_by_the_agent_radius():
    nav = Navigator(build_nav_grid(two_rooms(), CFG))
    r = CFG.agent_radius_m
    assert nav.is_navigable(2.0, 1.5) and nav.is_navigable(6.0, 1.5)
    assert nav.is_navigable(4.0, 1.5)  # in the doorway
    assert not nav.is_navigable(0.05 + r - 0.03, 1.5)  # too close to the outer wall
    assert nav.is_navigable(0.05 + r + 0.06, 1.5)
    assert not nav.is_navigable(4.0, 0.6)  # inside the dividing wall
    assert not nav.is_navigable(-1.0, 1.0) and not nav.is_navigable(20.0, 1.0)
    # Area: two rooms of (4 - 0.1 - 2r) x (3 - 0.1 - 2r), plus the doorway passage.
    one = (4 - 0.1 - 2 * r) * (3 - 0.1 - 2 * r)
    assert 2 * one * 0.93 < nav.area_m2 < 2 * one * 1.07


def test_geodesic_goes_through_the_door():
    nav = Navigator(build_nav_grid(two_rooms(), CFG))
    a, b = (2.0, 2.6), (6.0, 2.6)
    d = nav.geodesic_distance(a, b)
    via_door = math.hypot(2.0, 1.1) * 2  # a -> door centre -> b
    assert via_door - 0.05 <= d <= via_door * 1.08
    assert nav.geodesic_distance(b, a) == pytest.approx(d, abs=1e-4)
    assert nav.geodesic_distance(a, a) == 0.0
    assert nav.geodesic_distance(a, b, max_distance_m=2.0) == math.inf  # bounded search gives up
    assert nav.geodesic_distance(a, b, max_distance_m=10.0) == pytest.approx(d, abs=1e-3)
    assert nav.geodesic_distance(a, (30.0, 30.0)) == math.inf
    field = nav.distance_field(*a)
    assert field.shape == nav.grid.navigable.shape and field.dtype == np.float32
    assert np.isinf(field[~nav.grid.navigable]).all() and np.isfinite(field[nav.grid.navigable]).all()


def test_closed_off_room_is_not_navigable():
    house = two_rooms()
    blocker = ObjectInfo(1, "wardrobe", 0, (3.6, 1.5, 1.0), (0.6, 2.9, 2.0), 0.0)
    nav = Navigator(build_nav_grid(House(**{**house.__dict__, "objects": (blocker,)}), CFG))
    # Only the largest component survives; the smaller room 0 is cut off by the wardrobe.
    assert nav.is_navigable(6.0, 1.5) and not nav.is_navigable(2.0, 1.5)


def test_rugs_and_paintings_do_not_block():
    rug = ObjectInfo(1, "rug", 0, (2.0, 1.5, 0.005), (2.0, 1.5, 0.01))
    table = ObjectInfo(2, "coffee table", 1, (6.0, 1.5, 0.2), (0.6, 1.0, 0.4))
    nav = Navigator(build_nav_grid(House(**{**two_rooms().__dict__, "objects": (rug, table)}), CFG))
    assert nav.is_navigable(2.0, 1.5)
    assert not nav.is_navigable(6.0, 1.5) and not nav.is_navigable(6.0 + 0.3 + 0.1, 1.5)


def test_straight_move_stops_before_walls_and_passes_doors():
    nav = Navigator(build_nav_grid(two_rooms(), CFG))
    end, moved, hit = nav.straight_move((2.0, 2.5), (6.0, 2.5), 10.0)  # into the dividing wall
    assert hit and end[0] < 4.0 - 0.05 - 0.15 and nav.is_navigable(*end)
    assert moved == pytest.approx(end[0] - 2.0, abs=1e-9)
    end, moved, hit = nav.straight_move((2.0, 1.5), (6.0, 1.5), 10.0)  # through the door
    assert not hit and end == pytest.approx((6.0, 1.5)) and moved == pytest.approx(4.0)
    end, moved, hit = nav.straight_move((2.0, 1.5), (6.0, 1.5), 1.25)  # step limit
    assert not hit and end == pytest.approx((3.25, 1.5)) and moved == pytest.approx(1.25)


def test_sample_navigable_point_is_uniform_and_navigable():
    nav = Navigator(build_nav_grid(two_rooms(), CFG))
    pts = np.array([nav.sample_navigable_point(np.random.default_rng(k)) for k in range(400)])
    assert all(nav.is_navigable(x, y) for x, y in pts)
    left = (pts[:, 0] < 4.0).mean()
    assert 0.4 < left < 0.6
    again = [nav.sample_navigable_point(np.random.default_rng(k)) for k in range(3)]
    assert again == [tuple(p) for p in pts[:3].tolist()]


def test_mark_box_rotated():
    g = np.zeros((40, 40), dtype=bool)
    mark_box(g, (0.0, 0.0), 0.05, (1.0, 1.0), (0.5, 0.1), math.pi / 2)
    ii, jj = np.nonzero(g)
    assert (jj.max() - jj.min() + 1) * 0.05 == pytest.approx(1.0, abs=0.06)
    assert (ii.max() - ii.min() + 1) * 0.05 == pytest.approx(0.2, abs=0.06)


def _crosses(p, q, box_lo, box_hi, margin: float) -> bool:
    """Whether segment p->q comes within ``margin`` of the box, sampled every 1 cm."""
    n = max(2, int(math.hypot(q[0] - p[0], q[1] - p[1]) / 0.01) + 2)
    t = np.linspace(0.0, 1.0, n)[:, None]
    pts = np.asarray(p) + t * (np.asarray(q) - np.asarray(p))
    d = np.maximum(np.maximum(box_lo - pts, pts - box_hi), 0.0)
    return bool((np.hypot(d[:, 0], d[:, 1]) < margin).any())


@pytest.mark.parametrize("seed", [0, 7, 23])
def test_random_moves_never_pass_through_walls_or_furniture(seed):
    sim = ProceduralSimulator(seed, assets="primitive")  # move_to does not render
    boxes = []
    for w in sim.house.walls:
        if w.z0 < BODY_HEIGHT_M:
            p = np.array([w.p0, w.p1])
            boxes.append((p.min(axis=0) - w.thickness_m / 2, p.max(axis=0) + w.thickness_m / 2))
    for o in sim.house.objects:
        if o.category not in ("rug", "painting"):
            c, s = abs(math.cos(o.yaw_rad)), abs(math.sin(o.yaw_rad))
            ex, ey = (c * o.size_m[0] + s * o.size_m[1]) / 2, (s * o.size_m[0] + c * o.size_m[1]) / 2
            boxes.append((np.array([o.position[0] - ex, o.position[1] - ey]),
                          np.array([o.position[0] + ex, o.position[1] + ey])))
    rng = np.random.default_rng(seed)
    sim._pose = sim.default_start_pose()
    lo_b, hi_b = sim.house.bounds[:2, 0], sim.house.bounds[:2, 1]
    n_hits = 0
    for _ in range(150):
        start = sim.pose
        goal = rng.uniform(lo_b, hi_b)
        res = sim.move_to(float(goal[0]), float(goal[1]), max_step_m=3.0)
        n_hits += res.collided
        assert sim.is_navigable(res.pose.x, res.pose.y)
        for lo, hi in boxes:
            assert not _crosses((start.x, start.y), (res.pose.x, res.pose.y), lo, hi, 0.1)
    assert n_hits > 10  # random goals often lie behind walls: the test exercised collisions
