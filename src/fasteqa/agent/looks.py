"""Extra views a policy asks for on a step, besides the step's own (``Policy.looks``).

Some methods see more than one view per step: 3D-Mem looks ahead and 60° to either side (seven
views spanning ±120° on its first step) and renders one glimpse toward each new frontier. The
agent loop takes them for the policy: it turns in place to each heading, observes, fuses the
views marked ``integrate`` into the map, and turns back to the step's own heading, so that the
move the policy then decides starts from where the step began. Turning costs no step; the views
are counted in the episode's ``views`` (integrated) and ``glimpses`` (images only).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass

from fasteqa.mapping import Mapper
from fasteqa.sim.base import Simulator
from fasteqa.types import Observation

MAX_LOOK_ROUNDS = 4
"""How many times per step the loop asks a policy for more views before it is an error."""


@dataclass(frozen=True)
class Look:
    """One extra view: the heading to take it at, and whether it goes into the map."""

    yaw_rad: float
    """Heading relative to the step's own view, radians (positive = counter-clockwise)."""
    integrate: bool = True
    """Fuse its depth into the map (False: the image only, e.g. a frontier glimpse)."""


def take_looks(
    sim: Simulator,
    mapper: Mapper,
    looks: Sequence[Look],
    timer: Callable[[str], AbstractContextManager],
) -> list[Observation]:
    """Turn to each look in order, observe (and integrate it when asked), then turn back to the
    starting heading and refresh the 2D maps; the views in the order of ``looks``."""
    views: list[Observation] = []
    at = 0.0  # the current heading relative to the start
    for look in looks:
        with timer("render"):
            obs = sim.turn(_wrap(look.yaw_rad - at))
        at = look.yaw_rad
        if look.integrate:
            with timer("mapping"):
                mapper.integrate(obs.depth, obs.K, obs.T_world_camera)
        views.append(obs)
    if looks:
        with timer("render"):
            sim.turn(_wrap(-at))
    if any(look.integrate for look in looks):
        with timer("mapping"):
            mapper.update((sim.pose.x, sim.pose.y))
    return views


def _wrap(angle_rad: float) -> float:
    """The angle in [-pi, pi)."""
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi
