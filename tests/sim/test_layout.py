"""Floor plans: determinism, plausible rooms and sizes, walls with door gaps, and the 200-seed
reachability / doorway-passability acceptance check (layout + furnishing + nav grid, no rendering)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fasteqa.errors import ConfigError, SceneError
from fasteqa.sim.procedural import palette
from fasteqa.sim.procedural.config import HouseConfig
from fasteqa.sim.procedural.layout import generate_house
from fasteqa.sim.procedural.navigation import BODY_HEIGHT_M, Navigator
from fasteqa.sim.procedural.scene import CATEGORIES
from fasteqa.sim.procedural.simulator import build_house
from fasteqa.types import ROOM_TYPES


def _rect(room):
    p = np.asarray(room.polygon)
    return p[:, 0].min(), p[:, 1].min(), p[:, 0].max(), p[:, 1].max()


def _door_normal(house, door) -> tuple[float, float]:
    x0, y0, x1, y1 = _rect(house.rooms[door.rooms[0]])
    cx, _ = door.center
    return (1.0, 0.0) if min(abs(cx - x0), abs(cx - x1)) < 1e-6 else (0.0, 1.0)


def test_same_seed_same_plan_and_different_seeds_differ():
    a, b, c = generate_house(11), generate_house(11), generate_house(12)
    assert a.rooms == b.rooms and a.doorways == b.doorways and a.walls == b.walls
    assert np.array_equal(a.bounds, b.bounds)
    assert (a.rooms, a.walls) != (c.rooms, c.walls)
    assert a.categories == CATEGORIES and a.objects == () and a.nav_grid is None


@pytest.mark.parametrize("seed", [True, 1.5, "3", None, -1])
def test_seed_must_be_a_non_negative_integer(seed):
    with pytest.raises(SceneError, match="seed must be"):
        generate_house(seed)


def test_rooms_sizes_doors_and_walls_are_plausible():
    cfg = HouseConfig()
    names, kinds, n_rooms = set(), set(), []
    for seed in range(60):
        h = generate_house(seed, cfg)
        n_rooms.append(len(h.rooms))
        assert cfg.min_rooms <= len(h.rooms) <= cfg.max_rooms
        assert [r.id for r in h.rooms] == list(range(len(h.rooms)))
        rects = [_rect(r) for r in h.rooms]
        for r, (x0, y0, x1, y1) in zip(h.rooms, rects, strict=True):
            assert r.type in ROOM_TYPES and len(r.polygon) == 4
            assert r.floor_color in palette.FLOOR_COLORS and r.wall_color in palette.WALL_COLORS
            lo, hi = cfg.size_range(r.type)
            short = min(x1 - x0, y1 - y0)
            assert lo - 1e-6 <= short <= (hi + 1e-6 if r.type == "hallway" else 7.6), (seed, r)
            names.add(r.name)
        for i, a in enumerate(rects):  # rooms never overlap
            for b in rects[i + 1 :]:
                assert min(a[2], b[2]) - max(a[0], b[0]) <= 1e-9 or min(a[3], b[3]) - max(a[1], b[1]) <= 1e-9
        for d in h.doorways:
            kinds.add(d.kind)
            lo, hi = cfg.door_width_range_m if d.kind == "door" else cfg.opening_width_range_m
            assert lo - 1e-9 <= d.width_m <= hi + 1e-9
            assert d.state == ("open" if d.kind == "door" else None)
        assert h.bounds.shape == (3, 2) and h.bounds[2].tolist() == [0.0, cfg.wall_height_m]
        assert h.bounds[0, 1] - h.bounds[0, 0] <= 26 and h.bounds[1, 1] - h.bounds[1, 0] <= 26
        area = sum(r.area_m2 for r in h.rooms)
        assert 45 <= area <= 260, (seed, area)
        # Exterior faces have no colour; interior faces carry the room's wall colour.
        for w in h.walls:
            for rid, col in zip(w.rooms, w.colors, strict=True):
                assert col == (None if rid == -1 else h.rooms[rid].wall_color)
    assert {"door", "opening"} <= kinds
    assert {"master bedroom", "guest bedroom", "kids bedroom", "hallway", "living room"} <= names
    assert min(n_rooms) <= 5 and max(n_rooms) >= 11


def test_doors_are_gaps_in_the_wall_with_a_lintel():
    h = generate_house(4)
    for d in h.doorways:
        nx, ny = _door_normal(h, d)
        blocking = [w for w in h.walls if w.z0 < BODY_HEIGHT_M]
        lintels = [w for w in h.walls if w.z0 > 0]
        cx, cy = d.center

        def covers(w, x, y):
            (ax, ay), (bx, by) = w.p0, w.p1
            half = w.thickness_m / 2
            in_x = min(ax, bx) - half <= x <= max(ax, bx) + half
            return in_x and min(ay, by) - half <= y <= max(ay, by) + half

        assert not any(covers(w, cx, cy) for w in blocking), f"doorway {d.id} is walled up"
        # Either jamb, a little beyond the opening, is wall.
        ax, ay = (0.0, 1.0) if nx else (1.0, 0.0)
        for s in (-1, 1):
            off = d.width_m / 2 + 0.05
            assert any(covers(w, cx + s * ax * off, cy + s * ay * off) for w in blocking)
        if d.kind == "door":
            assert any(covers(w, cx, cy) and w.z0 == pytest.approx(2.05) for w in lintels)


def test_house_config_is_hashable_and_fills_defaults():
    a = HouseConfig(room_size_ranges_m={"bedroom": (3.0, 4.0)})
    b = HouseConfig(room_size_ranges_m={"bedroom": (3, 4)})
    assert a == b and hash(a) == hash(b) and a.size_range("bathroom") == (2.0, 3.0)
    assert hash(HouseConfig()) != hash(a)


def test_room_types_config_is_respected():
    cfg = HouseConfig(room_types=("hallway", "bedroom", "bathroom"), min_rooms=5, max_rooms=5)
    h = generate_house(3, cfg)
    assert len(h.rooms) == 5 and {r.type for r in h.rooms} <= {"hallway", "bedroom", "bathroom"}
    small = HouseConfig(room_size_ranges_m={"bedroom": (3.0, 3.0)})
    for seed in range(10):
        for r in generate_house(seed, small).rooms:
            if r.type == "bedroom":
                x0, y0, x1, y1 = _rect(r)
                assert x1 - x0 == pytest.approx(3.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"room_types": ("hallway", "attic")}, "unknown room type 'attic'.*valid: hallway, entryway"),
        ({"room_size_ranges_m": {"bedroom": (-3.0, 4.0)}},
         r"room_size_ranges_m\['bedroom'\] must be positive"),
        ({"room_size_ranges_m": {"bedroom": (5.0, 4.0)}}, "min <= max"),
        ({"room_size_ranges_m": {"cellar": (2.0, 3.0)}}, "unknown room type 'cellar'"),
        ({"room_types": ("bedroom", "bathroom")}, "must include 'hallway'"),
        ({"room_types": ()}, "must not be empty"),
        ({"room_types": ("hallway",)}, "and another type"),
        ({"room_size_ranges_m": {"storage room": (1.0, 2.0)}}, r"'storage room'\] min 1.0 m is too small"),
        ({"door_width_range_m": (1.5, 1.5)}, r"'hallway'\] min 1.2 m is too small for a door of 1.5"),
        ({"min_rooms": 8, "max_rooms": 5}, "max_rooms"),
        ({"min_rooms": 4.5}, "must be an int"),
        ({"door_width_range_m": (0.3, 0.9)}, "too narrow"),
        ({"wall_height_m": -2.7}, "wall_height_m must be > 0"),
        ({"open_plan_prob": 1.5}, "open_plan_prob"),
        ({"agent_radius_m": 0.0}, "agent_radius_m"),
    ],
)
def test_invalid_house_config_is_rejected(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        HouseConfig(**kwargs)


@pytest.mark.slow
def test_200_seeds_every_room_reachable_and_every_doorway_passable():
    """The acceptance check: layout, furnishing and the nav grid of 200 consecutive seeds."""
    for seed in range(200):
        h = build_house(seed, assets="primitive")
        nav = Navigator(h.nav_grid)
        grid = h.nav_grid
        assert nav.area_m2 > 10
        start = next(iter(np.argwhere(grid.navigable)))
        field = nav.distance_field(*grid.to_world(*start))
        for r in h.rooms:
            x0, y0, x1, y1 = _rect(r)
            (i0, j0), (i1, j1) = grid.to_cell(x0, y0), grid.to_cell(x1, y1)
            inside = field[i0:i1, j0:j1]
            assert np.isfinite(inside).any(), f"seed {seed}: room {r.name} unreachable"
        for d in h.doorways:
            nx, ny = _door_normal(h, d)
            cx, cy = d.center
            a, b = (cx - 0.4 * nx, cy - 0.4 * ny), (cx + 0.4 * nx, cy + 0.4 * ny)
            assert nav.is_navigable(cx, cy), f"seed {seed}: doorway {d.id} blocked"
            assert math.isfinite(field[grid.to_cell(cx, cy)])
            # A short path from one side to the other exists: it goes through the doorway.
            g = nav.geodesic_distance(a, b, max_distance_m=1.2)
            assert g <= 1.0, f"seed {seed}: doorway {d.id} not passable ({g})"
