"""HM3D semantic annotations as our scene metadata and label images (no habitat-sim import).

``HabitatSemantics.from_scene`` reads a habitat ``SemanticScene`` (``objects`` with ``semantic_id``,
``category.name()``, ``aabb`` and ``region``; ``regions`` with ``id``, ``category`` and ``aabb``) and
builds lookup tables from habitat semantic ids (the values of the SEMANTIC sensor) to:

- instance: our object id = semantic id + 1 (so 0 is "no object"); structure (wall, floor,
  ceiling) and unannotated pixels are 0, as in the procedural simulator;
- semantic: index into ``categories`` = ("background", sorted category names...);
- room: index of the object's region in ``semantic_scene.regions``, -1 when it has none.

HM3D v0.2 regions carry no room labels, so a region's room type is its category when it has a
real one (MP3D-style scenes) and otherwise inferred from the objects in it (a bed makes a bedroom,
a toilet a bathroom...), "room" when nothing tells. Room polygons are the regions' x-y bounding
rectangles (of the region's aabb, else of its objects).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from fasteqa.sim.habitat_frames import habitat_to_world
from fasteqa.types import ObjectInfo, RoomInfo

# Categories that are the building, not objects: instance 0 (their category stays in `semantic`).
STRUCTURE_CATEGORIES = frozenset({"wall", "floor", "ceiling", "unknown", "void", ""})
_NO_ROOM_LABEL = frozenset({"", "unknown", "no label", "none", "-", "misc", "other"})
# Object categories that tell a room type (HM3D raw names), strongest evidence first on ties.
ROOM_HINTS = {
    "toilet": "bathroom", "shower": "bathroom", "bathtub": "bathroom",
    "bed": "bedroom",
    "stove": "kitchen", "oven": "kitchen", "refrigerator": "kitchen", "fridge": "kitchen",
    "microwave": "kitchen", "dishwasher": "kitchen", "kitchen cabinet": "kitchen",
    "kitchen counter": "kitchen", "kitchen island": "kitchen",
    "washing machine": "laundry room", "dryer": "laundry room",
    "treadmill": "gym", "exercise bike": "gym", "exercise machine": "gym",
    "car": "garage",
    "dining table": "dining room",
    "desk": "home office", "office chair": "home office", "computer": "home office",
    "sofa": "living room", "couch": "living room", "tv": "living room", "fireplace": "living room",
}
_HINT_ORDER = {room: i for i, room in enumerate(dict.fromkeys(ROOM_HINTS.values()))}


def _name(category) -> str:
    if category is None:
        return "unknown"
    name = category.name() if callable(getattr(category, "name", None)) else getattr(category, "name", "")
    return " ".join(str(name).lower().replace("_", " ").split())


def _aabb_min_max(aabb) -> tuple[np.ndarray, np.ndarray] | None:
    """(min, max) habitat corners of a habitat AABB (box3f: center/sizes; magnum Range3D: min/max)."""
    if aabb is None:
        return None
    if hasattr(aabb, "min") and hasattr(aabb, "max") and not callable(aabb.min):
        lo, hi = np.asarray(aabb.min, dtype=np.float64), np.asarray(aabb.max, dtype=np.float64)
    else:
        c, s = getattr(aabb, "center", None), getattr(aabb, "sizes", None)
        if c is None or s is None:
            return None
        c = np.asarray(c() if callable(c) else c, dtype=np.float64)
        s = np.asarray(s() if callable(s) else s, dtype=np.float64)
        lo, hi = c - s / 2.0, c + s / 2.0
    if lo.shape != (3,) or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        return None
    return lo, hi


def _world_box(lo_h: np.ndarray, hi_h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a, b = habitat_to_world(lo_h), habitat_to_world(hi_h)
    return np.minimum(a, b), np.maximum(a, b)


def infer_room_type(object_categories: list[str]) -> str:
    """Room type voted by the indicative objects in a region ("room" when none)."""
    votes = Counter(ROOM_HINTS[c] for c in object_categories if c in ROOM_HINTS)
    if not votes:
        return "room"
    return min(votes, key=lambda r: (-votes[r], _HINT_ORDER[r]))


@dataclass(frozen=True, eq=False)
class HabitatSemantics:
    """Metadata and id lookup tables (index = habitat semantic id) of one scene."""

    objects: tuple[ObjectInfo, ...] = ()
    rooms: tuple[RoomInfo, ...] = ()
    categories: tuple[str, ...] = ("background",)
    instance_lut: np.ndarray = field(default_factory=lambda: np.zeros(1, np.int32))
    semantic_lut: np.ndarray = field(default_factory=lambda: np.zeros(1, np.int32))
    room_lut: np.ndarray = field(default_factory=lambda: np.full(1, -1, np.int32))

    @classmethod
    def from_scene(cls, semantic_scene) -> HabitatSemantics:
        """Tables from a habitat SemanticScene; an empty instance when it is None or unannotated."""
        raw_objects = [o for o in (getattr(semantic_scene, "objects", None) or []) if o is not None]
        if not raw_objects:
            return cls()
        regions = [r for r in (getattr(semantic_scene, "regions", None) or []) if r is not None]
        region_index = {str(r.id): i for i, r in enumerate(regions)}
        rows = []  # (semantic id, category, room id, world box or None)
        for o in raw_objects:
            sid = getattr(o, "semantic_id", None)
            if sid is None:  # older bindings: id "<level>_<region>_<object>"
                sid = int(str(o.id).split("_")[-1])
            region = getattr(o, "region", None)
            room = region_index.get(str(region.id), -1) if region is not None else -1
            box = _aabb_min_max(getattr(o, "aabb", None))
            wbox = _world_box(*box) if box else None
            rows.append((int(sid), _name(getattr(o, "category", None)), room, wbox))
        categories = ("background", *sorted({c for _, c, _, _ in rows} - {"background"}))
        cat_index = {c: i for i, c in enumerate(categories)}
        size = max(sid for sid, _, _, _ in rows) + 1
        instance_lut = np.zeros(size, np.int32)
        semantic_lut = np.zeros(size, np.int32)
        room_lut = np.full(size, -1, np.int32)
        objects = []
        members: dict[int, list[tuple[str, tuple[np.ndarray, np.ndarray] | None]]] = {}
        for sid, cat, room, box in rows:
            if sid < 0:
                continue
            semantic_lut[sid] = cat_index[cat]
            room_lut[sid] = room
            members.setdefault(room, []).append((cat, box))
            if cat in STRUCTURE_CATEGORIES or box is None:
                continue
            instance_lut[sid] = sid + 1
            lo, hi = box
            objects.append(
                ObjectInfo(
                    id=sid + 1, category=cat, room_id=room,
                    position=tuple(float(v) for v in (lo + hi) / 2.0),
                    size_m=tuple(float(v) for v in hi - lo),
                )
            )
        rooms = []
        for i, r in enumerate(regions):
            mem = members.get(i, [])
            label = _name(getattr(r, "category", None))
            rtype = label if label not in _NO_ROOM_LABEL else infer_room_type([c for c, _ in mem])
            box = _aabb_min_max(getattr(r, "aabb", None))
            wbox = _world_box(*box) if box else None
            if wbox is None or np.any(wbox[1][:2] - wbox[0][:2] <= 1e-6):
                boxes = [b for _, b in mem if b is not None]
                if not boxes:
                    continue
                wbox = (np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0))
            (x0, y0, _), (x1, y1, _) = wbox
            x0, y0, x1, y1 = float(x0), float(y0), float(x1), float(y1)
            poly = ((x0, y0), (x1, y0), (x1, y1), (x0, y1))
            rooms.append(RoomInfo(id=i, type=rtype, name=rtype, polygon=poly))
        known = {r.id for r in rooms}
        room_lut[~np.isin(room_lut, list(known))] = -1
        objects = [o if o.room_id in known else _with_room(o, -1) for o in objects]
        return cls(tuple(objects), tuple(rooms), categories, instance_lut, semantic_lut, room_lut)

    def label_images(self, semantic_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(H, W) habitat semantic ids -> (instance, semantic, room), each (H, W) int32."""
        ids = np.asarray(semantic_ids).astype(np.int64)
        valid = (ids >= 0) & (ids < len(self.instance_lut))
        idx = np.where(valid, ids, 0)
        instance = np.where(valid, self.instance_lut[idx], 0).astype(np.int32)
        semantic = np.where(valid, self.semantic_lut[idx], 0).astype(np.int32)
        room = np.where(valid, self.room_lut[idx], -1).astype(np.int32)
        return instance, semantic, room


def _with_room(o: ObjectInfo, room_id: int) -> ObjectInfo:
    return ObjectInfo(o.id, o.category, room_id, o.position, o.size_m, o.yaw_rad, o.color, o.state, o.model)
