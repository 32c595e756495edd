"""The in-memory description of a procedural house, shared by layout, furnishing, navigation and
the renderer. Layout and furnishing produce a ``House``; the renderer and the navigation grid
consume it. All coordinates are world frame (z-up), metres; the floor is at z = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fasteqa.types import DoorwayInfo, NavGrid, ObjectInfo, RoomInfo


@dataclass(frozen=True)
class WallSegment:
    """A wall box from p0 to p1 (its centre line), ``thickness_m`` thick, spanning z0..z1.

    Door gaps are already cut out; the wall above a doorway is a segment with z0 = door height.
    rooms: ids of the rooms on the left and right of p0->p1 (-1 = outside the house).
    colors: named palette colour of each face side (left, right), None for an exterior face.
    """

    p0: tuple[float, float]
    p1: tuple[float, float]
    thickness_m: float
    z0: float
    z1: float
    rooms: tuple[int, int]
    colors: tuple[str | None, str | None]


@dataclass(frozen=True, eq=False)
class House:
    """A generated house: rooms, openings, walls, objects and the navigation grid.

    categories: semantic id -> name; index 0 "background", then structure ("wall", "floor",
    "ceiling", "door") then object categories. objects' ``model`` names an asset key (or None
    for the primitive tier). bounds: (3, 2) [[xmin, xmax], [ymin, ymax], [0, wall_height_m]].
    """

    seed: int
    rooms: tuple[RoomInfo, ...]
    doorways: tuple[DoorwayInfo, ...]
    walls: tuple[WallSegment, ...]
    objects: tuple[ObjectInfo, ...]
    categories: tuple[str, ...]
    bounds: np.ndarray
    wall_height_m: float
    nav_grid: NavGrid | None = None


# Semantic categories of the procedural houses. Index = semantic id. Structure first, then objects.
STRUCTURE_CATEGORIES = ("background", "wall", "floor", "ceiling", "door")
OBJECT_CATEGORIES = (
    "bed",
    "sofa",
    "armchair",
    "chair",
    "dining table",
    "desk",
    "coffee table",
    "tv",
    "lamp",
    "plant",
    "bookshelf",
    "wardrobe",
    "nightstand",
    "toilet",
    "washbasin",
    "bathtub",
    "shower",
    "fridge",
    "stove",
    "kitchen cabinet",
    "washing machine",
    "treadmill",
    "exercise bike",
    "car",
    "shelf",
    "painting",
    "rug",
)
CATEGORIES = STRUCTURE_CATEGORIES + OBJECT_CATEGORIES
