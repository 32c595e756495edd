"""Explore-EQA's prompt points: lettered points on the current view toward the reachable frontiers,
scored by a VLM, written into the semantic value map (Ren et al. 2024, "Explore until Confident").

Per view:

1. **Points** (``find_prompt_points``): for each frontier of the map (best first) that the view
   shows (one of its cells, the one nearest its centre, is drawn inside the view and not hidden),
   the farthest point of the planned path toward that cell, at most ``max_distance_m`` along it
   (one step), on the floor, that projects into the view (at least ``circle_radius_px`` inside the
   border) and is not hidden (the depth at its pixel is not nearer than the point). It is kept when it lies
   ``min_separation_m`` from the points kept before it (and its disc does not overlap theirs); at
   most ``max_points``, lettered A, B, ... from left to right. Only directions the agent can walk
   get a letter. With ``free_space_points``, a view that shows fewer than ``min_points`` frontier
   directions is filled up to ``min_points`` with reachable floor it shows (1 to 3 m away,
   farthest first), as Explore-EQA takes its points from the free space in view.
2. **LSV** (local semantic value): the letters are drawn on the view (``drawing.draw_points``) and
   the ``chooser`` role picks the direction to explore for the question; its probabilities (one-hot
   on its pick when the backend has none) times n / ``max_points``.
3. **GSV** (global semantic value): p(yes) of "is any direction in this view worth exploring for
   the question" (the ``question_relevance`` role with the ``worth_exploring`` template where the
   backend renders templates, ``YesProbability``; else its p(yes) for the question itself),
   exp(p / T) / F.
4. **Values**: LSV_i · GSV on the map cells within ``disc_radius_m`` of point i, as a running mean
   per cell. The map holds LSV · GSV divided by the largest GSV, exp(1 / T) / F, so that it stays in
   [0, 1] (``ValueMap``); ``value_scale`` is that factor, which the frontier weights multiply back in.

A view with fewer than ``min_points`` points is not scored: no model call, nothing written (as the
original asks only when it has at least 2 points).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Protocol, runtime_checkable

import numpy as np

from fasteqa.agent.exploration import StepContext, cut_path
from fasteqa.agent.peers.drawing import LETTERS, draw_points
from fasteqa.agent.peers.explore_eqa_config import PromptPointsConfig
from fasteqa.mapping import Mapper
from fasteqa.mapping.value_map import ValueMap
from fasteqa.perception.base import Choice, ChoiceOption
from fasteqa.perception.shared.prompt_sets import PromptSet
from fasteqa.types import Observation


@dataclass(frozen=True)
class PromptPoint:
    """One lettered point: where it lies (world metres, on the floor), where it is drawn, and the
    frontier whose direction it stands for."""

    label: str
    xy: tuple[float, float]
    pixel: tuple[int, int]
    """(u, v) in the view, pixels."""
    frontier_xy: tuple[float, float] | None
    """The frontier cell (of the cluster, the one in view nearest its centre) the point leads to;
    None for a point on free floor (``free_space_points``)."""
    depth_m: float
    """Its z-depth in the camera frame, metres."""


def project(point_world: np.ndarray, obs: Observation) -> tuple[float, float, float] | None:
    """(u, v, z-depth) of a world point (3,) in ``obs``'s image; None behind the camera."""
    T = np.asarray(obs.T_world_camera, dtype=np.float64)
    cam = T[:3, :3].T @ (np.asarray(point_world, dtype=np.float64) - T[:3, 3])
    if cam[2] <= 0.1:
        return None
    K = np.asarray(obs.K, dtype=np.float64)
    return K[0, 0] * cam[0] / cam[2] + K[0, 2], K[1, 1] * cam[1] / cam[2] + K[1, 2], float(cam[2])


def floor_height(mapper: Mapper) -> float:
    """The map's floor height (the bottom of its volume), metres."""
    return float(mapper.volume.origin[2])


