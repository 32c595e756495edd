"""The label spaces of the learned perception network and how a view becomes its input.

The classes are fixed by the recipe and written into every model card; the backend reads them
from the card, never from the simulator. ``OBJECT_CLASSES`` are the procedural catalogue's 27
object categories, ``ROOM_CLASSES`` the 12 room types of ``fasteqa.types.ROOM_TYPES``,
``COLOR_CLASSES`` the 12 colour names of ``perception.vocabulary.COLORS`` and ``STATE_CLASSES``
the on/off states of lamps and TVs, ``SURFACE_CLASSES`` the wall paints and floor finishes
(for "what colour are the walls of the kitchen?"). Index 0 of every per-pixel label is "none" (background,
outside any room, no colour, no state).

``network_input`` and ``sample_labels`` are the one place that decides how a camera frame is
brought to the network's size: training views and the agent's views go through the same code.
"""

from __future__ import annotations

import numpy as np

from fasteqa.perception.vocabulary import COLORS
from fasteqa.types import ROOM_TYPES

OBJECT_CLASSES: tuple[str, ...] = (
    "bed", "sofa", "armchair", "chair", "dining table", "desk", "coffee table", "tv", "lamp",
    "plant", "bookshelf", "wardrobe", "nightstand", "toilet", "washbasin", "bathtub", "shower",
    "fridge", "stove", "kitchen cabinet", "washing machine", "treadmill", "exercise bike", "car",
    "shelf", "painting", "rug",
)  # fmt: skip
ROOM_CLASSES: tuple[str, ...] = tuple(ROOM_TYPES)
COLOR_CLASSES: tuple[str, ...] = tuple(COLORS)
STATE_CLASSES: tuple[str, ...] = ("on", "off")
WALL_COLOR_CLASSES: tuple[str, ...] = (
    "off-white", "cream", "light gray", "pale blue", "pale green", "light yellow", "peach",
    "lavender", "sage", "terracotta",
)  # fmt: skip
FLOOR_COLOR_CLASSES: tuple[str, ...] = (
    "oak", "walnut", "light wood", "gray tile", "white tile", "beige carpet", "blue carpet",
    "concrete", "terracotta tile",
)  # fmt: skip
SURFACE_CLASSES: tuple[str, ...] = tuple(f"wall {c}" for c in WALL_COLOR_CLASSES) + tuple(
    f"floor {c}" for c in FLOOR_COLOR_CLASSES
)
"""The paint of a wall pixel or the finish of a floor pixel (the procedural houses' palettes)."""

DEPTH_SCALE_M = 5.0
"""Depth enters the network as depth / 5 m (0 where nothing was hit)."""


def centres(n_in: int, n_out: int) -> np.ndarray:
    """Indices of the source rows (or columns) nearest the centres of ``n_out`` output cells."""
    return np.minimum(((np.arange(n_out) + 0.5) * n_in / n_out).astype(np.int64), n_in - 1)


def resize_rgb(rgb: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(H, W, 3) uint8 -> (h, w, 3) float32 in [0, 1]; ``size`` = (w, h). Box average when H, W
    are whole multiples of h, w (the agent's 640x480 to 160x120), else nearest sampling."""
    w, h = size
    H, W = rgb.shape[:2]
    if H % h == 0 and W % w == 0:
        fy, fx = H // h, W // w
        # Box sums by strided adds in integers: exact, so equal to a float32 mean, 10x faster.
        x = rgb.astype(np.uint16)
        rows = x[0::fy].copy()
        for k in range(1, fy):
            rows += x[k::fy]
        sums = rows[:, 0::fx].copy()
        for k in range(1, fx):
            sums += rows[:, k::fx]
        return sums.astype(np.float32) / np.float32(fy * fx) / np.float32(255.0)
    return rgb[np.ix_(centres(H, h), centres(W, w))].astype(np.float32) / np.float32(255.0)


def sample_labels(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """A label or depth image at the centres of the output cells (no averaging across labels)."""
    w, h = size
    H, W = image.shape[:2]
    return image[np.ix_(centres(H, h), centres(W, w))]


def network_input(rgb: np.ndarray, depth: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """One view as the network's input: (4, h, w) float32, RGB in [0, 1] then depth / 5 m."""
    x = np.empty((4, size[1], size[0]), dtype=np.float32)
    x[:3] = resize_rgb(rgb, size).transpose(2, 0, 1)
    x[3] = np.nan_to_num(sample_labels(depth, size).astype(np.float32)) / np.float32(DEPTH_SCALE_M)
    return x
