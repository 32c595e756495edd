"""The furniture catalogue: per-category size ranges, colours and states, and which asset model
an object gets in each asset tier.

Sizes are (depth along the direction the object faces, width, height) ranges in metres.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from fasteqa.errors import ConfigError
from fasteqa.sim.procedural import assets as assets_catalog
from fasteqa.sim.procedural.palette import OBJECT_COLORS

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
    cache: dict[str, tuple[str, ...]] = {}

    def choose(category: str, u: float) -> str | None:
        if category not in cache:
            cache[category] = tuple(assets_catalog.model_keys(category))
        keys = cache[category]
        return keys[min(int(u * len(keys)), len(keys) - 1)] if keys else None

    return choose