def find_prompt_points(
    mapper: Mapper, obs: Observation, here_xy: tuple[float, float], config: PromptPointsConfig
) -> list[PromptPoint]:
    """The prompt points of ``obs`` (module docstring, step 1), lettered left to right."""
    h, w = obs.depth.shape
    r = config.circle_radius_px
    floor_z = floor_height(mapper)
    kept: list[tuple[tuple[float, float], tuple[int, int], tuple[float, float], float]] = []
    for frontier in mapper.frontiers():
        if len(kept) >= config.max_points:
            break
        goal = _goal_in_view(mapper, frontier, obs, floor_z, config)
        path = None if goal is None else mapper.plan(here_xy, goal)
        if path is None:
            continue
        point = _farthest_visible(path.waypoints_xy, obs, floor_z, config)
        if point is None:
            continue
        xy, (u, v), depth_m = point
        if any(math.dist(xy, k[0]) < config.min_separation_m for k in kept):
            continue
        if any(math.hypot(u - k[1][0], v - k[1][1]) < 2 * r for k in kept):  # the discs would overlap
            continue
        kept.append((xy, (u, v), goal, depth_m))
    if config.free_space_points and len(kept) < config.min_points:
        for xy, px, depth_m in _free_floor_in_view(mapper, obs, here_xy, floor_z, config):
            if len(kept) >= config.min_points:
                break
            if any(math.dist(xy, k[0]) < config.min_separation_m for k in kept):
                continue
            if any(math.hypot(px[0] - k[1][0], px[1] - k[1][1]) < 2 * r for k in kept):
                continue
            kept.append((xy, px, None, depth_m))
    kept.sort(key=lambda k: k[1][0])
    return [PromptPoint(LETTERS[i], xy, px, f, d) for i, (xy, px, f, d) in enumerate(kept)]


_SAMPLE_M = 0.25  # the path toward a frontier is tried every this many metres


def _visible(
    pixels: np.ndarray, depth_m: np.ndarray, obs: Observation, config: PromptPointsConfig
) -> np.ndarray:
    """(N,) bool: the projected points ``pixels`` ((N, 2) float u, v) with z-depth ``depth_m`` lie
    inside the view (a disc's radius from the border), in front of the camera and not hidden."""
    h, w = obs.depth.shape
    r = config.circle_radius_px
    u, v = np.round(pixels[:, 0]).astype(np.int64), np.round(pixels[:, 1]).astype(np.int64)
    ok = (depth_m > 0.1) & (u >= r) & (u < w - r) & (v >= r) & (v < h - r)
    seen = np.zeros(len(u))
    seen[ok] = obs.depth[v[ok], u[ok]]
    return ok & ~((seen > 0) & (seen < depth_m - config.occlusion_tolerance_m))


