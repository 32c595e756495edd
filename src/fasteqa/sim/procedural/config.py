"""Configuration of the procedural houses (layout, furnishing, navigation)."""

from __future__ import annotations

from dataclasses import dataclass, field, fields

from fasteqa.config import check_positive, check_range
from fasteqa.errors import ConfigError
from fasteqa.types import ROOM_TYPES

# Side-length range (metres) of each room type: both sides of the rectangle are drawn from it.
# For the hallway it is the corridor width; its length follows from the rooms along it.
DEFAULT_ROOM_SIZES_M: dict[str, tuple[float, float]] = {
    "hallway": (1.2, 1.8),
    "entryway": (2.0, 3.0),
    "living room": (5.0, 7.5),
    "dining room": (3.0, 4.5),
    "kitchen": (2.8, 4.5),
    "bedroom": (3.2, 5.0),
    "bathroom": (2.0, 3.0),
    "home office": (2.6, 4.0),
    "laundry room": (1.8, 3.0),
    "storage room": (1.6, 2.6),
    "gym": (3.2, 5.0),
    "garage": (3.4, 6.5),
}
_JAMB_M = 0.15  # wall kept on either side of a doorway, metres
GENERATOR_VERSIONS = (1, 2)
"""House generator versions (``HouseConfig.generator_version``); the last one is the default."""


