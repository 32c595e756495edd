"""Floor plans of procedural houses: rooms along a corridor spine, doorways and walls.

The plan: a hallway runs along +x; private rooms (bedrooms, bathrooms, office, ...) line both of its
sides; the public rooms (living, dining, kitchen) are stacked in a column at its west end, the
living room opening onto the hallway; an entryway may close its east end. Every room touches the
hallway or is chained to it through doorways, so every room is reachable by construction. Rooms are
axis-aligned rectangles on a 10 cm grid (integer centimetres internally, so shared edges match
exactly); walls are centred on room boundaries with door gaps cut and a lintel above each door.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fasteqa.errors import ConfigError, SceneError
from fasteqa.sim.procedural import palette
from fasteqa.sim.procedural.config import HouseConfig
from fasteqa.sim.procedural.scene import CATEGORIES, House, WallSegment
from fasteqa.types import DoorwayInfo, RoomInfo

PUBLIC_TYPES = ("living room", "dining room", "kitchen")
_MAX_COUNT = {"bedroom": 5, "bathroom": 3, "home office": 2, "storage room": 2}
_WEIGHTS = {
    "bedroom": 3.0, "bathroom": 1.3, "dining room": 1.6, "entryway": 1.2, "home office": 1.0,
    "laundry room": 0.8, "storage room": 0.6, "gym": 0.5, "garage": 0.7, "kitchen": 2.0,
    "living room": 2.0,
}
_JAMB_CM = 15  # wall kept on each side of an opening, beyond the wall's half thickness


@dataclass(frozen=True)
class Rect:
    """An axis-aligned rectangle in integer centimetres."""

    x0: int
    y0: int
    x1: int
    y1: int

    @property
    def w(self) -> int:
        return self.x1 - self.x0

    @property
    def h(self) -> int:
        return self.y1 - self.y0


@dataclass(frozen=True)
class _Opening:
    """A doorway on a wall line: axis "x" = the line x = coord (vertical), "y" = y = coord."""

    rooms: tuple[int, int]
    axis: str
    coord: int
    center: int
    width: int
    kind: str


def check_seed(seed: object) -> int:
    """Return ``seed`` as an int, or raise SceneError if it is not an integer."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise SceneError(f"house seed must be an integer, got {seed!r} ({type(seed).__name__})")
    if seed < 0:
        raise SceneError(f"house seed must be >= 0, got {seed!r}")
    return int(seed)


def generate_house(seed: int, config: HouseConfig | None = None) -> House:
    """Generate the unfurnished floor plan of house ``seed`` (deterministic per seed and config).

    Returns a House with rooms, doorways and walls; ``objects`` is empty and ``nav_grid`` None
    (``furnishing.furnish`` and ``navigation.build_nav_grid`` add them).
    """
    seed = check_seed(seed)
    config = config or HouseConfig()
    if not isinstance(config, HouseConfig):
        raise ConfigError(f"config must be a HouseConfig, got {type(config).__name__}")
    rng = np.random.default_rng([seed, 0x5EED])
    n_rooms = int(rng.integers(config.min_rooms, config.max_rooms + 1))
    types = _choose_room_types(rng, n_rooms, config)
    rects, opens = _plan(rng, types, config)
    # Shift so the plan starts at (0, 0).
    mx, my = min(r.x0 for r in rects), min(r.y0 for r in rects)
    rects = [Rect(r.x0 - mx, r.y0 - my, r.x1 - mx, r.y1 - my) for r in rects]
    opens = [
        _Opening(o.rooms, o.axis, o.coord - (mx if o.axis == "x" else my),
                 o.center - (my if o.axis == "x" else mx), o.width, o.kind)
        for o in opens
    ]
    rooms = _room_infos(rng, types, rects)
    walls = _walls(rects, opens, rooms, config)
    doorways = tuple(
        DoorwayInfo(
            id=i,
            center=(o.coord / 100, o.center / 100) if o.axis == "x" else (o.center / 100, o.coord / 100),
            width_m=o.width / 100,
            rooms=o.rooms,
            kind=o.kind,
            state="open" if o.kind == "door" else None,
        )
        for i, o in enumerate(opens)
    )
    t = config.wall_thickness_m
    bounds = np.array(
        [
            [-t / 2, round(max(r.x1 for r in rects) / 100 + t / 2, 6)],
            [-t / 2, round(max(r.y1 for r in rects) / 100 + t / 2, 6)],
            [0.0, config.wall_height_m],
        ]
    )
    return House(seed, rooms, doorways, walls, (), CATEGORIES, bounds, config.wall_height_m)


