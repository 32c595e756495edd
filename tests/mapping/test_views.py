"""Unexplored area in line of sight, per bearing and per heading (fasteqa.mapping.views)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fasteqa.mapping.maps import Maps2D
from fasteqa.mapping.views import best_turn, heading_gains, ray_gains

HFOV = math.radians(120.0)


def _maps(explored: np.ndarray, occupied: np.ndarray | None = None) -> Maps2D:
    occ = np.zeros_like(explored) if occupied is None else occupied
    free = ~occ
    return Maps2D(occ, free, explored, free, free, origin=(0.0, 0.0), voxel_size_m=0.1)


def test_nothing_to_gain_where_everything_around_is_explored():
    maps = _maps(np.ones((100, 100), bool))
    assert ray_gains(maps, (5.0, 5.0), 3.5).max() == 0.0
    assert best_turn(maps, (5.0, 5.0), 0.0, HFOV, 3.5)[1] == 0.0


def test_the_best_heading_faces_the_unexplored_side_and_its_gain_is_the_wedge_area():
    explored = np.ones((100, 100), bool)
    explored[:, 50:] = False  # y >= 5 m unexplored: the agent at (5, 5) has it on its left
    turn, gain = best_turn(_maps(explored), (5.0, 5.0), 0.0, HFOV, 3.5)
    # Every heading from 60° to 120° sees the whole wedge inside the unexplored half: the smallest
    # such turn wins.
    assert turn == pytest.approx(math.pi / 3, abs=math.radians(5.1))
    # A 120° wedge of radius 3.5 m: (1/3) π r², to within the ray sampling.
    assert gain == pytest.approx(math.pi * 3.5**2 / 3, rel=0.12)
    # Facing it already: no turn needed.
    turn, _ = best_turn(_maps(explored), (5.0, 5.0), math.pi / 2, HFOV, 3.5)
    assert abs(turn) <= math.radians(5.1)


def test_walls_hide_what_lies_behind_them():
    explored = np.ones((100, 100), bool)
    explored[:, 60:] = False
    occupied = np.zeros((100, 100), bool)
    occupied[:, 55] = True  # a wall at y = 5.5 m between the agent and the unexplored side
    assert ray_gains(_maps(explored, occupied), (5.0, 5.0), 3.5).max() == 0.0
    assert ray_gains(_maps(explored), (5.0, 5.0), 3.5).max() > 0.0


def test_heading_gains_wrap_around():
    rays = np.zeros(72)
    rays[0] = 1.0  # bearing 0 only
    h = heading_gains(rays, HFOV)
    assert h[0] == h[5] == h[-5] == 1.0  # views whose field of view holds bearing 0, both sides
    assert h[36] == 0.0
    assert h.sum() == pytest.approx(25.0)  # 12 bearings either side, and its own


@pytest.mark.parametrize("hfov", [0.0, 0.1, 1.0, 2.0, 6.0, 2 * math.pi, 7.0])
def test_heading_gains_are_the_window_sums_of_the_rays(hfov):
    rays = np.random.default_rng(0).random(72)
    half = round(hfov / 2 / (2 * math.pi / 72))
    expected = (np.full(72, rays.sum()) if 2 * half + 1 > 72 else
                [sum(rays[(k + d) % 72] for d in range(-half, half + 1)) for k in range(72)])
    assert heading_gains(rays, hfov) == pytest.approx(expected)
