"""Configuration dataclasses. Each field has a docstring; values are checked in ``__post_init__``.

Sub-configs live next to the code they configure and are collected here; the top-level
``FastEQAConfig`` and its named presets are defined at the bottom of this module.
"""

from __future__ import annotations

from dataclasses import dataclass

from fasteqa.errors import ConfigError


def check_positive(name: str, value: float) -> None:
    """Raise ConfigError unless value > 0."""
    if not value > 0:
        raise ConfigError(f"{name} must be > 0, got {value!r}")


def check_range(name: str, value: float, lo: float, hi: float) -> None:
    """Raise ConfigError unless lo <= value <= hi."""
    if not lo <= value <= hi:
        raise ConfigError(f"{name} must be in [{lo}, {hi}], got {value!r}")


def check_choice(name: str, value: str, choices: tuple[str, ...] | list[str]) -> None:
    """Raise ConfigError naming the valid choices unless value is one of them."""
    if value not in choices:
        raise ConfigError(f"unknown {name} {value!r}; valid: {', '.join(choices)}")


@dataclass(frozen=True)
class CameraConfig:
    """The agent's RGB-D camera (defaults as in Explore-EQA / FAST-EQA)."""

    width: int = 640
    """Image width in pixels."""
    height: int = 480
    """Image height in pixels."""
    hfov_deg: float = 120.0
    """Horizontal field of view in degrees."""
    height_m: float = 1.5
    """Camera height above the floor in metres."""
    tilt_deg: float = -30.0
    """Camera pitch in degrees; negative looks down."""
    max_depth_m: float = 10.0
    """Depth beyond this is reported as 0 (no hit)."""

    def __post_init__(self) -> None:
        check_positive("camera.width", self.width)
        check_positive("camera.height", self.height)
        if not 0 < self.hfov_deg < 180:
            raise ConfigError(f"camera.hfov_deg must be in (0, 180), got {self.hfov_deg!r}")
        check_positive("camera.height_m", self.height_m)
        check_range("camera.tilt_deg", self.tilt_deg, -90.0, 90.0)
        check_positive("camera.max_depth_m", self.max_depth_m)

    @property
    def intrinsics(self):
        from fasteqa.types import Intrinsics

        return Intrinsics.from_hfov(self.width, self.height, self.hfov_deg)
