"""Exploration policies and the strategies injected into them.

``FastEQAPolicy`` combines a global strategy (where to go when nothing relevant is in view:
doorways first, or plain frontiers) with an optional local relevance step (walk toward a
relevant room seen from outside; look around inside it). The baselines are other policies with
the same interface: ``RandomPolicy`` (random reachable waypoints) and ``BlindPolicy`` (never
moves). Policies decide; the agent loop executes.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from scipy import ndimage

from fasteqa.agent.config import AgentConfig
from fasteqa.mapping import Frontier, Mapper, Path
from fasteqa.perception.base import RoomDetection, RoomHeatmap
from fasteqa.types import Observation, ParsedQuestion, Pose, Question


@dataclass(frozen=True)
class Action:
    """What to do next. kind: "move" (along legs_xy), "turn" (by turn_rad) or "done".

    A move follows ``legs_xy`` ((N, 2) world metres, the planned path cut to at most one step's
    length) leg by leg; ``goal_xy`` is where it ends."""

    kind: str
    step_type: str
    goal_xy: tuple[float, float] | None = None
    legs_xy: np.ndarray | None = None
    turn_rad: float = 0.0
    ask_stop: bool = False
    note: str = ""
    frontier_xy: tuple[float, float] | None = None  # the doorway/frontier a global move heads for


@dataclass
class StepContext:
    """What a policy sees at one step."""

    step: int
    obs: Observation
    pose: Pose
    mapper: Mapper
    parsed: ParsedQuestion
    rooms_seen: Sequence[RoomDetection]


def move_along(path: Path, max_step_m: float, step_type: str, **kwargs) -> Action:
    """A move along ``path`` for at most ``max_step_m`` metres (several straight legs)."""
    legs = cut_path(path.waypoints_xy, max_step_m)
    return Action("move", step_type, (float(legs[-1, 0]), float(legs[-1, 1])), legs_xy=legs, **kwargs)


def cut_path(waypoints_xy: np.ndarray, max_length_m: float) -> np.ndarray:
    """The waypoints after the start, up to ``max_length_m`` of path length ((M, 2), M >= 1)."""
    p = np.asarray(waypoints_xy, dtype=np.float64)
    out, left = [], max_length_m
    for a, b in zip(p[:-1], p[1:], strict=True):
        seg = float(np.hypot(*(b - a)))
        if seg >= left:
            out.append(a + (b - a) * (left / seg) if seg > 0 else b)
            break
        out.append(b)
        left -= seg
    return np.array(out if out else [p[-1]], dtype=np.float64)


# ----------------------------------------------------------------------------- global strategies


class FrontierStrategy(Protocol):
    """Where global exploration heads next."""

    name: str

    def candidates(self, mapper: Mapper) -> list[Frontier]:
        """Goals best first (empty when the house is explored)."""
        ...


def leads_somewhere(
    mapper: Mapper, frontier: Frontier, radius_m: float = 1.5, min_unexplored: float = 0.15
) -> bool:
    """Whether a goal still borders unexplored space: at least ``min_unexplored`` of the square of
    half-side ``radius_m`` around it is unexplored. Doorway clusters found in rooms that have been
    seen all round (furniture gaps, corridor pieces) fail this and are skipped."""
    maps = mapper.maps
    i, j = mapper.to_cell(frontier.center_xy)
    r = max(1, int(round(radius_m / maps.voxel_size_m)))
    patch = maps.explored[max(0, i - r) : i + r + 1, max(0, j - r) : j + r + 1]
    return patch.size > 0 and float(1.0 - patch.mean()) >= min_unexplored


class DoorwayFrontiers:
    """FAST-EQA's global relevance: narrow openings first, frontiers when none is left."""

    name = "doorways"

    def candidates(self, mapper: Mapper) -> list[Frontier]:
        return [f for f in mapper.doorways() if leads_somewhere(mapper, f)] + mapper.frontiers()


class PlainFrontiers:
    """Frontier-based exploration (the FBE baseline and the "without doorways" ablation)."""

    name = "frontiers"

    def candidates(self, mapper: Mapper) -> list[Frontier]:
        return mapper.frontiers()


def global_step(mapper: Mapper, strategy: FrontierStrategy, pose: Pose, max_step_m: float) -> Action:
    """Move along the path to the best reachable candidate; "done" when none is left."""
    for frontier in strategy.candidates(mapper):
        if math.dist(frontier.center_xy, (pose.x, pose.y)) < 0.5:
            mapper.mark_visited(frontier.center_xy)
            continue
        path = mapper.plan((pose.x, pose.y), frontier.center_xy)
        if path is None:
            mapper.mark_visited(frontier.center_xy)
            continue
        return move_along(
            path,
            max_step_m,
            "global" if frontier.kind == "doorway" else "frontier",
            note=f"{frontier.kind} at ({frontier.center_xy[0]:.1f}, {frontier.center_xy[1]:.1f})",
            frontier_xy=frontier.center_xy,
        )
    return Action("done", "explored", note="no reachable doorway or frontier left")


def unseen_space_step(mapper: Mapper, pose: Pose, max_step_m: float, min_cells: int = 4) -> Action | None:
    """Fallback when no doorway or frontier is left: walk to the nearest sizeable patch of reachable
    floor that borders space never observed at all (neither free nor occupied), or that was seen
    from afar but never "explored". The explored rule marks whole columns, so occluded floor can
    count as explored while still unknown; this keeps the leftover budget looking at new space."""
    maps = mapper.maps
    unknown = ~(maps.free | maps.occupied)
    borders = ndimage.binary_dilation(unknown, structure=np.ones((3, 3), bool)) & maps.reachable
    targets = (borders | (maps.free & ~maps.explored)) & maps.reachable
    here = np.array(mapper.to_cell((pose.x, pose.y)))
    targets[max(0, here[0] - 5) : here[0] + 6, max(0, here[1] - 5) : here[1] + 6] = (
        False  # not where we stand
    )
    labels, n = ndimage.label(targets, structure=np.ones((3, 3), bool))
    if n == 0:
        return None
    sizes = np.bincount(labels.ravel())
    best, best_d = None, math.inf
    for k in np.nonzero(sizes[1:] >= min_cells)[0] + 1:
        cells = np.argwhere(labels == k)
        cell = cells[int(np.argmin(np.abs(cells - here).sum(axis=1)))]
        d = float(np.abs(cell - here).sum())
        if d < best_d and not mapper.is_visited(mapper.to_world((int(cell[0]), int(cell[1])))):
            best, best_d = cell, d
    if best is None:
        return detached_floor_step(mapper, pose, max_step_m)
    goal = mapper.to_world((int(best[0]), int(best[1])))
    path = mapper.plan((pose.x, pose.y), goal)
    if path is None or path.length_m < 0.3:
        mapper.mark_visited(goal)
        return None
    return move_along(
        path, max_step_m, "frontier", note=f"unseen space at ({goal[0]:.1f}, {goal[1]:.1f})", frontier_xy=goal
    )


def detached_floor_step(mapper: Mapper, pose: Pose, max_step_m: float, min_cells: int = 20) -> Action | None:
    """Last resort: free floor seen elsewhere but cut off from the agent's island in the map (a
    gap the map closed, e.g. beside furniture in a corridor). Try a straight move toward its
    nearest cell; the simulator checks collisions, and a blocked try marks the goal visited."""
    maps = mapper.maps
    labels, n = ndimage.label(maps.free & ~maps.reachable, structure=np.ones((3, 3), bool))
    if n == 0:
        return None
    here = np.array(mapper.to_cell((pose.x, pose.y)))
    sizes = np.bincount(labels.ravel())
    best, best_d = None, math.inf
    for k in np.nonzero(sizes[1:] >= min_cells)[0] + 1:
        cells = np.argwhere(labels == k)
        cell = cells[int(np.argmin(((cells - here) ** 2).sum(axis=1)))]
        xy = mapper.to_world((int(cell[0]), int(cell[1])))
        d = math.dist(xy, (pose.x, pose.y))
        if d < best_d and not mapper.is_visited(xy):
            best, best_d = xy, d
    if best is None:
        return None
    f = min(1.0, max_step_m / max(best_d, 1e-9))
    end = (pose.x + f * (best[0] - pose.x), pose.y + f * (best[1] - pose.y))
    return Action(
        "move",
        "frontier",
        end,
        legs_xy=np.array([end]),
        frontier_xy=best,
        note=f"detached floor at ({best[0]:.1f}, {best[1]:.1f})",
    )


# ----------------------------------------------------------------------------- local relevance


def room_goal(obs: Observation, heat: np.ndarray, threshold: float) -> tuple[float, float] | None:
    """Heatmap -> threshold -> largest contour -> centroid -> back-projected with depth (world xy)."""
    mask = heat >= threshold
    labels, n = ndimage.label(mask)
    if n == 0:
        return None
    sizes = np.bincount(labels.ravel())[1:]
    blob = labels == (int(np.argmax(sizes)) + 1)
    vs, us = np.nonzero(blob & (obs.depth > 0))
    if len(us) == 0:
        return None
    cu, cv = us.mean(), vs.mean()
    nearest = int(np.argmin((us - cu) ** 2 + (vs - cv) ** 2))  # the centroid may lie outside the blob
    u, v = int(us[nearest]), int(vs[nearest])
    d = float(np.median(obs.depth[vs, us]))  # robust depth of the blob, not of one pixel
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

    def reset(self) -> None:
        self._turns_left, self._inside = 0, None
        for lst in (self._pending, self._approaches, self._spins):
            lst.clear()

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
            heat = np.asarray(self.heatmap.heatmap(ctx.obs, det.room), dtype=np.float32)
            h, w = heat.shape
            lower_centre = heat[int(h * 0.6) :, int(w * 0.25) : int(w * 0.75)]
            if (
                len(ctx.rooms_seen) == 1
                or float((lower_centre >= cfg.heatmap_threshold).mean()) >= cfg.inside_fraction
            ):
                self._inside = det.room
                continue
            goal = room_goal(ctx.obs, heat, cfg.heatmap_threshold)
            if goal is not None and not self._spun_near(det.room, goal):
                self._pending.append((det.room, goal))
        del self._pending[:-12]  # only recent sightings matter

    def decide(self, ctx: StepContext) -> Action | None:
        cfg = self.config
        here = (ctx.pose.x, ctx.pose.y)
        if self._turns_left > 0:
            self._turns_left -= 1
            return Action(
                "turn",
                "local-spin",
                turn_rad=math.radians(cfg.local_turn_deg),
                ask_stop=True,
                note=f"looking around, {self._turns_left} turns left",
            )
        if self._inside is not None and not self._spun_near(self._inside, here):
            self._spins.append((self._inside, here))
            self._pending = [(r, g) for r, g in self._pending if r != self._inside]
            self._turns_left = max(cfg.local_max_turns - 1, 0)
            # The stop decider sees the current view first, then the agent turns.
            return Action(
                "turn",
                "local-spin",
                turn_rad=math.radians(cfg.local_turn_deg),
                ask_stop=True,
                note=f"inside the {self._inside}",
            )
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
                "local",
                note=f"toward the {room} at ({goal[0]:.1f}, {goal[1]:.1f})",
            )
        return None


# ----------------------------------------------------------------------------- policies


class Policy(Protocol):
    name: str
    explores: bool

    def reset(self, question: Question, seed: int) -> None:
        """Forget everything from the previous episode."""
        ...

    def observe(self, ctx: StepContext) -> None:
        """See every frame, the initial spin included (before ``decide`` on exploration steps)."""
        ...

    def decide(self, ctx: StepContext) -> Action: ...


@dataclass
class FastEQAPolicy:
    """Local relevance when a relevant room is in view, else global exploration."""

    strategy: FrontierStrategy
    local: LocalRelevance | None
    config: AgentConfig
    name: str = "fast-eqa"
    explores: bool = True
    _turns_left: int = 0
    _look_spots: list[tuple[float, float]] = field(default_factory=list)

    def reset(self, question: Question, seed: int) -> None:
        self._turns_left = 0
        self._look_spots.clear()
        if self.local is not None:
            self.local.reset()

    def observe(self, ctx: StepContext) -> None:
        if self.local is not None:
            self.local.observe(ctx)

    def decide(self, ctx: StepContext) -> Action:
        if self.local is not None:
            action = self.local.decide(ctx)
            if action is not None:
                return action
        action = global_step(ctx.mapper, self.strategy, ctx.pose, self.config.max_step_m)
        if action.kind != "done":
            self._turns_left = 0
            return action
        # Nothing left in the map: look all round here first (new openings may come into view),
        # then walk to space never seen; only then is the house explored.
        here = (ctx.pose.x, ctx.pose.y)
        if self._turns_left == 0 and not any(math.dist(p, here) < 1.0 for p in self._look_spots):
            self._look_spots.append(here)
            self._turns_left = 3
        if self._turns_left > 0:
            self._turns_left -= 1
            return Action(
                "turn", "look-around", turn_rad=math.pi / 2, note="no goal in the map; looking around"
            )
        return unseen_space_step(ctx.mapper, ctx.pose, self.config.max_step_m) or action


@dataclass
class RandomPolicy:
    """Random reachable waypoints (baseline)."""

    config: AgentConfig
    name: str = "random"
    explores: bool = True
    rng: np.random.Generator = field(default_factory=np.random.default_rng)

    def reset(self, question: Question, seed: int) -> None:
        # Per-episode stream: the same seed and question give the same waypoints in any order.
        self.rng = np.random.default_rng([seed, zlib.crc32(question.question_id.encode())])

    def observe(self, ctx: StepContext) -> None:
        pass

    def decide(self, ctx: StepContext) -> Action:
        maps = ctx.mapper.maps
        cells = np.argwhere(maps.reachable)
        if len(cells) == 0:
            return Action("turn", "random", turn_rad=math.pi / 2)
        for _ in range(5):
            i, j = cells[int(self.rng.integers(len(cells)))]
            path = ctx.mapper.plan((ctx.pose.x, ctx.pose.y), ctx.mapper.to_world((int(i), int(j))))
            if path is not None and path.length_m > 0.3:
                return move_along(path, self.config.max_step_m, "random")
        return Action("turn", "random", turn_rad=math.pi / 2)


@dataclass
class BlindPolicy:
    """Answers without exploring (baseline: measures what the question alone gives away)."""

    name: str = "blind"
    explores: bool = False

    def reset(self, question: Question, seed: int) -> None:
        pass

    def observe(self, ctx: StepContext) -> None:
        pass

    def decide(self, ctx: StepContext) -> Action:
        return Action("done", "blind")