def _choose_room_types(rng: np.random.Generator, n: int, config: HouseConfig) -> list[str]:
    """The hallway, a core (living room, bedroom, bathroom, kitchen), then weighted extras."""
    allowed = set(config.room_types)
    types = ["hallway"]
    for t in ("living room", "bedroom", "bathroom", "kitchen"):
        if t in allowed and len(types) < n:
            types.append(t)
    while len(types) < n:
        cands = [t for t in config.room_types if t != "hallway" and types.count(t) < _MAX_COUNT.get(t, 1)]
        if not cands:  # few allowed types: repeat them beyond the usual caps
            cands = [t for t in config.room_types if t != "hallway" and t not in PUBLIC_TYPES + ("entryway",)]
        if not cands:
            break
        w = np.array([_WEIGHTS.get(t, 1.0) for t in cands])
        types.append(cands[int(rng.choice(len(cands), p=w / w.sum()))])
    return types


def _cm(rng: np.random.Generator, lo_m: float, hi_m: float) -> int:
    """A length drawn uniformly from [lo_m, hi_m], in centimetres on a 10 cm grid."""
    v = rng.uniform(lo_m, hi_m)
    return max(10, int(round(v * 10)) * 10)


def _plan(rng: np.random.Generator, types: list[str], config: HouseConfig):
    """Place the rooms as rectangles (cm) and choose their openings."""
    size = config.size_range
    rects: list[Rect | None] = [None] * len(types)
    opens: list[_Opening] = []
    hw = _cm(rng, *size("hallway"))

    side_ids = [i for i, t in enumerate(types) if t not in PUBLIC_TYPES + ("hallway", "entryway")]
    side_ids = [side_ids[k] for k in rng.permutation(len(side_ids))]
    shrink = 1.0 if len(side_ids) <= 6 else 0.6  # keep big houses within ~25 m
    side_depth = (rng.uniform(3.4, 5.0), rng.uniform(3.4, 5.0))  # typical depth per side, m
    used = [0, 0]  # running x on the south (0) and north (1) side
    for i in side_ids:
        lo, hi = size(types[i])
        s = 0 if used[0] <= used[1] else 1
        w = _cm(rng, lo, lo + (hi - lo) * shrink)
        if types[i] == "garage":
            d = _cm(rng, lo, hi)
        else:
            d = int(round(float(np.clip(side_depth[s] + rng.uniform(-0.3, 0.3), lo, hi)) * 10)) * 10
        x0 = used[s]
        rects[i] = Rect(x0, -d, x0 + w, 0) if s == 0 else Rect(x0, hw, x0 + w, hw + d)
        used[s] += w
    length = max(used[0], used[1], 250)
    hall = types.index("hallway")
    rects[hall] = Rect(0, 0, length, hw)
    for i in side_ids:
        r = rects[i]
        assert r is not None
        edge = 0 if r.y1 == 0 else hw
        opens.append(_door_on(rng, (hall, i), "y", edge, r.x0, min(r.x1, length), config, "door"))

    _plan_public(rng, types, rects, opens, hall, hw, config)
    if "entryway" in types:
        e = types.index("entryway")
        lo, hi = size("entryway")
        we, he = _cm(rng, lo, hi), max(_cm(rng, lo, hi), hw)
        below = int(round(rng.uniform(0, he - hw) / 10)) * 10
        rects[e] = Rect(length, -below, length + we, he - below)
        kind = "opening" if rng.random() < 0.5 else "door"
        opens.append(_door_on(rng, (hall, e), "x", length, 0, hw, config, kind))

    # Some side rooms also open onto a neighbour (en-suite bathrooms, office next to a bedroom).
    for a in side_ids:
        for b in side_ids:
            ra, rb = rects[a], rects[b]
            assert ra is not None and rb is not None
            same_side = (ra.y1 == rb.y1 == 0) or (ra.y0 == rb.y0 == hw)
            if ra.x1 == rb.x0 and same_side and rng.random() < 0.3:
                lo, hi = max(ra.y0, rb.y0), min(ra.y1, rb.y1)
                if hi - lo >= 150:
                    opens.append(_door_on(rng, (a, b), "x", ra.x1, lo, hi, config, "door"))
    return [r for r in rects if r is not None], opens


