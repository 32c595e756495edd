"""House generator versions: version 1 makes the houses it always made (benchmark files without a
``generator`` key regenerate identically); version 2 keeps a clear passage of
``min_clear_width_m`` between the doorways of every room (house 13008: two plants left 0.46 m of a
1.5 m hallway under version 1)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections import Counter

import numpy as np
import pytest
from scipy import ndimage

from fasteqa.errors import ConfigError
from fasteqa.sim.procedural import HouseConfig, build_house
from fasteqa.sim.procedural.navigation import erode, occupancy

# Digests of layout, furniture and navigation grid, computed with the generator before versions
# existed (that code is version 1).
V1_DIGESTS = {
    0: "bd751028f1bf5d9e",
    1: "f112ec231bdb33f7",
    7: "ecc4063ac2e34411",
    42: "acca6e89cc9413ff",
    13008: "ffcf676a6358dd06",
}


def _digest(house) -> str:
    h = hashlib.sha256()
    parts = [house.rooms, house.doorways, house.walls, house.objects]
    data = [[dataclasses.asdict(x) for x in p] for p in parts]
    h.update(json.dumps(data, sort_keys=True, default=str).encode())
    g = house.nav_grid
    h.update(np.packbits(g.navigable).tobytes())
    h.update(repr((g.navigable.shape, g.origin, g.resolution_m)).encode())
    return h.hexdigest()[:16]


def _blocked_doorways(house, clear_m: float) -> list[int]:
    """Doorways whose two sides are not joined by free space ``clear_m`` wide (the free space
    eroded by half of it; the doorway's own sides probed 0.45 m from its centre)."""
    res = 0.05
    occ, origin = occupancy(house, res)
    labels, _ = ndimage.label(erode(~occ, res, clear_m / 2 - res / 2), structure=np.ones((3, 3), bool))

    def label_at(x: float, y: float) -> int:
        return int(labels[math.floor((x - origin[0]) / res), math.floor((y - origin[1]) / res)])

    rooms = {r.id: r for r in house.rooms}
    sides = {}
    for d in house.doorways:
        (cx, cy), p = d.center, np.asarray(rooms[d.rooms[0]].polygon)
        horizontal = abs(cy - p[:, 1].min()) < 1e-6 or abs(cy - p[:, 1].max()) < 1e-6
        nx, ny = (0.0, 0.45) if horizontal else (0.45, 0.0)
        sides[d.id] = (label_at(cx + nx, cy + ny), label_at(cx - nx, cy - ny))
    main, _ = Counter(i for pair in sides.values() for i in pair if i).most_common(1)[0]
    return [k for k, pair in sides.items() if pair != (main, main)]


@pytest.mark.parametrize("seed", sorted(V1_DIGESTS))
def test_version_1_makes_the_houses_of_before(seed):
    house = build_house(seed, HouseConfig(generator_version=1), assets="furnished")
    assert _digest(house) == V1_DIGESTS[seed]


def test_version_1_leaves_the_hallway_of_house_13008_closed():
    assert _blocked_doorways(build_house(13008, HouseConfig(generator_version=1)), 0.6)


def test_version_2_keeps_a_clear_passage_in_house_13008():
    v1 = build_house(13008, HouseConfig(generator_version=1))
    v2 = build_house(13008, HouseConfig(generator_version=2))
    assert _blocked_doorways(v2, 0.6) == []
    assert len(v2.rooms) == len(v1.rooms) == 12
    assert {o.category for o in v2.objects} == {o.category for o in v1.objects}


@pytest.mark.parametrize("seed", [0, 1, 7, 42, 101, 13000])
def test_version_2_keeps_every_doorway_joined(seed):
    assert _blocked_doorways(build_house(seed, HouseConfig(generator_version=2)), 0.6) == []


def test_version_2_is_the_default():
    assert HouseConfig().generator_version == 2
    assert HouseConfig().min_clear_width_m == 0.6


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"generator_version": 3}, "generator_version"),
        ({"generator_version": True}, "generator_version"),
        ({"min_clear_width_m": 0.3}, "min_clear_width_m"),
    ],
)
def test_bad_generator_settings_are_rejected(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        HouseConfig(**kwargs)
