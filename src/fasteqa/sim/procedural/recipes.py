"""What furniture each room type gets: one recipe per room type. The catalogue (sizes, colours,
states, models) is ``catalog``; the placement primitives are ``placement.RoomFurnisher``; the
house-wide loop is ``furnishing.furnish``.
"""

from __future__ import annotations

import math

from fasteqa.sim.procedural.catalog import SPECS, Range
from fasteqa.sim.procedural.placement import RoomFurnisher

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