def _plan_public(rng, types, rects, opens, hall, hw, config: HouseConfig) -> None:
    """Stack the living, dining and kitchen rooms in a column west of the hallway."""
    pub = [i for i, t in enumerate(types) if t in PUBLIC_TYPES]
    if not pub:
        return
    size = config.size_range
    anchor = pub[0]  # the living room when there is one: it opens onto the hallway
    others = pub[1:]
    width = _cm(rng, *size(types[anchor]))
    ha = max(_cm(rng, *size(types[anchor])), hw + 2 * (_JAMB_CM + 10))
    below = int(round(rng.uniform(0, ha - hw) / 10)) * 10
    rects[anchor] = Rect(-width, -below, 0, ha - below)
    kind = "opening" if rng.random() < config.open_plan_prob else "door"
    opens.append(_door_on(rng, (anchor, hall), "x", 0, 0, hw, config, kind))

    lows = [size(types[o])[0] for o in others]
    split = len(others) == 2 and width >= 100 * sum(lows) and rng.random() < 0.5
    if split:  # dining and kitchen side by side, on one side of the anchor
        north = rng.random() < 0.5
        h = _cm(rng, max(lows), max(size(types[o])[1] for o in others))
        cut = int(round(rng.uniform(100 * lows[0], width - 100 * lows[1]) / 10)) * 10
        base = rects[anchor]
        y0, y1 = (base.y1, base.y1 + h) if north else (base.y0 - h, base.y0)
        rects[others[0]] = Rect(-width, y0, -width + cut, y1)
        rects[others[1]] = Rect(-width + cut, y0, 0, y1)
        edge = base.y1 if north else base.y0
        for k, o in enumerate(others):
            r = rects[o]
            kind = "opening" if rng.random() < config.open_plan_prob else "door"
            if k == 0 or rng.random() < 0.5:
                opens.append(_door_on(rng, (anchor, o), "y", edge, r.x0, r.x1, config, kind))
        if len([op for op in opens if others[1] in op.rooms]) == 0:
            opens.append(_door_on(rng, (others[0], others[1]), "x", -width + cut, y0, y1, config, "door"))
        return
    top, bottom = anchor, anchor  # the rooms at the north and south end of the column
    for o in others:
        lo, hi = size(types[o])
        h = _cm(rng, lo, hi)
        w = min(width, int(round(hi * 10)) * 10)  # no wider than the type allows (east-aligned)
        if rng.random() < 0.5:
            nb, edge = top, rects[top].y1
            rects[o], top = Rect(-w, edge, 0, edge + h), o
        else:
            nb, edge = bottom, rects[bottom].y0
            rects[o], bottom = Rect(-w, edge - h, 0, edge), o
        kind = "opening" if rng.random() < config.open_plan_prob else "door"
        shared = max(rects[nb].x0, -w)
        opens.append(_door_on(rng, (nb, o), "y", edge, shared, 0, config, kind))


def _door_on(rng, rooms, axis, coord, lo, hi, config: HouseConfig, kind: str) -> _Opening:
    """An opening of ``kind`` on the wall line ``axis = coord`` within the shared span [lo, hi] cm."""
    margin = int(round(config.wall_thickness_m * 50)) + _JAMB_CM
    room_for = hi - lo - 2 * margin
    dlo, dhi = config.door_width_range_m
    if kind == "opening":
        olo, ohi = config.opening_width_range_m
        width = min(int(round(rng.uniform(olo, ohi) * 20)) * 5, room_for)
        if width < olo * 100:
            kind = "door"
    if kind == "door":
        width = min(int(round(rng.uniform(dlo, dhi) * 20)) * 5, room_for)
        if width < dlo * 100 - 1e-6:
            raise SceneError(f"internal layout error: shared wall of {hi - lo} cm is too short for a door")
    free = room_for - width
    center = lo + margin + width // 2 + (int(rng.integers(0, free // 5 + 1)) * 5 if free > 0 else 0)
    return _Opening(tuple(rooms), axis, coord, center, width, kind)


