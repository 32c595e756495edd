"""What furniture each room type gets: per-category size ranges, colours and states, and one
recipe per room type. The placement itself is ``furnishing.RoomFurnisher``.

Sizes are (depth along the direction the object faces, width, height) ranges in metres.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from fasteqa.errors import ConfigError
from fasteqa.sim.procedural.palette import OBJECT_COLORS

if TYPE_CHECKING:
    from fasteqa.sim.procedural.furnishing import RoomFurnisher

ASSET_TIERS = ("furnished", "primitive")
Range = tuple[float, float]
WOOD = ("brown", "white", "black", "beige", "gray")
ON_OFF = ("on", "off")


@dataclass(frozen=True)
class Spec:
    """Size ranges (metres), colour names (None: colour is not an attribute) and states."""

    depth: Range
    width: Range
    height: Range
    colors: tuple[str, ...] | None = None
    states: tuple[str, ...] | None = None
    blocks: bool = True


SPECS: dict[str, Spec] = {
    "bed": Spec((1.95, 2.1), (0.9, 1.8), (0.5, 0.65), OBJECT_COLORS),
    "sofa": Spec((0.85, 1.0), (1.8, 2.5), (0.75, 0.9), OBJECT_COLORS),
    "armchair": Spec((0.78, 0.9), (0.75, 0.9), (0.8, 0.95), OBJECT_COLORS),
    "chair": Spec(
        (0.45, 0.52),
        (0.42, 0.5),
        (0.8, 0.95),
        ("brown", "black", "white", "red", "blue", "green", "gray", "yellow"),
    ),
    "dining table": Spec((0.8, 1.0), (1.2, 1.9), (0.73, 0.77), WOOD),
    "desk": Spec((0.6, 0.75), (1.0, 1.5), (0.72, 0.76), WOOD),
    "coffee table": Spec((0.5, 0.65), (0.9, 1.2), (0.4, 0.45), WOOD),
    "tv": Spec((0.3, 0.45), (0.9, 1.4), (0.95, 1.2), ("black", "gray", "white"), ON_OFF),
    "lamp": Spec(
        (0.35, 0.45),
        (0.35, 0.45),
        (1.4, 1.7),
        ("white", "black", "gray", "yellow", "red", "blue", "beige"),
        ON_OFF,
    ),
    "plant": Spec((0.4, 0.55), (0.4, 0.55), (0.6, 1.4)),
    "bookshelf": Spec((0.3, 0.4), (0.8, 1.4), (1.6, 2.0), WOOD),
    "wardrobe": Spec((0.55, 0.62), (1.0, 1.8), (1.9, 2.2), WOOD),
    "nightstand": Spec((0.38, 0.45), (0.42, 0.5), (0.5, 0.6), WOOD),
    "toilet": Spec((0.6, 0.7), (0.38, 0.42), (0.75, 0.8), ("white",)),
    "washbasin": Spec((0.45, 0.55), (0.5, 0.8), (0.85, 0.9), ("white", "gray")),
    "bathtub": Spec((0.7, 0.8), (1.5, 1.75), (0.55, 0.6), ("white",)),
    "shower": Spec((0.8, 0.95), (0.8, 0.95), (2.0, 2.1), ("white", "gray")),
    "fridge": Spec((0.6, 0.7), (0.6, 0.75), (1.7, 1.9), ("white", "gray", "black", "red")),
    "stove": Spec((0.6, 0.62), (0.6, 0.7), (0.85, 0.9), ("white", "black", "gray")),
    "kitchen cabinet": Spec(
        (0.58, 0.62), (0.6, 1.2), (0.86, 0.9), ("white", "brown", "gray", "black", "beige", "green", "blue")
    ),
    "washing machine": Spec((0.55, 0.6), (0.6, 0.6), (0.85, 0.85), ("white", "gray")),
    "treadmill": Spec((1.7, 1.9), (0.7, 0.85), (1.3, 1.5), ("black", "gray")),
    "exercise bike": Spec((1.0, 1.2), (0.5, 0.6), (1.2, 1.4), ("black", "gray", "red")),
    "car": Spec(
        (4.2, 4.6),
        (1.7, 1.85),
        (1.4, 1.55),
        ("red", "blue", "black", "white", "gray", "green", "yellow", "orange"),
    ),
    "shelf": Spec((0.3, 0.42), (0.8, 1.4), (1.5, 1.9), ("gray", "brown", "white", "black")),
    "painting": Spec((0.04, 0.04), (0.5, 1.1), (0.4, 0.8), OBJECT_COLORS, blocks=False),
    "rug": Spec((1.4, 2.2), (2.0, 2.8), (0.01, 0.01), OBJECT_COLORS, blocks=False),
}


def model_chooser(assets: str) -> Callable[[str, float], str | None]:
    """A function (category, u in [0, 1)) -> asset key for the tier (None for "primitive")."""
    if assets not in ASSET_TIERS:
        raise ConfigError(f"unknown assets tier {assets!r}; valid: {', '.join(ASSET_TIERS)}")
    if assets == "primitive":
        return lambda category, u: None
    try:
        asset_catalog = importlib.import_module("fasteqa.sim.procedural.assets")
    except ImportError:  # asset catalogue not available: fall back to primitives
        return lambda category, u: None
    cache: dict[str, tuple[str, ...]] = {}

    def choose(category: str, u: float) -> str | None:
        if category not in cache:
            cache[category] = tuple(asset_catalog.model_keys(category))
        keys = cache[category]
        return keys[min(int(u * len(keys)), len(keys) - 1)] if keys else None

    return choose


BED_WIDTHS: dict[str, Range] = {
    "master bedroom": (1.6, 1.8),
    "guest bedroom": (1.4, 1.6),
    "kids bedroom": (0.9, 1.2),
}


def _chance(f: RoomFurnisher, p: float) -> bool:
    return float(f.rng.random()) < p


def _count(f: RoomFurnisher, lo: int, hi: int) -> int:
    return int(f.rng.integers(lo, hi + 1))


def _paintings(f: RoomFurnisher, lo: int, hi: int) -> None:
    for _ in range(_count(f, lo, hi)):
        f.painting()


def bedroom(f: RoomFurnisher) -> None:
    spec = SPECS["bed"]
    bed = f.against_wall("bed", f.draw_size(spec, BED_WIDTHS.get(f.room.name, (1.2, 1.8))))
    if bed is not None:
        for which in (1, -1)[: _count(f, 0, 2)]:
            stand = f.beside(bed, "nightstand", which=which)
            if stand is not None and _chance(f, 0.3):
                f.beside(stand, "lamp", which=which)
        if _chance(f, 0.4):
            x, y = bed.position[:2]
            foot = (x + math.cos(bed.yaw_rad) * 0.6, y + math.sin(bed.yaw_rad) * 0.6)
            f.rug(center=foot, yaw=bed.yaw_rad)
    f.against_wall("wardrobe")
    if _chance(f, 0.6 if f.room.name == "kids bedroom" else 0.3):
        desk = f.against_wall("desk")
        if desk is not None:
            f.in_front(desk, "chair", gap_m=-0.15, facing_back=True)
    for cat, p in (("lamp", 0.5), ("plant", 0.3), ("bookshelf", 0.3), ("armchair", 0.2)):
        if _chance(f, p):
            f.against_wall(cat, prefer="corner" if cat in ("lamp", "plant") else "any")
    if f.room.name == "master bedroom" and _chance(f, 0.3):
        f.against_wall("tv", near=bed.position[:2] if bed is not None else None, prefer="near")
    _paintings(f, 0, 1)


def living_room(f: RoomFurnisher, kitchenette: bool = False) -> None:
    if kitchenette:
        kitchen(f, with_table=False)
    sofa = f.against_wall("sofa")
    if sofa is not None:
        side = f.placement[sofa.id][0]
        table = f.in_front(sofa, "coffee table", gap_m=0.4)
        f.against_wall("tv", sides=[(side + 2) % 4], prefer="near", near=sofa.position[:2])
        if _chance(f, 0.6):
            f.rug(center=table.position[:2] if table is not None else None, yaw=sofa.yaw_rad)
        for _ in range(_count(f, 0, 2)):
            f.against_wall(
                "armchair", sides=[(side + 1) % 4, (side + 3) % 4], prefer="near", near=sofa.position[:2]
            )
    else:
        f.against_wall("tv")
    if _chance(f, 0.8):
        f.against_wall("lamp", prefer="corner")
    for _ in range(_count(f, 0, 2)):
        f.against_wall("plant", prefer="corner")
    if _chance(f, 0.6):
        f.against_wall("bookshelf")
    _paintings(f, 0, 1)


def dining_room(f: RoomFurnisher) -> None:
    table = f.centered("dining table")
    if table is not None:
        f.around(table, _count(f, 0, f.config.max_chairs))
    for cat, p in (("plant", 0.5), ("shelf", 0.3), ("lamp", 0.3)):
        if _chance(f, p):
            f.against_wall(cat, prefer="corner" if cat != "shelf" else "any")
    _paintings(f, 0, 2)


def kitchen(f: RoomFurnisher, with_table: bool = True) -> None:
    n = _count(f, 2, 4)
    stove_at = _count(f, 0, n - 1)
    f.row(["stove" if k == stove_at else "kitchen cabinet" for k in range(n)])
    f.against_wall("fridge", prefer="corner")
    if with_table and _chance(f, 0.5):
        table = f.centered("dining table", f.draw_size(SPECS["dining table"], (0.9, 1.3)))
        if table is not None:
            f.around(table, _count(f, 0, min(4, f.config.max_chairs)))
    if _chance(f, 0.3):
        f.against_wall("plant", prefer="corner")
    _paintings(f, 0, 1)


def bathroom(f: RoomFurnisher) -> None:
    x0, y0, x1, y1 = f.interior
    tub = max(x1 - x0, y1 - y0) >= 1.9 and _chance(f, 0.55)
    if not tub or f.against_wall("bathtub", prefer="corner") is None:
        f.against_wall("shower", prefer="corner")
    f.against_wall("toilet")
    f.against_wall("washbasin")
    for cat, p in (("shelf", 0.2), ("plant", 0.2), ("washing machine", 0.15)):
        if _chance(f, p):
            f.against_wall(cat)


def home_office(f: RoomFurnisher) -> None:
    desk = f.against_wall("desk")
    if desk is not None:
        f.in_front(desk, "chair", gap_m=-0.15, facing_back=True)
    for _ in range(_count(f, 1, 2)):
        f.against_wall("bookshelf")
    for cat, p in (("lamp", 0.7), ("plant", 0.5), ("armchair", 0.3)):
        if _chance(f, p):
            f.against_wall(cat, prefer="corner" if cat != "armchair" else "any")
    _paintings(f, 0, 1)


def laundry_room(f: RoomFurnisher) -> None:
    first = f.against_wall("washing machine", prefer="corner")
    if first is not None and _chance(f, 0.5):
        f.beside(first, "washing machine")
    f.against_wall("shelf")
    if _chance(f, 0.3):
        f.against_wall("kitchen cabinet")


def storage_room(f: RoomFurnisher) -> None:
    for _ in range(_count(f, 1, 4)):
        f.against_wall("shelf")


def gym(f: RoomFurnisher) -> None:
    if _chance(f, 0.8):
        f.against_wall("treadmill")
    for _ in range(_count(f, 1, 2)):
        f.against_wall("exercise bike")
    for cat, p in (("shelf", 0.3), ("tv", 0.3), ("plant", 0.2)):
        if _chance(f, p):
            f.against_wall(cat)


def garage(f: RoomFurnisher) -> None:
    if _chance(f, 0.8):
        x0, y0, x1, y1 = f.interior
        # Nose to the back wall, along the garage's long side.
        sides = [0, 2] if (y1 - y0) >= (x1 - x0) else [1, 3]
        f.against_wall("car", sides=sides)
    for _ in range(_count(f, 1, 2)):
        f.against_wall("shelf")


def hallway(f: RoomFurnisher) -> None:
    for _ in range(_count(f, 0, 2)):
        f.against_wall("plant", prefer="corner")
    if _chance(f, 0.3):
        f.against_wall("shelf")
    _paintings(f, 0, 2)


def entryway(f: RoomFurnisher) -> None:
    for cat, p in (("plant", 0.6), ("shelf", 0.5), ("lamp", 0.3)):
        if _chance(f, p):
            f.against_wall(cat, prefer="corner")
    _paintings(f, 0, 1)


RECIPES = {
    "bedroom": bedroom,
    "living room": living_room,
    "dining room": dining_room,
    "kitchen": kitchen,
    "bathroom": bathroom,
    "home office": home_office,
    "laundry room": laundry_room,
    "storage room": storage_room,
    "gym": gym,
    "garage": garage,
    "hallway": hallway,
    "entryway": entryway,
}


def furnish_room(f: RoomFurnisher, kitchenette: bool = False) -> None:
    """Run the recipe of the room's type (a living room without a kitchen gets a kitchenette)."""
    if f.room.type == "living room":
        living_room(f, kitchenette=kitchenette)
    else:
        RECIPES[f.room.type](f)