def _project_many(xy: np.ndarray, z: float, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) pixels and (N,) z-depths of the floor points ``xy`` ((N, 2) world metres at height z)."""
    T = np.asarray(obs.T_world_camera, dtype=np.float64)
    world = np.column_stack([xy, np.full(len(xy), z)])
    cam = (world - T[:3, 3]) @ T[:3, :3]
    K = np.asarray(obs.K, dtype=np.float64)
    zc = np.where(cam[:, 2] > 1e-6, cam[:, 2], 1e-6)
    return np.column_stack([K[0, 0] * cam[:, 0] / zc + K[0, 2], K[1, 1] * cam[:, 1] / zc + K[1, 2]]), cam[
        :, 2
    ]


def _goal_in_view(mapper: Mapper, frontier, obs: Observation, floor_z: float,
                  config: PromptPointsConfig) -> tuple[float, float] | None:  # fmt: skip
    """The cell of the frontier's cluster that the view shows nearest its centre (world xy); the
    centre itself when the cluster has no cells listed; None when the view shows none of it."""
    cells = np.asarray(frontier.cells)
    if len(cells) == 0:
        return frontier.center_xy
    maps = mapper.maps
    xy = np.asarray(maps.origin) + (cells + 0.5) * maps.voxel_size_m
    pixels, depth = _project_many(xy, floor_z, obs)
    shown = _visible(pixels, depth, obs, config)
    if not shown.any():
        return None
    xy = xy[shown]
    best = int(np.argmin(np.hypot(*(xy - np.asarray(frontier.center_xy)).T)))
    return float(xy[best, 0]), float(xy[best, 1])


def _farthest_visible(
    waypoints_xy: np.ndarray, obs: Observation, floor_z: float, config: PromptPointsConfig
) -> tuple[tuple[float, float], tuple[int, int], float] | None:
    """The farthest point of the path (at most ``max_distance_m`` along it, at least
    ``min_distance_m`` from its start) that is drawn inside the view and not hidden: (xy, (u, v),
    z-depth); None when no such point."""
    h, w = obs.depth.shape
    r = config.circle_radius_px
    pts = np.asarray(waypoints_xy, dtype=np.float64)
    start = pts[0]
    steps = int(config.max_distance_m / _SAMPLE_M)
    for k in range(steps, 0, -1):
        end = cut_path(pts, k * _SAMPLE_M)[-1]
        if math.dist(end, start) < config.min_distance_m:
            break
        uvz = project(np.array([end[0], end[1], floor_z]), obs)
        if uvz is None:
            continue
        u, v = int(round(uvz[0])), int(round(uvz[1]))
        if not (r <= u < w - r and r <= v < h - r):
            continue
        seen = float(obs.depth[v, u])
        if 0 < seen < uvz[2] - config.occlusion_tolerance_m:  # something nearer hides it
            continue
        return (float(end[0]), float(end[1])), (u, v), uvz[2]
    return None


def _free_floor_in_view(
    mapper: Mapper, obs: Observation, here_xy: tuple[float, float], floor_z: float, config: PromptPointsConfig
) -> list[tuple[tuple[float, float], tuple[int, int], float]]:
    """Reachable floor cells the view shows, between ``min_distance_m`` and ``max_distance_m``
    from the agent, farthest first (every other cell): (xy, (u, v), z-depth)."""
    maps = mapper.maps
    ci, cj = mapper.to_cell(here_xy)
    n = int(math.ceil(config.max_distance_m / maps.voxel_size_m))
    i0, j0 = max(0, ci - n), max(0, cj - n)
    window = maps.reachable[i0 : ci + n + 1 : 2, j0 : cj + n + 1 : 2]
    cells = np.argwhere(window) * 2 + np.array([i0, j0])
    if len(cells) == 0:
        return []
    xy = np.asarray(maps.origin) + (cells + 0.5) * maps.voxel_size_m
    d = np.hypot(*(xy - np.asarray(here_xy)).T)
    near = (d >= max(config.min_distance_m, 1.0)) & (d <= config.max_distance_m)
    xy, d = xy[near], d[near]
    pixels, depth = _project_many(xy, floor_z, obs)
    shown = _visible(pixels, depth, obs, config)
    order = np.argsort(-d[shown], kind="stable")
    xy, pixels, depth = xy[shown][order], pixels[shown][order], depth[shown][order]
    return [((float(a), float(b)), (int(round(u)), int(round(v))), float(z))
            for (a, b), (u, v), z in zip(xy, pixels, depth, strict=True)]  # fmt: skip


def disc_cells(mapper: Mapper, xy: tuple[float, float], radius_m: float) -> np.ndarray:
    """(N, 2) map cells within ``radius_m`` of ``xy`` inside the map's grid."""
    maps = mapper.maps
    ci, cj = mapper.to_cell(xy)
    n = int(math.ceil(radius_m / maps.voxel_size_m))
    di, dj = np.mgrid[-n : n + 1, -n : n + 1]
    inside = (di**2 + dj**2) * maps.voxel_size_m**2 <= radius_m**2
    i, j = ci + di[inside], cj + dj[inside]
    X, Y = maps.explored.shape
    ok = (i >= 0) & (i < X) & (j >= 0) & (j < Y)
    return np.stack([i[ok], j[ok]], axis=1).astype(np.int64)


def local_values(choice: Choice, n_points: int, max_points: int) -> np.ndarray:
    """LSV per point: the chooser's probabilities (one-hot on its pick without them) · n / max."""
    if len(choice.probabilities) == n_points:
        p = np.asarray(choice.probabilities, dtype=np.float64)
    else:
        p = np.zeros(n_points)
        if choice.index is not None:
            p[choice.index] = 1.0
    return np.clip(p * n_points / max_points, 0.0, 1.0)