def _room_infos(rng, types: list[str], rects: list[Rect]) -> tuple[RoomInfo, ...]:
    """Names (master/guest/kids bedroom, ...) and wall/floor colours per room."""
    names = list(types)
    for t, labels in (("bedroom", ("master bedroom", "guest bedroom", "kids bedroom")),
                      ("bathroom", ("bathroom", "guest bathroom"))):
        ids = sorted((i for i, x in enumerate(types) if x == t), key=lambda i: -rects[i].w * rects[i].h)
        if len(ids) >= 2 or (t == "bedroom" and ids and rng.random() < 0.3):
            extra = list(labels[1:])
            order = [extra[k] for k in rng.permutation(len(extra))]
            for k, i in enumerate(ids):
                names[i] = labels[0] if k == 0 else (order[k - 1] if k - 1 < len(order) else t)
    rooms = []
    for i, (t, r) in enumerate(zip(types, rects, strict=True)):
        floors = palette.FLOORS_BY_ROOM[t]
        rooms.append(
            RoomInfo(
                id=i,
                type=t,
                name=names[i],
                polygon=((r.x0 / 100, r.y0 / 100), (r.x1 / 100, r.y0 / 100),
                         (r.x1 / 100, r.y1 / 100), (r.x0 / 100, r.y1 / 100)),
                floor_color=floors[int(rng.integers(len(floors)))],
                wall_color=palette.WALL_COLORS[int(rng.integers(len(palette.WALL_COLORS)))],
            )
        )
    return tuple(rooms)


def _walls(rects: list[Rect], opens: list[_Opening], rooms, config: HouseConfig) -> tuple[WallSegment, ...]:
    """Wall segments along every room boundary, doors cut, lintels above doors."""
    lines: dict[tuple[str, int], list[tuple[int, int, int, int]]] = {}
    for i, r in enumerate(rects):
        # (start, end, room, side): side -1 = the room lies on the low side of the line.
        lines.setdefault(("x", r.x0), []).append((r.y0, r.y1, i, +1))
        lines.setdefault(("x", r.x1), []).append((r.y0, r.y1, i, -1))
        lines.setdefault(("y", r.y0), []).append((r.x0, r.x1, i, +1))
        lines.setdefault(("y", r.y1), []).append((r.x0, r.x1, i, -1))
    t, h = config.wall_thickness_m, config.wall_height_m
    half = int(round(t * 50))
    color = {ro.id: ro.wall_color for ro in rooms}
    walls: list[WallSegment] = []
    for (axis, c), spans in sorted(lines.items()):
        cuts = sorted({v for s in spans for v in s[:2]})
        pieces: list[list[int]] = []  # [a, b, low_room, high_room]
        for a, b in zip(cuts, cuts[1:], strict=False):
            low = next((s[2] for s in spans if s[3] == -1 and s[0] <= a and b <= s[1]), -1)
            high = next((s[2] for s in spans if s[3] == +1 and s[0] <= a and b <= s[1]), -1)
            if low == -1 and high == -1:
                continue
            if pieces and pieces[-1][1] == a and pieces[-1][2:] == [low, high]:
                pieces[-1][1] = b
            else:
                pieces.append([a, b, low, high])
        for a, b, low, high in pieces:
            gaps = sorted(
                (o.center - o.width // 2, o.center + o.width - o.width // 2, o.kind)
                for o in opens
                if o.axis == axis and o.coord == c and a < o.center < b and set(o.rooms) == {low, high}
            )
            # Left/right of the segment direction: for x-lines (direction +y) left is the low
            # side; for y-lines (direction +x) left is the high side.
            pair = (low, high) if axis == "x" else (high, low)
            cols = (color.get(pair[0]), color.get(pair[1]))
            start, ext0 = a, half
            for g0, g1, kind in gaps + [(b, b, "end")]:
                if g0 > start:
                    walls.append(_segment(axis, c, start - ext0, g1 if kind == "end" else g0,
                                          half if kind == "end" else 0, t, 0.0, h, pair, cols))
                if kind == "door":
                    walls.append(_segment(axis, c, g0, g1, 0, t, config.door_height_m, h, pair, cols))
                start, ext0 = g1, 0
    return tuple(walls)


def _segment(axis, c, a, b, ext_b, t, z0, z1, rooms, colors) -> WallSegment:
    """A wall segment on line ``axis = c`` (cm) from a to b + ext_b (cm)."""
    b = b + ext_b
    if axis == "x":
        p0, p1 = (c / 100, a / 100), (c / 100, b / 100)
    else:
        p0, p1 = (a / 100, c / 100), (b / 100, c / 100)
    return WallSegment(p0, p1, t, float(z0), float(z1), tuple(rooms), tuple(colors))
