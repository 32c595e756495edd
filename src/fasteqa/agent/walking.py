"""Executing a planned move: walk its legs through the simulator's collision checks, sliding
along what blocks a leg, and note where each move ended."""

from __future__ import annotations

import math

import numpy as np

from fasteqa.sim.base import Simulator


class TracedMoves:
    """A simulator's moves, with where each one ended (``points``, the start first)."""

    def __init__(self, sim: Simulator):
        self.sim = sim
        self.points = [(sim.pose.x, sim.pose.y)]

    @property
    def pose(self):
        return self.sim.pose

    def move_to(self, x: float, y: float, max_step_m: float):
        res = self.sim.move_to(x, y, max_step_m=max_step_m)
        self.points.append((self.sim.pose.x, self.sim.pose.y))
        return res


def follow(
    sim: Simulator, legs_xy: np.ndarray, max_step_m: float, slide: bool = False
) -> tuple[float, bool, tuple[float, float] | None]:
    """Walk the legs of a planned move in straight lines; stop at the first collision (with
    ``slide``, a blocked leg first tries its x and y components, sliding along the obstacle).
    Returns the distance walked, whether the move was blocked with little progress, and where
    it bumped (0.3 m ahead of where it stopped, toward the leg's end; None when not blocked)."""
    moved = 0.0
    for x, y in legs_xy:
        res = sim.move_to(float(x), float(y), max_step_m=max(max_step_m - moved, 0.0))
        moved += res.distance_m
        blocked = res.collided
        if blocked and slide:
            slid, blocked = _slide(sim, float(x), float(y), max(max_step_m - moved, 0.0))
            moved += slid
        if blocked:
            q = sim.pose
            d = math.hypot(x - q.x, y - q.y)
            bump = None if d < 1e-6 else (q.x + 0.3 * (x - q.x) / d, q.y + 0.3 * (y - q.y) / d)
            return moved, moved < 0.1, bump
    return moved, False, None


def _slide(sim: Simulator, x: float, y: float, left_m: float) -> tuple[float, bool]:
    """After a collision: move along the larger, then the smaller axis component of what is
    left of the leg to (x, y). Returns (distance moved, still short of (x, y))."""
    p = sim.pose
    x_first = abs(x - p.x) >= abs(y - p.y)
    moved = 0.0
    for along_x in (x_first, not x_first):
        q = sim.pose
        tx, ty = (x, q.y) if along_x else (q.x, y)
        if math.hypot(tx - q.x, ty - q.y) < 0.05 or left_m - moved <= 0:
            continue
        moved += sim.move_to(tx, ty, max_step_m=left_m - moved).distance_m
    if moved < 0.1 and left_m > 0.5:
        # Wedged (a door jamb at the corner): step 0.25 m aside, 45° then 90° off the leg, and
        # try the leg once more from there.
        q = sim.pose
        heading = math.atan2(y - q.y, x - q.x)
        for off in (math.pi / 4, -math.pi / 4, math.pi / 2, -math.pi / 2):
            a = heading + off
            res = sim.move_to(q.x + 0.25 * math.cos(a), q.y + 0.25 * math.sin(a), max_step_m=0.25)
            if res.distance_m >= 0.15:
                moved += res.distance_m
                moved += sim.move_to(x, y, max_step_m=max(left_m - moved, 0.0)).distance_m
                break
    q = sim.pose
    return moved, math.hypot(x - q.x, y - q.y) > 0.15
