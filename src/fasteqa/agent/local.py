"""Local relevance exploration (paper §4.2): approach relevant rooms, look around inside them."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from fasteqa.agent.config import AgentConfig
from fasteqa.agent.exploration import Action, StepContext, move_along
from fasteqa.mapping.views import best_turn
from fasteqa.perception.base import RoomHeatmap
from fasteqa.records import ActionKind, StepType
from fasteqa.types import Observation


def normalized(heat: np.ndarray) -> np.ndarray:
    """The heatmap min-max normalised to [0, 1] (all zeros when it is flat)."""
    lo, hi = float(heat.min()), float(heat.max())
    return (heat - lo) / (hi - lo) if hi > lo else np.zeros_like(heat)


def heat_blob(
    heat: np.ndarray, threshold: float, morph_px: int = 0, min_area_px: int = 0
) -> np.ndarray | None:
    """(H, W) bool: the largest blob of ``heat >= threshold``, after an opening then a closing with
    a ``morph_px`` square (0: none) and without blobs of at most ``min_area_px`` pixels; None when
    no blob is left."""
    mask = heat >= threshold
    if morph_px > 0:
        square = np.ones((morph_px, morph_px), dtype=bool)
        mask = ndimage.binary_closing(ndimage.binary_opening(mask, square), square)
    labels, n = ndimage.label(mask)
    if n == 0:
        return None
    sizes = np.bincount(labels.ravel())[1:]
    sizes[sizes <= min_area_px] = 0
    if not sizes.any():
        return None
    return labels == (int(np.argmax(sizes)) + 1)


def room_goal(
    obs: Observation,
    heat: np.ndarray,
    threshold: float,
    stride: int = 4,
    morph_px: int = 0,
    min_area_px: int = 0,
    depth_at: str = "median",
) -> tuple[float, float] | None:
    """Heatmap -> threshold -> largest contour -> centroid -> back-projected with depth (world xy).
    The contour is found on every ``stride``-th pixel (the centroid of a room-sized blob moves by
    under a pixel; the labelling is stride² cheaper), on every pixel when ``morph_px`` or
    ``min_area_px`` (both in pixels) is set. ``depth_at`` "median": the blob pixel nearest the
    centroid, at the blob's median depth; "centroid": the centroid pixel at its own depth (None
    when that depth is invalid)."""
    s = 1 if morph_px or min_area_px else max(1, int(stride))
    blob = heat_blob(heat[::s, ::s], threshold, morph_px, min_area_px)
    if blob is None:
        return None
    depth = obs.depth[::s, ::s][: blob.shape[0], : blob.shape[1]]
    if depth_at == "centroid":
        vs, us = np.nonzero(blob)
        u, v = int(round(us.mean())), int(round(vs.mean()))
        d = float(depth[v, u])
        if not (np.isfinite(d) and d > 0):
            return None
        u, v = u * s + (s - 1) / 2, v * s + (s - 1) / 2
    else:
        vs, us = np.nonzero(blob & (depth > 0))
        if len(us) == 0:
            return None
        cu, cv = us.mean(), vs.mean()
        nearest = int(np.argmin((us - cu) ** 2 + (vs - cv) ** 2))  # the centroid may lie outside the blob
        u, v = us[nearest] * s + (s - 1) / 2, vs[nearest] * s + (s - 1) / 2  # the strided cell centre
        d = float(np.median(depth[vs, us]))  # robust depth of the blob, not of one pixel
    K = obs.K
    p_cam = np.array([(u - K[0, 2]) / K[0, 0] * d, (v - K[1, 2]) / K[1, 1] * d, d, 1.0])
    p_world = obs.T_world_camera @ p_cam
    return float(p_world[0]), float(p_world[1])


@dataclass
class LocalRelevance:
    """FAST-EQA's local relevance step: approach relevant rooms seen from outside, look around
    inside them. ``observe`` runs on every frame (the initial spin included) and remembers where
    relevant rooms were seen; ``decide`` acts on the freshest such sighting."""

    heatmap: RoomHeatmap
    config: AgentConfig
    max_approaches: int = 4
    _turns_left: int = 0
    _inside: str | None = None
    _pending: list[tuple[str, tuple[float, float]]] = field(default_factory=list)
    _approaches: list[tuple[str, tuple[float, float]]] = field(default_factory=list)
    _spins: list[tuple[str, tuple[float, float]]] = field(default_factory=list)
    _sightings: list[tuple[str, tuple[float, float]]] = field(default_factory=list)
    ask_stop_next: bool = False
    """Set when a look-around ends without its turn: the next action asks the stop decider, as
    the turn would have (the policy clears it)."""

    def reset(self) -> None:
        self._turns_left, self._inside, self.ask_stop_next = 0, None, False
        for lst in (self._pending, self._approaches, self._spins, self._sightings):
            lst.clear()

    def sightings(self) -> list[tuple[float, float]]:
        """Where relevant rooms were seen from outside (back-projected centroids, world xy) and
        not yet looked around in: global exploration prefers the openings near them."""
        return [xy for room, xy in self._sightings if not self._spun_near(room, xy)]

    def _spun_near(self, room: str, xy: tuple[float, float]) -> bool:
        r = self.config.local_revisit_m
        return any(name == room and math.dist(p, xy) < r for name, p in self._spins)

    def observe(self, ctx: StepContext) -> None:
        """Note relevant rooms in this view: inside one, or seen from outside (a goal to approach)."""
        cfg = self.config
        self._inside = None
        for det in ctx.rooms_seen:
            if det.room not in ctx.parsed.rooms or det.confidence < cfg.min_room_confidence:
                continue
            with ctx.timed("perception"):  # the room_heatmap role is a model, not planning
                heat = np.asarray(self.heatmap.heatmap(ctx.obs, det.room), dtype=np.float32)
            ctx.calls["room_heatmap"] += 1
            ctx.images["room_heatmap"] += 1
            if cfg.heatmap_normalize:
                heat = normalized(heat)
            h, w = heat.shape
            lower_centre = heat[int(h * 0.6) :, int(w * 0.25) : int(w * 0.75)]
            if len(ctx.rooms_seen) == 1 or (
                cfg.heatmap_inside_rule
                and float((lower_centre >= cfg.heatmap_threshold).mean()) >= cfg.inside_fraction
            ):
                self._inside = det.room
                continue
            goal = room_goal(
                ctx.obs,
                heat,
                cfg.heatmap_threshold,
                morph_px=cfg.heatmap_morph_px,
                min_area_px=cfg.heatmap_min_area_px,
                depth_at=cfg.heatmap_depth,
            )
            if goal is not None and not self._spun_near(det.room, goal):
                self._pending.append((det.room, goal))
                self._sightings.append((det.room, goal))
        del self._pending[:-12]  # only recent sightings matter
        del self._sightings[:-32]

    def _turn(self, note: str, turn_rad: float) -> Action:
        """One in-room look-around turn; the stop decider is asked before it."""
        return Action(ActionKind.TURN, StepType.LOCAL_SPIN, turn_rad=turn_rad, ask_stop=True, note=note)

    def _look_turn(self, ctx: StepContext) -> float | None:
        """The next look-around turn: fixed ``local_turn_deg`` turns, or (``look_min_gain_m2`` >
        0) the turn toward the heading that would see the most unexplored floor, None when no
        heading would see that much."""
        cfg = self.config
        if cfg.look_min_gain_m2 <= 0:
            return math.radians(cfg.local_turn_deg)
        turn, gain = best_turn(ctx.mapper.maps, (ctx.pose.x, ctx.pose.y), ctx.pose.yaw_rad,
                               ctx.obs.hfov_rad, ctx.mapper.config.explored_max_depth_m)
        return turn if gain >= cfg.look_min_gain_m2 else None

    def decide(self, ctx: StepContext) -> Action | None:
        cfg = self.config
        here = (ctx.pose.x, ctx.pose.y)
        if self._turns_left > 0:
            turn = self._look_turn(ctx)
            if turn is not None:
                self._turns_left -= 1
                return self._turn(f"looking around, {self._turns_left} turns left", turn)
            self._turns_left = 0  # nothing unseen in view from here: the room is looked at
            self.ask_stop_next = True  # the stop decider still sees this view, as after a turn
        if self._inside is not None and not self._spun_near(self._inside, here):
            self._spins.append((self._inside, here))
            self._pending = [(r, g) for r, g in self._pending if r != self._inside]
            turn = self._look_turn(ctx)
            if turn is not None:
                self._turns_left = max(cfg.local_max_turns - 1, 0)
                # The stop decider sees the current view first, then the agent turns.
                return self._turn(f"inside the {self._inside}", turn)
            self.ask_stop_next = True  # seen all round already: no turn, but the stop question
        while self._pending:
            room, goal = self._pending.pop()
            if self._spun_near(room, goal) or math.dist(here, goal) < 1.0:
                continue
            if sum(r == room for r, _ in self._approaches) >= self.max_approaches:
                continue
            target = (
                here[0] + cfg.local_fraction * (goal[0] - here[0]),
                here[1] + cfg.local_fraction * (goal[1] - here[1]),
            )
            snapped = ctx.mapper.snap_to_reachable(target)
            path = None if snapped is None else ctx.mapper.plan(here, snapped)
            if path is None or path.length_m < 0.3:
                continue
            self._approaches.append((room, goal))
            return move_along(
                path,
                cfg.max_step_m,
                StepType.LOCAL,
                note=f"toward the {room} at ({goal[0]:.1f}, {goal[1]:.1f})",
            )
        return None
