"""Named colours of the procedural houses: object colours questions can ask about, and the wall and
floor finishes of rooms. Values are linear-ish sRGB floats in 0..1.

Object colour names are the words a person would use ("red", "beige"); wall and floor names
describe a finish ("light gray", "oak"). Every name used by layout or furnishing is in ``PALETTE``.
"""

from __future__ import annotations

from fasteqa.errors import SceneError

RGB = tuple[float, float, float]

# Basic colour words, used for furniture (the answers of colour questions).
OBJECT_PALETTE: dict[str, RGB] = {
    "red": (0.75, 0.12, 0.12),
    "orange": (0.93, 0.50, 0.12),
    "yellow": (0.95, 0.82, 0.20),
    "green": (0.20, 0.55, 0.25),
    "blue": (0.16, 0.32, 0.70),
    "purple": (0.45, 0.22, 0.58),
    "pink": (0.93, 0.55, 0.68),
    "brown": (0.45, 0.29, 0.16),
    "black": (0.08, 0.08, 0.09),
    "white": (0.93, 0.93, 0.91),
    "gray": (0.50, 0.50, 0.52),
    "beige": (0.86, 0.78, 0.62),
}

# Wall paints.
WALL_PALETTE: dict[str, RGB] = {
    "off-white": (0.92, 0.90, 0.86),
    "cream": (0.95, 0.91, 0.78),
    "light gray": (0.78, 0.79, 0.80),
    "pale blue": (0.72, 0.81, 0.90),
    "pale green": (0.76, 0.86, 0.74),
    "light yellow": (0.96, 0.92, 0.68),
    "peach": (0.96, 0.80, 0.68),
    "lavender": (0.80, 0.76, 0.90),
    "sage": (0.66, 0.74, 0.62),
    "terracotta": (0.78, 0.48, 0.36),
}

# Floor finishes.
FLOOR_PALETTE: dict[str, RGB] = {
    "oak": (0.70, 0.53, 0.33),
    "walnut": (0.42, 0.28, 0.17),
    "light wood": (0.83, 0.70, 0.52),
    "gray tile": (0.58, 0.59, 0.60),
    "white tile": (0.88, 0.88, 0.86),
    "beige carpet": (0.78, 0.71, 0.58),
    "blue carpet": (0.36, 0.44, 0.60),
    "concrete": (0.55, 0.55, 0.53),
    "terracotta tile": (0.70, 0.40, 0.28),
}

PALETTE: dict[str, RGB] = {**OBJECT_PALETTE, **WALL_PALETTE, **FLOOR_PALETTE}
"""Every colour name used in a procedural house -> RGB in 0..1."""

OBJECT_COLORS: tuple[str, ...] = tuple(OBJECT_PALETTE)
WALL_COLORS: tuple[str, ...] = tuple(WALL_PALETTE)
FLOOR_COLORS: tuple[str, ...] = tuple(FLOOR_PALETTE)

# Floor finishes that suit each room type (wet rooms tiled, garage concrete, ...).
FLOORS_BY_ROOM: dict[str, tuple[str, ...]] = {
    "hallway": ("oak", "light wood", "walnut", "gray tile"),
    "entryway": ("gray tile", "terracotta tile", "oak", "white tile"),
    "living room": ("oak", "walnut", "light wood", "beige carpet"),
    "dining room": ("oak", "walnut", "light wood", "terracotta tile"),
    "kitchen": ("white tile", "gray tile", "terracotta tile", "light wood"),
    "bedroom": ("oak", "light wood", "beige carpet", "blue carpet", "walnut"),
    "bathroom": ("white tile", "gray tile"),
    "home office": ("oak", "walnut", "light wood", "blue carpet"),
    "laundry room": ("white tile", "gray tile", "concrete"),
    "storage room": ("concrete", "gray tile", "light wood"),
    "gym": ("concrete", "gray tile", "blue carpet"),
    "garage": ("concrete",),
}


def rgb(name: str) -> RGB:
    """The RGB (0..1) of a palette colour name; SceneError for an unknown name."""
    try:
        return PALETTE[name]
    except KeyError as e:
        raise SceneError(f"unknown palette colour {name!r}; known: {', '.join(PALETTE)}") from e
