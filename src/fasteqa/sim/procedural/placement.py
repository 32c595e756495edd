"""Furniture placement in one room (``RoomFurnisher``): objects against walls, in rows, around
tables, clear of doorways, with the navigable space kept connected (generator version 2: through
passages at least ``HouseConfig.min_clear_width_m`` wide). What goes in each room type is
``recipes``.

Object frame: ``ObjectInfo.size_m`` = (extent along the object's local x, local y, height); local x
is the direction the object's front faces (the foot of a bed, the seat of a sofa, a TV's screen),
and ``yaw_rad`` rotates local x onto the world (0 = facing +x). ``position`` is the centre of the
bounding box (z = half the height for floor objects; paintings hang on walls).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from scipy import ndimage

from fasteqa.sim.procedural.catalog import SPECS, Spec
from fasteqa.sim.procedural.config import HouseConfig
from fasteqa.sim.procedural.navigation import erode, grid_frame, mark_box
from fasteqa.sim.procedural.scene import House
from fasteqa.types import ObjectInfo, RoomInfo

_GAP_M = 0.03  # gap kept between furniture footprints
_TALL_M = 1.0  # objects taller than this hide the wall behind them (no painting there)
_PAINTING_Z_M = 1.5
_LOSS_TOL_M2 = 0.3  # navigable area an object may cut off beyond its own inflated footprint


def _yaw_of_side(side: int) -> float:
    """Facing direction of an object backed against wall ``side`` (0 S, 1 E, 2 N, 3 W)."""
    return (math.pi / 2, math.pi, -math.pi / 2, 0.0)[side]


class RoomFurnisher:
    """Places objects in one room; tracks footprints, doorway clearance and connectivity."""

    def __init__(self, house: House, room: RoomInfo, rng: np.random.Generator, config: HouseConfig,
                 choose_model: Callable[[str, float], str | None], first_id: int = 1):
        self.room, self.rng, self.config = room, rng, config
        self.choose_model = choose_model
        self.next_id = first_id
        self.objects: list[ObjectInfo] = []
        self.wall_height_m = house.wall_height_m
        p = np.asarray(room.polygon)
        self.rect = (float(p[:, 0].min()), float(p[:, 1].min()), float(p[:, 0].max()), float(p[:, 1].max()))
        inset = config.wall_thickness_m / 2 + 0.02
        x0, y0, x1, y1 = self.rect
        self.interior = (x0 + inset, y0 + inset, x1 - inset, y1 - inset)
        self.blocked: dict[int, tuple[float, float, float, float]] = {}  # object id -> footprint
        self.keep_clear: list[tuple[float, float, float, float]] = []
        self.wall_busy: dict[int, list[tuple[float, float]]] = {0: [], 1: [], 2: [], 3: []}
        self.placement: dict[int, tuple[int, float, float]] = {}  # id -> (side, s, width)
        self.doors = [d for d in house.doorways if room.id in d.rooms]
        self._init_grid()

    # ----------------------------------------------------------------- geometry helpers

    def side_of(self, center: tuple[float, float]) -> int | None:
        """Which wall of the room a point on its boundary lies on."""
        x0, y0, x1, y1 = self.rect
        cx, cy = center
        for side, d in ((0, abs(cy - y0)), (1, abs(cx - x1)), (2, abs(cy - y1)), (3, abs(cx - x0))):
            if d < 1e-6:
                return side
        return None

    def wall_span(self, side: int) -> tuple[float, float]:
        """Interior extent along a wall (x for S/N walls, y for E/W walls)."""
        x0, y0, x1, y1 = self.interior
        return (x0, x1) if side in (0, 2) else (y0, y1)

    def aabb(self, side: int, s: float, depth: float, width: float) -> tuple[float, float, float, float]:
        """Footprint of an object of (depth, width) backed against wall ``side`` at position s."""
        x0, y0, x1, y1 = self.interior
        if side == 0:
            return (s - width / 2, y0, s + width / 2, y0 + depth)
        if side == 2:
            return (s - width / 2, y1 - depth, s + width / 2, y1)
        if side == 1:
            return (x1 - depth, s - width / 2, x1, s + width / 2)
        return (x0, s - width / 2, x0 + depth, s + width / 2)

    def fits(self, box, ignore: tuple[int, ...] = ()) -> bool:
        """Whether a footprint lies in the interior, clear of doorways and other furniture."""
        x0, y0, x1, y1 = self.interior
        if box[0] < x0 - 1e-6 or box[1] < y0 - 1e-6 or box[2] > x1 + 1e-6 or box[3] > y1 + 1e-6:
            return False
        others = [b for k, b in self.blocked.items() if k not in ignore] + self.keep_clear
        return not any(_overlap(box, b, _GAP_M) for b in others)

    # ----------------------------------------------------------------- connectivity

    def _init_grid(self) -> None:
        cfg = self.config
        res, t = cfg.nav_resolution_m, cfg.wall_thickness_m
        x0, y0, x1, y1 = self.rect
        m = 0.5
        self.g_origin, shape = grid_frame(np.array([[x0 - m, x1 + m], [y0 - m, y1 + m]]), res)
        free = np.zeros(shape, dtype=bool)
        ix0, iy0, ix1, iy1 = x0 + t / 2, y0 + t / 2, x1 - t / 2, y1 - t / 2
        mark_box(free, self.g_origin, res, ((ix0 + ix1) / 2, (iy0 + iy1) / 2),
                 ((ix1 - ix0) / 2, (iy1 - iy0) / 2), 0)
        self.probes: list[tuple[int, int]] = []
        self.clear_probes: list[tuple[int, int]] = []  # the same, deep enough for the clear grid
        dlen = cfg.door_clearance_m
        reach = t / 2 + cfg.agent_radius_m + 0.15  # probe depth inside the room
        clear_reach = t / 2 + cfg.min_clear_width_m / 2 + 0.15
        for d in self.doors:
            side = self.side_of(d.center)
            if side is None:
                continue
            nx, ny = ((0, 1), (-1, 0), (0, -1), (1, 0))[side]  # inward normal
            cx, cy = d.center
            hw = d.width_m / 2
            # The gap through the wall, open to the grid border outside.
            mark_box(free, self.g_origin, res, d.center, (hw, m) if side in (0, 2) else (m, hw), 0)
            self.probes.append(_cell(self.g_origin, res, (cx + nx * reach, cy + ny * reach)))
            deep = (cx + nx * clear_reach, cy + ny * clear_reach)
            self.clear_probes.append(_cell(self.g_origin, res, deep))
            w = hw + 0.15
            if side in (0, 2):
                self.keep_clear.append((cx - w, min(cy, cy + ny * dlen), cx + w, max(cy, cy + ny * dlen)))
                self.wall_busy[side].append((cx - hw - 0.1, cx + hw + 0.1))
            else:
                self.keep_clear.append((min(cx, cx + nx * dlen), cy - w, max(cx, cx + nx * dlen), cy + w))
                self.wall_busy[side].append((cy - hw - 0.1, cy + hw + 0.1))
        if not self.probes:
            self.probes.append(_cell(self.g_origin, res, self.room.center))
            self.clear_probes.append(self.probes[0])
        self.g_nav = erode(free, res, cfg.agent_radius_m)  # walls only; objects are cut out below
        self.main_cells = self._main_count(self.g_nav)
        # Version 2: the free space eroded by half the clear width, where a one-cell corridor is a
        # passage min_clear_width_m wide (None: version 1, or a room whose empty floor has none).
        self.g_clear = None
        if cfg.generator_version >= 2:
            clear = erode(free, res, cfg.min_clear_width_m / 2)
            self.g_clear = clear if self._main_count(clear, self.clear_probes) >= 0 else None

    def _main_count(self, nav: np.ndarray, probes: list[tuple[int, int]] | None = None) -> int:
        """Cells of the component holding all doorway probes, or -1 if they are split apart."""
        labels, _ = ndimage.label(nav, structure=np.ones((3, 3), dtype=bool))
        ids = {int(labels[p]) for p in (self.probes if probes is None else probes)}
        if len(ids) != 1 or 0 in ids:
            return -1
        return int((labels == ids.pop()).sum())

    def keeps_connected(self, center, half_extents, yaw: float) -> bool:
        """Whether adding a blocking footprint keeps every doorway of the room connected (version
        2: through passages ``min_clear_width_m`` wide).

        The footprint grown by the agent radius (half the clear width) is cut from the eroded free
        space (a little more conservative than eroding again, and much faster)."""
        r, res = self.config.agent_radius_m, self.config.nav_resolution_m
        nav = self.g_nav.copy()
        mark_box(nav, self.g_origin, res, center, half_extents, yaw, value=False, inflate_m=r + 0.5 * res)
        count = self._main_count(nav)
        if count < 0:
            return False
        allowed = ((2 * half_extents[0] + 2 * r) * (2 * half_extents[1] + 2 * r) + _LOSS_TOL_M2) / res**2
        if self.main_cells >= 0 and self.main_cells - count > allowed:
            return False
        if self.g_clear is not None:
            clear = self.g_clear.copy()
            grow = self.config.min_clear_width_m / 2 + 0.5 * res
            mark_box(clear, self.g_origin, res, center, half_extents, yaw, value=False, inflate_m=grow)
            if self._main_count(clear, self.clear_probes) < 0:
                return False
            self.g_clear = clear
        self.g_nav, self.main_cells = nav, count
        return True

    # ----------------------------------------------------------------- object creation

    def draw_size(self, spec: Spec,
                  width: tuple[float, float] | None = None) -> tuple[float, float, float]:
        """(depth, width, height) in metres drawn from a spec, on a 1 cm grid."""
        d = round(float(self.rng.uniform(*spec.depth)), 2)
        w = round(float(self.rng.uniform(*(width or spec.width))), 2)
        h = round(float(self.rng.uniform(*spec.height)), 2)
        return d, w, h

    def add(self, category: str, center: tuple[float, float], size, yaw: float, box, z: float | None = None,
            blocking: bool = True, side: int | None = None, s: float = 0.0,
            check: bool = True, ignore: tuple[int, ...] = ()) -> ObjectInfo | None:
        """Create an object if its footprint fits and keeps the room connected; draw its colour,
        state and model (always, in the same order, even when it is then dropped)."""
        spec = SPECS[category]
        color = spec.colors[int(self.rng.integers(len(spec.colors)))] if spec.colors else None
        state = spec.states[int(self.rng.integers(len(spec.states)))] if spec.states else None
        u = float(self.rng.random())
        if check and not self.fits(box, ignore):
            return None
        yaw = math.atan2(math.sin(yaw), math.cos(yaw))
        if blocking and not self.keeps_connected(center, (size[0] / 2, size[1] / 2), yaw):
            return None
        obj = ObjectInfo(
            id=self.next_id,
            category=category,
            room_id=self.room.id,
            position=(round(center[0], 4), round(center[1], 4), round(size[2] / 2 if z is None else z, 4)),
            size_m=(float(size[0]), float(size[1]), float(size[2])),
            yaw_rad=yaw,
            color=color,
            state=state,
            model=self.choose_model(category, u),
        )
        self.next_id += 1
        self.objects.append(obj)
        if blocking:
            self.blocked[obj.id] = box
        if side is not None:
            self.placement[obj.id] = (side, s, size[1])
            if size[2] > _TALL_M:
                self.wall_busy[side].append((s - size[1] / 2, s + size[1] / 2))
        return obj

    def against_wall(self, category: str, size=None, sides=None, prefer: str = "any",
                     near: tuple[float, float] | None = None) -> ObjectInfo | None:
        """An object backed against a wall (tried in ``sides`` order, random by default).

        prefer: "any" (uniform over free positions), "corner" (an end of the wall), "near"
        (the free position closest to ``near``).
        """
        size = size or self.draw_size(SPECS[category])
        slot = self.wall_slot(size[0], size[1], sides, prefer, near)
        if slot is None:
            return None
        side, s = slot
        box = self.aabb(side, s, size[0], size[1])
        return self.add(category, _box_center(box), size, _yaw_of_side(side), box, side=side, s=s)

    def row(self, categories: list[str], prefer: str = "corner") -> list[ObjectInfo]:
        """Objects side by side along one wall (a kitchen counter run); drops items from the end
        until the row fits."""
        sizes = [self.draw_size(SPECS[c]) for c in categories]
        for n in range(len(categories), 0, -1):
            widths = [sz[1] for sz in sizes[:n]]
            total = sum(widths) + (_GAP_M + 0.01) * (n - 1)
            depth = max(sz[0] for sz in sizes[:n])
            slot = self.wall_slot(depth, total, None, prefer, None)
            if slot is None:
                continue
            side, s0 = slot
            placed, s = [], s0 - total / 2
            for cat, sz in zip(categories[:n], sizes[:n], strict=True):
                box = self.aabb(side, s + sz[1] / 2, sz[0], sz[1])
                obj = self.add(cat, _box_center(box), sz, _yaw_of_side(side), box, side=side, s=s + sz[1] / 2)
                if obj is not None:
                    placed.append(obj)
                s += sz[1] + _GAP_M + 0.01
            return placed
        return []

    def wall_slot(self, depth: float, width: float, sides=None, prefer: str = "any",
                  near: tuple[float, float] | None = None) -> tuple[int, float] | None:
        """A free (wall side, position along it) for a footprint of (depth, width), or None."""
        order = list(sides) if sides is not None else [int(k) for k in self.rng.permutation(4)]
        pick = float(self.rng.random())
        for side in order:
            lo, hi = self.wall_span(side)
            if hi - lo < width:
                continue
            cands = np.arange(lo + width / 2, hi - width / 2 + 1e-9, 0.05)
            ok = [float(s) for s in cands if self.fits(self.aabb(side, float(s), depth, width))]
            if not ok:
                continue
            if prefer == "corner":
                return side, (ok[0] if pick < 0.5 else ok[-1])
            if prefer == "near" and near is not None:
                return side, min(ok, key=lambda v: _dist(_box_center(self.aabb(side, v, depth, width)), near))
            return side, ok[min(int(pick * len(ok)), len(ok) - 1)]
        return None

    def beside(self, anchor: ObjectInfo, category: str, size=None, which: int = 0) -> ObjectInfo | None:
        """An object on the same wall right next to ``anchor`` (which: 0 = either, +1/-1 = a side)."""
        size = size or self.draw_size(SPECS[category])
        if anchor.id not in self.placement:
            return None
        side, s_a, w_a = self.placement[anchor.id]
        d, w, _ = size
        dirs = [which] if which else ([1, -1] if self.rng.random() < 0.5 else [-1, 1])
        for sign in dirs:
            s = s_a + sign * (w_a / 2 + _GAP_M + 0.01 + w / 2)
            box = self.aabb(side, s, d, w)
            if self.fits(box):
                return self.add(category, _box_center(box), size, _yaw_of_side(side), box, side=side, s=s)
        return None

    def in_front(self, anchor: ObjectInfo, category: str, gap_m: float, size=None,
                 facing_back: bool = False, blocking: bool = True) -> ObjectInfo | None:
        """An object centred in front of ``anchor`` (same yaw, or facing it when facing_back)."""
        size = size or self.draw_size(SPECS[category])
        d, w, _ = size
        c, s = math.cos(anchor.yaw_rad), math.sin(anchor.yaw_rad)
        off = anchor.size_m[0] / 2 + gap_m + d / 2
        center = (anchor.position[0] + c * off, anchor.position[1] + s * off)
        yaw = anchor.yaw_rad + (math.pi if facing_back else 0.0)
        box = _rotated_aabb(center, d, w, yaw)
        return self.add(category, center, size, yaw, box, blocking=blocking, check=blocking,
                        ignore=(anchor.id,))

    def centered(self, category: str, size=None, tries: int = 6) -> ObjectInfo | None:
        """An object near the middle of the room, its long side along the room's long side."""
        size = size or self.draw_size(SPECS[category])
        d, w, _ = size
        x0, y0, x1, y1 = self.interior
        yaw = math.pi / 2 if (x1 - x0) >= (y1 - y0) else 0.0  # local y (width) along the long side
        jit = self.rng.uniform(-0.4, 0.4, size=(tries, 2))
        for k in range(tries):
            center = ((x0 + x1) / 2 + jit[k, 0] * (k > 0), (y0 + y1) / 2 + jit[k, 1] * (k > 0))
            box = _rotated_aabb(center, d, w, yaw)
            if self.fits(box):
                return self.add(category, center, size, yaw, box)
        return None

    def around(self, table: ObjectInfo, n_chairs: int) -> list[ObjectInfo]:
        """Up to ``n_chairs`` chairs around a table, facing it (long sides first, then the ends)."""
        spec = SPECS["chair"]
        td, tw = table.size_m[0], table.size_m[1]
        per_side = max(1, int(tw // 0.6))
        offsets = [(-(per_side - 1) / 2 + k) * (tw / per_side) for k in range(per_side)]
        slots = []
        for off in offsets:
            slots += [(+1, off), (-1, off)]
        slots += [(+2, 0.0), (-2, 0.0)]
        c, s = math.cos(table.yaw_rad), math.sin(table.yaw_rad)
        chairs = []
        for side, off in slots:
            if len(chairs) >= n_chairs:
                break
            size = self.draw_size(spec)
            if abs(side) == 1:  # along the table's local x, facing back toward it
                r = td / 2 + size[0] / 2 - 0.12
                lx, ly, yaw = side * r, off, table.yaw_rad + (math.pi if side > 0 else 0.0)
            else:
                r = tw / 2 + size[0] / 2 - 0.12
                turn = -math.pi / 2 if side > 0 else math.pi / 2
                lx, ly, yaw = 0.0, math.copysign(r, side), table.yaw_rad + turn
            center = (table.position[0] + c * lx - s * ly, table.position[1] + s * lx + c * ly)
            box = _rotated_aabb(center, size[0], size[1], yaw)
            obj = self.add("chair", center, size, yaw, box, ignore=(table.id,))
            if obj is not None:
                chairs.append(obj)
        return chairs

    def painting(self) -> ObjectInfo | None:
        """A painting on a free stretch of wall (not over doors or tall furniture)."""
        spec = SPECS["painting"]
        d, w, h = self.draw_size(spec)
        order = [int(k) for k in self.rng.permutation(4)]
        pick = float(self.rng.random())
        t = self.config.wall_thickness_m
        for side in order:
            lo, hi = self.wall_span(side)
            cands = [s for s in np.arange(lo + w / 2 + 0.1, hi - w / 2 - 0.1 + 1e-9, 0.05)
                     if not any(s + w / 2 + 0.1 > a and s - w / 2 - 0.1 < b for a, b in self.wall_busy[side])]
            if not cands:
                continue
            s = float(cands[min(int(pick * len(cands)), len(cands) - 1)])
            x0, y0, x1, y1 = self.rect
            off = t / 2 + d / 2 + 0.005
            center = ((s, y0 + off), (x1 - off, s), (s, y1 - off), (x0 + off, s))[side]
            z = min(_PAINTING_Z_M, self.wall_height_m - h / 2 - 0.2)
            obj = self.add("painting", center, (d, w, h), _yaw_of_side(side), None, z=z, blocking=False,
                           check=False)
            if obj is not None:
                self.wall_busy[side].append((s - w / 2, s + w / 2))
            return obj
        return None

    def rug(self, center: tuple[float, float] | None = None, yaw: float | None = None) -> ObjectInfo | None:
        """A rug (never blocks), shrunk to fit the room."""
        d, w, h = self.draw_size(SPECS["rug"])
        x0, y0, x1, y1 = self.interior
        if center is None:
            center = ((x0 + x1) / 2, (y0 + y1) / 2)
        if yaw is None:
            yaw = 0.0 if (x1 - x0) >= (y1 - y0) else math.pi / 2
        along_x = abs(math.cos(yaw)) > 0.5
        room_d, room_w = ((x1 - x0), (y1 - y0)) if along_x else ((y1 - y0), (x1 - x0))
        d, w = min(d, round(room_d - 0.6, 2)), min(w, round(room_w - 0.6, 2))
        if d < 0.8 or w < 0.8:
            return None
        ex, ey = (d / 2, w / 2) if along_x else (w / 2, d / 2)  # keep the whole rug in the room
        center = (min(max(center[0], x0 + ex + 0.1), x1 - ex - 0.1),
                  min(max(center[1], y0 + ey + 0.1), y1 - ey - 0.1))
        return self.add("rug", center, (d, w, h), yaw, None, blocking=False, check=False)


def _overlap(a, b, gap: float) -> bool:
    return a[0] < b[2] + gap and b[0] < a[2] + gap and a[1] < b[3] + gap and b[1] < a[3] + gap


def _box_center(box) -> tuple[float, float]:
    return ((box[0] + box[2]) / 2, (box[1] + box[3]) / 2)


def _rotated_aabb(center, depth: float, width: float, yaw: float) -> tuple[float, float, float, float]:
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    ex, ey = (c * depth + s * width) / 2, (s * depth + c * width) / 2
    return (center[0] - ex, center[1] - ey, center[0] + ex, center[1] + ey)


def _dist(a, b) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def _cell(origin, res: float, p) -> tuple[int, int]:
    return int(math.floor((p[0] - origin[0]) / res)), int(math.floor((p[1] - origin[1]) / res))
