"""Top-down map drawing with Pillow (after the episode, never on the agent's hot path).

World frame z-up, metres; the image shows +x to the right and +y up. Map arrays are indexed
``[i, j]`` with i along x and j along y, cell [0, 0]'s lower-left corner at ``origin``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

UNKNOWN = (205, 208, 214)
EXPLORED = (250, 250, 247)
OCCUPIED = (52, 56, 64)
ROOM_LINE = (120, 130, 150)
TRAJECTORY = (37, 99, 235)
POSE = (220, 38, 38)
FOV = (250, 204, 21, 90)
DOORWAY = (234, 88, 12)
FRONTIER = (22, 163, 74)
GOAL = (192, 38, 211)
EVIDENCE = (202, 138, 4)


@dataclass(frozen=True)
class Marker:
    """A scored point on the map (a doorway cluster, a frontier, an evidence object).

    x, y: world position in metres; score: shown next to it when not None; size: cluster size in
    cells (drawn radius grows with it); label: text shown instead of the score.
    """

    x: float
    y: float
    score: float | None = None
    size: float | None = None
    label: str | None = None


@dataclass(frozen=True, eq=False)
class TopDownScene:
    """What the map shows at one step. Arrays: (X, Y) bool; every field optional but ``bounds``.

    bounds: ((xmin, xmax), (ymin, ymax)) metres. rooms: (name, polygon) pairs.
    trajectory: agent positions so far (x, y). pose: (x, y, yaw_rad). hfov_deg: camera field of
    view; frontiers are drawn in queue order (rank 1 first).
    """

    bounds: tuple[tuple[float, float], tuple[float, float]]
    occupied: np.ndarray | None = None
    explored: np.ndarray | None = None
    origin: tuple[float, float] = (0.0, 0.0)
    cell_m: float = 0.1
    rooms: Sequence[tuple[str, Sequence[tuple[float, float]]]] = ()
    trajectory: Sequence[tuple[float, float]] = ()
    pose: tuple[float, float, float] | None = None
    hfov_deg: float | None = None
    view_range_m: float = 3.0
    doorways: Sequence[Marker] = ()
    frontiers: Sequence[Marker] = ()
    evidence: Sequence[Marker] = ()
    goal: tuple[float, float] | None = None
    title: str = ""
    extra: dict = field(default_factory=dict)


def _font(size: int) -> ImageFont.ImageFont:
    try:
        return ImageFont.load_default(size=size)
    except (TypeError, OSError):  # Pillow without FreeType: the fixed bitmap font
        return ImageFont.load_default()


def draw_topdown(scene: TopDownScene, side_px: int = 480, max_px_per_m: float = 60.0) -> Image.Image:
    """Render ``scene`` as an RGB image whose longer side is ``side_px`` (at most ``max_px_per_m``
    pixels per metre, so that a tiny scene is not blown up)."""
    (x0, x1), (y0, y1) = scene.bounds
    margin_m = 0.5
    x0, x1, y0, y1 = x0 - margin_m, x1 + margin_m, y0 - margin_m, y1 + margin_m
    scale = min(max_px_per_m, side_px / max(x1 - x0, y1 - y0, 1e-6))
    title_h = 18 if scene.title else 0
    w, h = max(1, int(math.ceil((x1 - x0) * scale))), max(1, int(math.ceil((y1 - y0) * scale)))

    def to_px(x: float, y: float) -> tuple[float, float]:
        return (x - x0) * scale, title_h + (y1 - y) * scale

    img = Image.new("RGB", (w, h + title_h), UNKNOWN)
    _draw_grid(img, scene, x0, y1, scale, title_h)
    overlay = Image.new("RGBA", img.size, (0, 0, 0, 0))
    od = ImageDraw.Draw(overlay)
    if scene.pose is not None and scene.hfov_deg:
        px, py, yaw = scene.pose
        half = math.radians(scene.hfov_deg) / 2
        pts = [to_px(px, py)] + [
            to_px(px + scene.view_range_m * math.cos(yaw + a), py + scene.view_range_m * math.sin(yaw + a))
            for a in np.linspace(-half, half, 12)
        ]
        od.polygon(pts, fill=FOV)
    img.paste(overlay, (0, 0), overlay)

    d = ImageDraw.Draw(img)
    small, tiny = _font(12), _font(10)
    _draw_rooms(d, scene, to_px, small)
    if len(scene.trajectory) >= 2:
        d.line([to_px(*p) for p in scene.trajectory], fill=TRAJECTORY, width=2, joint="curve")
    for rank, m in enumerate(scene.frontiers, start=1):
        cx, cy = to_px(m.x, m.y)
        r = 3.5
        d.ellipse([cx - r, cy - r, cx + r, cy + r], fill=FRONTIER)
        if rank <= 5:
            d.text((cx + 5, cy - 5), str(rank), fill=FRONTIER, font=tiny)
    for m in scene.doorways:
        cx, cy = to_px(m.x, m.y)
        r = 4 + min(6.0, math.sqrt(m.size or 1.0))
        d.ellipse([cx - r, cy - r, cx + r, cy + r], outline=DOORWAY, width=2)
        text = m.label if m.label is not None else (f"{m.score:.2f}" if m.score is not None else "")
        if text:
            d.text((cx + r + 2, cy - 6), text, fill=DOORWAY, font=tiny)
    for m in scene.evidence:
        cx, cy = to_px(m.x, m.y)
        r = 6
        d.polygon(
            [(cx, cy - r), (cx + r, cy), (cx, cy + r), (cx - r, cy)], fill=EVIDENCE, outline=(120, 80, 0)
        )
        if m.label:
            d.text((cx + r + 2, cy), m.label, fill=(120, 80, 0), font=tiny, anchor="lm")
    if scene.goal is not None:
        gx, gy = to_px(*scene.goal)
        d.line([gx - 5, gy - 5, gx + 5, gy + 5], fill=GOAL, width=2)
        d.line([gx - 5, gy + 5, gx + 5, gy - 5], fill=GOAL, width=2)
    if scene.pose is not None:
        px, py, yaw = scene.pose
        tip = to_px(px + 0.45 * math.cos(yaw), py + 0.45 * math.sin(yaw))
        left = to_px(px + 0.25 * math.cos(yaw + 2.5), py + 0.25 * math.sin(yaw + 2.5))
        right = to_px(px + 0.25 * math.cos(yaw - 2.5), py + 0.25 * math.sin(yaw - 2.5))
        d.polygon([tip, left, right], fill=POSE, outline=(255, 255, 255))
    if scene.title:
        d.rectangle([0, 0, img.width, title_h], fill=(30, 41, 59))
        d.text((6, title_h / 2), scene.title, fill=(241, 245, 249), font=small, anchor="lm")
    return img


def _draw_rooms(d: ImageDraw.ImageDraw, scene: TopDownScene, to_px: Callable, font: Any) -> None:
    """Room outlines, then their names (over every outline)."""
    for _name, poly in scene.rooms:
        if len(poly) >= 3:
            d.polygon([to_px(*p) for p in poly], outline=ROOM_LINE)
    for name, poly in scene.rooms:
        if len(poly) >= 3:
            cx = float(np.mean([p[0] for p in poly]))
            cy = float(np.mean([p[1] for p in poly]))
            d.text(
                to_px(cx, cy),
                name,
                fill=(71, 85, 105),
                font=font,
                anchor="mm",
                stroke_width=2,
                stroke_fill=(255, 255, 255),
            )


def _draw_grid(img: Image.Image, scene: TopDownScene, x0: float, y1: float, scale: float, top: int) -> None:
    """Paint explored and occupied cells (nearest-neighbour scaled) onto ``img``."""
    layers = [(scene.explored, EXPLORED), (scene.occupied, OCCUPIED)]
    if all(a is None for a, _ in layers):
        return
    shape = next(a.shape for a, _ in layers if a is not None)
    rgba = np.zeros((shape[1], shape[0], 4), dtype=np.uint8)  # rows = y (flipped), cols = x
    for arr, color in layers:
        if arr is None or arr.shape != shape:
            continue
        mask = np.flipud(np.asarray(arr, dtype=bool).T)
        rgba[mask] = (*color, 255)
    tile = Image.fromarray(rgba, "RGBA")
    size = (max(1, round(shape[0] * scene.cell_m * scale)), max(1, round(shape[1] * scene.cell_m * scale)))
    tile = tile.resize(size, Image.NEAREST)
    ox = round((scene.origin[0] - x0) * scale)
    oy = round(top + (y1 - (scene.origin[1] + shape[1] * scene.cell_m)) * scale)
    img.paste(tile, (ox, oy), tile)


def legend_items() -> list[tuple[str, tuple[int, ...]]]:
    """(label, colour) pairs for the report's legend."""
    return [
        ("unexplored", UNKNOWN),
        ("explored", EXPLORED),
        ("obstacle", OCCUPIED),
        ("trajectory", TRAJECTORY),
        ("agent + field of view", POSE),
        ("doorway cluster (score)", DOORWAY),
        ("frontier (queue rank)", FRONTIER),
        ("goal", GOAL),
        ("evidence object", EVIDENCE),
    ]