@dataclass(frozen=True)
class HouseConfig:
    """How procedural houses are generated. Every house is deterministic given its seed."""

    min_rooms: int = 4
    """Fewest rooms in a house (the hallway counts as a room)."""
    max_rooms: int = 12
    """Most rooms in a house; the count is drawn uniformly from [min_rooms, max_rooms]."""
    room_types: tuple[str, ...] = ROOM_TYPES
    """Room types that may appear. Must include "hallway" (the corridor joining the rooms)."""
    room_size_ranges_m: dict[str, tuple[float, float]] = field(
        default_factory=lambda: dict(DEFAULT_ROOM_SIZES_M)
    )
    """Side-length range (min, max) in metres per room type; types left out keep the defaults."""
    wall_height_m: float = 2.7
    """Height of walls and ceiling above the floor, metres."""
    wall_thickness_m: float = 0.1
    """Thickness of every wall, metres (walls are centred on room boundaries)."""
    door_height_m: float = 2.05
    """Height of door openings; a lintel fills the wall above, metres."""
    door_width_range_m: tuple[float, float] = (0.8, 1.1)
    """Width range of doorways (kind "door"), metres."""
    opening_width_range_m: tuple[float, float] = (1.4, 3.0)
    """Width range of open-plan openings (kind "opening"), metres (capped by the shared wall)."""
    open_plan_prob: float = 0.6
    """Probability that two adjoining living/dining/kitchen rooms are joined by a wide opening."""
    agent_radius_m: float = 0.18
    """Radius of the agent's footprint: the navigation grid is eroded by it, metres."""
    nav_resolution_m: float = 0.05
    """Cell size of the navigation grid, metres."""
    max_chairs: int = 6
    """Most chairs around a dining table (the count is drawn from 0..max_chairs)."""
    door_clearance_m: float = 1.0
    """Depth of the box kept free of furniture in front of every doorway, metres."""
    generator_version: int = GENERATOR_VERSIONS[-1]
    """Which generator furnishes the houses (the floor plans are the same in every version).
    1: furniture only keeps the doorways of a room joined by a one-cell corridor (the houses of
    benchmark files without a ``generator`` key, and of the shipped learned-perception model);
    2: furniture also keeps every passage between them ``min_clear_width_m`` wide."""
    min_clear_width_m: float = 0.6
    """Narrowest gap furniture may leave along a passage between doorways (version 2), metres."""

    def __post_init__(self) -> None:
        for name in ("min_rooms", "max_rooms", "max_chairs", "generator_version"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool):
                raise ConfigError(f"house.{name} must be an int, got {value!r}")
        check_range("house.min_rooms", self.min_rooms, 3, 24)
        check_range("house.max_rooms", self.max_rooms, self.min_rooms, 24)
        check_range("house.max_chairs", self.max_chairs, 0, 12)
        if self.generator_version not in GENERATOR_VERSIONS:
            raise ConfigError(f"house.generator_version must be one of {GENERATOR_VERSIONS}, "
                              f"got {self.generator_version!r}")
        types = tuple(self.room_types)
        if not types:
            raise ConfigError(f"house.room_types must not be empty; valid: {', '.join(ROOM_TYPES)}")
        for t in types:
            if t not in ROOM_TYPES:
                raise ConfigError(
                    f"unknown room type {t!r} in house.room_types; valid: {', '.join(ROOM_TYPES)}"
                )
        if "hallway" not in types or len(set(types)) < 2:
            raise ConfigError(
                "house.room_types must include 'hallway' (it joins the rooms) and another type, "
                f"got {types!r}"
            )
        object.__setattr__(self, "room_types", types)
        check_positive("house.wall_height_m", self.wall_height_m)
        check_range("house.wall_thickness_m", self.wall_thickness_m, 0.02, 0.5)
        check_range("house.door_height_m", self.door_height_m, 1.6, self.wall_height_m)
        check_range("house.agent_radius_m", self.agent_radius_m, 0.05, 0.4)
        check_range("house.nav_resolution_m", self.nav_resolution_m, 0.01, 0.2)
        check_range("house.open_plan_prob", self.open_plan_prob, 0.0, 1.0)
        check_positive("house.door_clearance_m", self.door_clearance_m)
        dlo, dhi = _pair("house.door_width_range_m", self.door_width_range_m)
        olo, ohi = _pair("house.opening_width_range_m", self.opening_width_range_m)
        if dlo > dhi or olo > ohi:
            raise ConfigError("house door/opening width ranges must have min <= max, got "
                              f"{self.door_width_range_m!r} / {self.opening_width_range_m!r}")
        passable = 2 * (self.agent_radius_m + self.nav_resolution_m) + 0.1
        if dlo < passable:
            raise ConfigError(
                f"house.door_width_range_m min {dlo!r} m is too narrow for an agent of radius "
                f"{self.agent_radius_m} m (need >= {passable:.2f} m)"
            )
        if dhi > 1.6:
            raise ConfigError(f"house.door_width_range_m max must be <= 1.6 m, got {dhi!r}")
        check_range("house.min_clear_width_m", self.min_clear_width_m, 2 * self.agent_radius_m, dlo)
        object.__setattr__(self, "door_width_range_m", (dlo, dhi))
        object.__setattr__(self, "opening_width_range_m", (olo, ohi))
        sizes = dict(DEFAULT_ROOM_SIZES_M)
        for t, rng in dict(self.room_size_ranges_m).items():
            if t not in ROOM_TYPES:
                raise ConfigError(
                    f"unknown room type {t!r} in house.room_size_ranges_m; valid: {', '.join(ROOM_TYPES)}"
                )
            lo, hi = _pair(f"house.room_size_ranges_m[{t!r}]", rng)
            if lo > hi:
                raise ConfigError(f"house.room_size_ranges_m[{t!r}] must have min <= max, got {rng!r}")
            sizes[t] = (lo, hi)
        need = dlo + self.wall_thickness_m + 2 * _JAMB_M  # a door plus a bit of wall either side
        for t, (lo, _) in sizes.items():
            if lo < need - 1e-9:
                raise ConfigError(
                    f"house.room_size_ranges_m[{t!r}] min {lo!r} m is too small for a door of {dlo} m "
                    f"(need >= {need:.2f} m)"
                )
        object.__setattr__(self, "room_size_ranges_m", sizes)

    def __hash__(self) -> int:  # the dict field would make the generated hash fail
        return hash(tuple((f.name, _freeze(getattr(self, f.name))) for f in fields(self)))

    def size_range(self, room_type: str) -> tuple[float, float]:
        """Side-length range (min, max) of a room type in metres."""
        return self.room_size_ranges_m[room_type]


def _pair(name: str, value: object) -> tuple[float, float]:
    """A (min, max) pair of positive floats, or ConfigError naming the value."""
    try:
        lo, hi = (float(v) for v in value)  # type: ignore[union-attr]
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{name} must be a (min, max) pair of numbers, got {value!r}") from e
    if not (lo > 0 and hi > 0):
        raise ConfigError(f"{name} must be positive sizes, got {value!r}")
    return lo, hi


def _freeze(value: object) -> object:
    return tuple(sorted(value.items())) if isinstance(value, dict) else value
