"""Configuration dataclasses. Each field has a docstring; values are checked in ``__post_init__``.

Sub-configs live next to the code they configure and are collected here; the top-level
``FastEQAConfig`` and its named presets are defined at the bottom of this module.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from fasteqa.errors import ConfigError
from fasteqa.registry import family, load_target


def check_positive(name: str, value: float) -> None:
    """Raise ConfigError unless value > 0."""
    if not value > 0:
        raise ConfigError(f"{name} must be > 0, got {value!r}")


def check_range(name: str, value: float, lo: float, hi: float) -> None:
    """Raise ConfigError unless lo <= value <= hi."""
    if not lo <= value <= hi:
        raise ConfigError(f"{name} must be in [{lo}, {hi}], got {value!r}")


def check_count(name: str, value: object, minimum: int = 1) -> None:
    """Raise ConfigError unless value is an int (not a bool) of at least ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigError(f"{name} must be an int >= {minimum}, got {value!r}")


def check_bool(name: str, value: object) -> None:
    """Raise ConfigError unless value is true or false."""
    if not isinstance(value, bool):
        raise ConfigError(f"{name} must be true or false, got {value!r}")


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


# ----------------------------------------------------------------------------- the whole system
# Sub-configs live next to the code they configure. They are referenced lazily here so that
# importing ``fasteqa.config`` (for the check helpers above) never imports the sub-packages.

def _lazy_default(module: str, name: str):
    def make():
        return getattr(importlib.import_module(module), name)()

    return field(default_factory=make)


ABSENT_MEANS: dict[str, Any] = {
    "mapping.lintel_min_solid": 0.2,
    "perception.openai.readable_decisions": False,
    "house.generator_version": 1,
    "agent.explore_eqa.values": "projection",
    "agent.explore_eqa.view_roles": ["room_classifier", "target_relevance", "question_relevance"],
}
"""Config fields whose absence from a saved config (a run started before the field existed) means
another value than today's default: what the code did then. ``mapping.lintel_min_solid`` was
0.2, hard-coded, before it became a field with the default 0.1; before
``perception.openai.readable_decisions`` an unreadable stop reply meant "continue" and an
unreadable answer was empty; houses were furnished by generator version 1 before
``house.generator_version`` existed; the explore-eqa baseline projected p(yes) onto the cells each
view sees (``agent.explore_eqa.values`` ``projection``) before it had prompt points, and the loop
ran all three per-view roles for it before ``agent.explore_eqa.view_roles`` existed."""


@dataclass(frozen=True)
class FastEQAConfig:
    """Everything that determines an episode: world, mapping, memory, agent, perception."""

    policy: str = "fast-eqa"
    """Exploration policy, a name of ``fasteqa.agent.registry.POLICIES`` (fast-eqa, fbe, random,
    blind, ...)."""
    seed: int = 0
    """Seed of every random choice the agent makes (random policy, tie breaks); trial t of a
    question runs with seed + t."""
    trial_start_jitter_m: float = 0.25
    """Trials after the first start at a navigable point drawn within this distance of the
    question's start (from the trial's seed), so that trials are samples; trial 0 starts exactly
    there. 0: the same start position for every trial."""
    trial_start_jitter_deg: float = 30.0
    """... and facing up to this many degrees off the start's heading (0: the same heading)."""
    camera: CameraConfig = field(default_factory=CameraConfig)
    """The agent's RGB-D camera."""
    house: Any = _lazy_default("fasteqa.sim.procedural.config", "HouseConfig")
    """Procedural house generation (used for procedural:SEED scenes)."""
    mapping: Any = _lazy_default("fasteqa.mapping.config", "MappingConfig")
    """TSDF mapping, doorway and frontier detection, path planning."""
    agent: Any = _lazy_default("fasteqa.agent.config", "AgentConfig")
    """The exploration loop, local relevance steps and the bounded memory."""
    perception: Any = _lazy_default("fasteqa.perception.config", "PerceptionConfig")
    """Which backend serves each perception role, and the backends' settings."""

    def __post_init__(self) -> None:
        family("policy").get(self.policy)  # ConfigError listing the registered policies
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ConfigError(f"seed must be an integer, got {self.seed!r}")
        check_range("trial_start_jitter_m", self.trial_start_jitter_m, 0.0, 5.0)
        check_range("trial_start_jitter_deg", self.trial_start_jitter_deg, 0.0, 180.0)

    @property
    def oracle_roles(self) -> tuple[str, ...]:
        """The roles a run of this config serves from the simulator's ground truth
        (``perception.oracle_roles``), less the per-view roles when its policy senses no view
        (blind: they are never called), plus the on-demand roles its policy calls (``calls``:
        chooser, detector) where an oracle serves them. A policy registered with ``roles`` (a
        function of the config) lists exactly the sensing and on-demand roles it names."""
        spec = family("policy").get(self.policy)
        named = set(load_target(spec.roles)(self)) if getattr(spec, "roles", None) is not None else None
        return self.perception.oracle_roles_of_policy(
            named, getattr(spec, "calls", ()), getattr(spec, "senses_views", True)
        )

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able nested dict (the resolved config saved with every run)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> FastEQAConfig:
        """Inverse of ``to_dict``; missing keys take defaults, unknown keys are an error."""
        return _from_dict(cls, data, cls(), "")

    def with_overrides(self, overrides: Mapping[str, Any]) -> FastEQAConfig:
        """A copy with dotted keys replaced, e.g. ``{"agent.memory.k": 5, "policy": "fbe"}``."""
        data = self.to_dict()
        for key, value in overrides.items():
            node = data
            parts = key.split(".")
            for p in parts[:-1]:
                if not isinstance(node.get(p), dict):
                    raise ConfigError(f"unknown config key {key!r}")
                node = node[p]
            if parts[-1] not in node:
                valid = ", ".join(sorted(node))
                raise ConfigError(f"unknown config key {key!r}; valid at this level: {valid}")
            node[parts[-1]] = value
        return FastEQAConfig.from_dict(data)


