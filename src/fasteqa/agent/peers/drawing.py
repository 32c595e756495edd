"""Lettered points drawn on an RGB view (the prompt points a chooser reads), with numpy only.

A filled white disc with a black rim and a black capital letter in a 5x7 bitmap font, scaled to
the disc, as Explore-EQA draws its prompt points.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

# 5x7 glyphs, one string of 7 rows per letter ("#" = ink).
_GLYPHS = {
    "A": (".###.", "#...#", "#...#", "#####", "#...#", "#...#", "#...#"),
    "B": ("####.", "#...#", "#...#", "####.", "#...#", "#...#", "####."),
    "C": (".###.", "#...#", "#....", "#....", "#....", "#...#", ".###."),
    "D": ("####.", "#...#", "#...#", "#...#", "#...#", "#...#", "####."),
    "E": ("#####", "#....", "#....", "####.", "#....", "#....", "#####"),
    "F": ("#####", "#....", "#....", "####.", "#....", "#....", "#...."),
    "G": (".###.", "#...#", "#....", "#.###", "#...#", "#...#", ".###."),
    "H": ("#...#", "#...#", "#...#", "#####", "#...#", "#...#", "#...#"),
}
LETTERS = "".join(_GLYPHS)
"""The letters that can be drawn, in order (option labels "A", "B", ...)."""


def glyph(letter: str) -> np.ndarray:
    """(7, 5) bool bitmap of ``letter`` (one of ``LETTERS``)."""
    if letter not in _GLYPHS:
        raise ValueError(f"no glyph for {letter!r}; drawable letters: {LETTERS}")
    return np.array([[c == "#" for c in row] for row in _GLYPHS[letter]], dtype=bool)


def draw_points(rgb: np.ndarray, points: Sequence[tuple[str, tuple[int, int]]], radius_px: int) -> np.ndarray:
    """A copy of ``rgb`` ((H, W, 3) uint8) with each ``(letter, (u, v))`` drawn as a white disc of
    ``radius_px`` with a black rim and the letter in black (clipped at the image border)."""
    out = np.array(rgb, dtype=np.uint8, copy=True)
    h, w = out.shape[:2]
    r = max(3, int(radius_px))
    for letter, (u, v) in points:
        bitmap = glyph(letter)
        i0, i1, j0, j1 = max(0, v - r), min(h, v + r + 1), max(0, u - r), min(w, u + r + 1)
        if i0 >= i1 or j0 >= j1:
            continue
        rows, cols = np.mgrid[i0:i1, j0:j1]
        d2 = (rows - v) ** 2 + (cols - u) ** 2
        patch = out[i0:i1, j0:j1]
        patch[d2 <= r * r] = 0
        patch[d2 <= (r - max(1, r // 6)) ** 2] = 255
        # The glyph fills about 1.2 radii in height: one font pixel is s x s image pixels.
        s = max(1, int(round(1.2 * r / 7)))
        gh, gw = 7 * s, 5 * s
        big = np.kron(bitmap, np.ones((s, s), dtype=bool))
        top, left = v - gh // 2, u - gw // 2
        gi0, gj0 = max(0, -top), max(0, -left)
        gi1, gj1 = min(gh, h - top), min(gw, w - left)
        if gi0 < gi1 and gj0 < gj1:
            ink = big[gi0:gi1, gj0:gj1]
            region = out[top + gi0 : top + gi1, left + gj0 : left + gj1]
            region[ink] = 0
    return out