def global_value(p_yes: float, config: PromptPointsConfig) -> float:
    """GSV = exp(p / T) / F."""
    return math.exp(min(max(p_yes, 0.0), 1.0) / config.gsv_temperature) / config.gsv_factor


def value_scale(config: PromptPointsConfig) -> float:
    """The largest GSV, exp(1 / T) / F: the value map holds LSV · GSV divided by it."""
    return global_value(1.0, config)


@runtime_checkable
class YesProbability(Protocol):
    """A question-relevance backend that renders prompt templates (the ``openai`` backend):
    ``yes_probability(role, template, obs, **fields)`` is p("yes") of that template's reply."""

    def yes_probability(self, role: str, name: str, obs: Observation, **fields) -> float: ...


def worth_exploring(relevance: object, obs: Observation, question: str) -> float:
    """p(yes) that some direction in ``obs`` is worth exploring for ``question`` (module docstring,
    step 3)."""
    if isinstance(relevance, YesProbability):
        return float(
            relevance.yes_probability("question_relevance", "worth_exploring", obs, question=question)
        )
    return float(relevance.p_yes(obs, question))


@dataclass(frozen=True)
class ScoredPoints:
    """One view's prompt points with their values: LSV per point, GSV, and the drawn view."""

    points: tuple[PromptPoint, ...]
    lsv: tuple[float, ...]
    gsv: float
    drawn: Observation
    choice: Choice


class PromptPointValues:
    """Finds, scores and writes one view's prompt points (module docstring). ``chooser`` and
    ``relevance`` are the perception roles; each call is counted in the step's ``ctx.calls``."""

    def __init__(self, values: ValueMap, config: PromptPointsConfig, chooser: object, relevance: object,
                 prompts: PromptSet):  # fmt: skip
        self.values, self.config = values, config
        self.chooser, self.relevance, self.prompts = chooser, relevance, prompts
        self.scale = value_scale(config)

    def options(self, points: Sequence[PromptPoint], floor_z: float) -> list[ChoiceOption]:
        return [ChoiceOption(p.label, f"direction {p.label}", pixel=p.pixel, position=(*p.xy, floor_z))
                for p in points]  # fmt: skip

    def drawn(self, obs: Observation, points: Sequence[PromptPoint]) -> Observation:
        rgb = draw_points(obs.rgb, [(p.label, p.pixel) for p in points], self.config.circle_radius_px)
        return replace(obs, rgb=rgb)

    def score(self, ctx: StepContext, question: str, targets: Sequence[str]) -> ScoredPoints | None:
        """Find the view's points; with at least ``min_points``, ask LSV and GSV and write the
        values into the map. None when the view has too few points."""
        here = (ctx.pose.x, ctx.pose.y)
        points = find_prompt_points(ctx.mapper, ctx.obs, here, self.config)
        if len(points) < self.config.min_points:
            return None
        drawn = self.drawn(ctx.obs, points)
        options = self.options(points, floor_height(ctx.mapper))
        prompt = self.prompts.render(
            "explore_direction", question=question, letters=", ".join(p.label for p in points)
        )
        with ctx.timed("perception"):
            choice = self.chooser.choose(prompt, options, views=[drawn], targets=list(targets))
            p_yes = worth_exploring(self.relevance, drawn, question)
        ctx.calls.update(chooser=1, question_relevance=1)
        ctx.images.update(chooser=1, question_relevance=1)  # the drawn view each
        lsv = local_values(choice, len(points), self.config.max_points)
        gsv = global_value(p_yes, self.config)
        self.write(ctx.mapper, points, lsv * gsv / self.scale)
        return ScoredPoints(tuple(points), tuple(float(x) for x in lsv), gsv, drawn, choice)

    def write(self, mapper: Mapper, points: Sequence[PromptPoint], values: np.ndarray) -> None:
        """Each point's value (in [0, 1]) on the cells of its disc."""
        maps = mapper.maps
        self.values.align(maps.origin, maps.explored.shape, maps.voxel_size_m)
        for point, value in zip(points, values, strict=True):
            self.values.add(
                disc_cells(mapper, point.xy, self.config.disc_radius_m), float(min(max(value, 0.0), 1.0))
            )
