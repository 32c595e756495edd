"""Furniture: plausible per room type, inside rooms, clear of doorways and of each other, with
palette colours and states; identical metadata for both asset tiers."""

from __future__ import annotations

import dataclasses
import math
from collections import Counter

import numpy as np
import pytest

from fasteqa.errors import ConfigError
from fasteqa.sim.procedural import catalog, palette
from fasteqa.sim.procedural.furnishing import furnish, model_chooser
from fasteqa.sim.procedural.layout import generate_house
from fasteqa.sim.procedural.scene import OBJECT_CATEGORIES
from fasteqa.sim.procedural.simulator import build_house

SEEDS = range(40)


@pytest.fixture(scope="module")
def houses():
    return [build_house(s, assets="primitive") for s in SEEDS]


def _aabb(o):
    c, s = abs(math.cos(o.yaw_rad)), abs(math.sin(o.yaw_rad))
    ex, ey = (c * o.size_m[0] + s * o.size_m[1]) / 2, (s * o.size_m[0] + c * o.size_m[1]) / 2
    return o.position[0] - ex, o.position[1] - ey, o.position[0] + ex, o.position[1] + ey


def _overlap(a, b, eps=1e-6):
    return a[0] < b[2] - eps and b[0] < a[2] - eps and a[1] < b[3] - eps and b[1] < a[3] - eps


def test_specs_cover_every_object_category():
    assert set(catalog.SPECS) == set(OBJECT_CATEGORIES)
    for spec in catalog.SPECS.values():
        assert all(lo <= hi and lo > 0 for lo, hi in (spec.depth, spec.width, spec.height))
        assert spec.colors is None or set(spec.colors) <= set(palette.OBJECT_COLORS)


@pytest.mark.slow
def test_objects_have_valid_attributes(houses):
    for h in houses:
        ids = [o.id for o in h.objects]
        assert ids == list(range(1, len(ids) + 1))
        for o in h.objects:
            assert o.category in OBJECT_CATEGORIES and o.category in h.categories
            assert o.color is None or o.color in palette.OBJECT_COLORS
            assert o.state in (("on", "off") if o.category in ("lamp", "tv") else (None,))
            assert all(v > 0 for v in o.size_m) and o.model is None
            if o.category == "painting":
                assert 1.0 < o.position[2] < h.wall_height_m
            else:
                assert o.position[2] == pytest.approx(o.size_m[2] / 2, abs=1e-4)
            assert abs(round(o.yaw_rad / (math.pi / 2)) * math.pi / 2 - o.yaw_rad) < 1e-9


def test_objects_lie_in_their_room_clear_of_doorways_and_each_other(houses):
    for h in houses:
        for o in h.objects:
            room = h.rooms[o.room_id]
            p = np.asarray(room.polygon)
            x0, y0, x1, y1 = _aabb(o)
            assert x0 >= p[:, 0].min() - 1e-6 and x1 <= p[:, 0].max() + 1e-6, (h.seed, o)
            assert y0 >= p[:, 1].min() - 1e-6 and y1 <= p[:, 1].max() + 1e-6, (h.seed, o)
        blocking = [o for o in h.objects if catalog.SPECS[o.category].blocks]
        for i, a in enumerate(blocking):
            for b in blocking[i + 1 :]:
                pair = {a.category, b.category}
                tucked = "chair" in pair and pair & {"dining table", "desk"}
                if not tucked:
                    assert not _overlap(_aabb(a), _aabb(b)), (h.seed, a, b)
        for d in h.doorways:
            cx, cy = d.center
            w = d.width_m / 2 + 0.1
            clear = (cx - 0.9, cy - w, cx + 0.9, cy + w)  # both sides, for either wall direction
            clear2 = (cx - w, cy - 0.9, cx + w, cy + 0.9)
            room_rects = [np.asarray(h.rooms[r].polygon) for r in d.rooms]
            on_x_line = any(min(abs(cx - p[:, 0].min()), abs(cx - p[:, 0].max())) < 1e-6 for p in room_rects)
            box = clear if on_x_line else clear2
            for o in blocking:
                assert not _overlap(_aabb(o), box), f"seed {h.seed}: {o.category} blocks doorway {d.id}"


def test_rooms_get_the_furniture_of_their_type(houses):
    seen: dict[str, Counter] = {}
    n_rooms: Counter = Counter()
    for h in houses:
        for r in h.rooms:
            n_rooms[r.type] += 1
            seen.setdefault(r.type, Counter()).update({o.category for o in h.objects if o.room_id == r.id})
    expect = {
        "bedroom": ("bed", "wardrobe"),
        "bathroom": ("toilet", "washbasin"),
        "living room": ("sofa", "tv"),
        "kitchen": ("fridge", "kitchen cabinet"),
        "dining room": ("dining table",),
        "home office": ("desk", "bookshelf"),
        "storage room": ("shelf",),
    }
    for room_type, cats in expect.items():
        for cat in cats:
            assert seen[room_type][cat] >= 0.75 * n_rooms[room_type], (room_type, cat, seen[room_type])
    assert seen["bathroom"]["bathtub"] + seen["bathroom"]["shower"] >= 0.9 * n_rooms["bathroom"]
    assert "car" in seen.get("garage", Counter()) or n_rooms["garage"] == 0
    assert not any(c in seen["bathroom"] for c in ("bed", "sofa", "car", "fridge"))


@pytest.mark.slow
def test_chair_counts_vary():
    counts = set()
    for seed in range(120):
        house = generate_house(seed)
        dining = [r.id for r in house.rooms if r.type == "dining room"]
        if dining:
            objects = furnish(house, np.random.default_rng(seed), assets="primitive")
            counts.add(sum(o.category == "chair" and o.room_id == dining[0] for o in objects))
    assert 0 in counts and max(counts) >= 5 and len(counts) >= 5, counts


def test_tiers_have_identical_metadata_apart_from_models():
    from fasteqa.sim.procedural import assets

    has_models = any(assets.model_keys(c) for c in OBJECT_CATEGORIES)
    for seed in (2, 9):
        house = generate_house(seed)
        fur = furnish(house, np.random.default_rng(seed), assets="furnished")
        prim = furnish(house, np.random.default_rng(seed), assets="primitive")
        assert [dataclasses.replace(o, model=None) for o in fur] == list(prim)
        for o in fur:
            assert o.model is None or o.model in assets.model_keys(o.category)
        if has_models:
            assert sum(o.model is not None for o in fur) >= len(fur) // 2


def test_furnished_models_come_from_the_asset_catalogue():
    from fasteqa.sim.procedural import assets

    keys = assets.model_keys("bed")
    chosen = model_chooser("furnished")("bed", 0.3)
    assert (chosen in keys) if keys else chosen is None
    assert model_chooser("primitive")("bed", 0.3) is None


def test_unknown_asset_tier_is_rejected():
    with pytest.raises(ConfigError, match="unknown assets tier 'fancy'; valid: furnished, primitive"):
        furnish(generate_house(0), np.random.default_rng(0), assets="fancy")