def _hints(cls: type) -> dict[str, Any]:
    try:
        return typing.get_type_hints(cls)
    except Exception:  # noqa: BLE001 - an annotation that cannot be resolved is not checked
        return {}


def _type_name(hint: Any) -> str:
    if hint is type(None):
        return "null"
    if isinstance(hint, type):
        return {"int": "an integer", "float": "a number", "str": "a string", "bool": "true or false"}.get(
            hint.__name__, hint.__name__
        )
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in typing.get_args(hint))
    if origin is tuple:
        return "a list"
    return str(hint)


def _matches(value: Any, hint: Any) -> bool:
    """Whether a JSON value fits a field annotation (unknown annotations are accepted)."""
    if hint is Any or hint is object:
        return True
    if hint is type(None):
        return value is None
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        return any(_matches(value, a) for a in typing.get_args(hint))
    if origin is typing.Literal:
        return value in typing.get_args(hint)
    if origin is tuple or hint is tuple:
        if not isinstance(value, (list, tuple)):
            return False
        args = typing.get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            return all(_matches(v, args[0]) for v in value)
        if args:
            return len(args) == len(value) and all(_matches(v, a) for v, a in zip(value, args, strict=True))
        return True
    if hint is bool:
        return isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if hint is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if hint is str:
        return isinstance(value, str)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return isinstance(value, (hint, Mapping))
    return True


def _non_finite(value: Any) -> bool:
    if isinstance(value, float):
        return not math.isfinite(value)
    if isinstance(value, Mapping):
        return any(_non_finite(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return any(_non_finite(v) for v in value)
    return False


def _field_default(f: dataclasses.Field, default: Any) -> Any:
    """The value of field ``f`` in ``default``, or the field's own default when there is no
    default instance (a settings class without usable defaults)."""
    if default is not None:
        return getattr(default, f.name)
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        try:
            return f.default_factory()
        except Exception:  # noqa: BLE001 - a factory that needs more: no default to compare
            return None
    return None


def build_checked(cls: type, data: Mapping[str, Any], prefix: str = "") -> Any:
    """``cls(**data)`` with every value checked against the field types first (ConfigError
    naming the key: ``prefix`` + field name), sub-sections built the same way."""
    return _from_dict(cls, data, None, prefix)


def _from_dict(cls: type, data: Mapping[str, Any], default: Any, prefix: str) -> Any:
    if not isinstance(data, Mapping):
        raise ConfigError(f"config section {prefix or '<root>'!r} must be a mapping, got {data!r}")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f"unknown config key {prefix + unknown[0]!r}; valid: {', '.join(sorted(names))}")
    hints = _hints(cls)
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in data:
            continue
        value, sub_default = data[f.name], _field_default(f, default)
        key = prefix + f.name
        if not (dataclasses.is_dataclass(sub_default) and isinstance(value, Mapping)) and _non_finite(value):
            raise ConfigError(f"{key} must be a finite number, got {value!r}")
        if dataclasses.is_dataclass(sub_default):
            if isinstance(value, Mapping):
                value = _from_dict(type(sub_default), value, sub_default, key + ".")
            elif not isinstance(value, type(sub_default)):
                raise ConfigError(
                    f"{key} is a config section and cannot be replaced by {value!r}; set its keys "
                    f"instead (e.g. {key}.{dataclasses.fields(sub_default)[0].name}=...)"
                )
        else:
            hint = hints.get(f.name, Any)
            if not _matches(value, hint):
                raise ConfigError(f"{key} must be {_type_name(hint)}, got {value!r}")
            if isinstance(sub_default, tuple) and isinstance(value, list):
                value = tuple(value)
        kwargs[f.name] = value
    try:
        return cls(**kwargs)
    except TypeError as e:
        raise ConfigError(f"invalid config section {prefix or '<root>'!r}: {e}") from e
