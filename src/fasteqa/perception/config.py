"""Perception configuration: which backend serves each role, and the backends' settings.

The ``openai`` and ``hf`` sub-configs are defined next to their backends
(``openai_api.OpenAIConfig``, ``hf.HFConfig``) and imported lazily by name here, so that building a
``PerceptionConfig`` never imports a model library.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from fasteqa.config import check_choice, check_positive, check_range
from fasteqa.errors import ConfigError
from fasteqa.perception.base import DEFAULT_ROOM_VOCABULARY, ROLES

# Backends and the roles each can serve (the factory checks every role's choice against this).
BACKEND_ROLES: dict[str, tuple[str, ...]] = {
    "semantic": ROLES,
    "lexical": ("parser", "judge"),
    "openai": ("parser", "room_classifier", "question_relevance", "reasoner", "judge"),
    "hf": ("parser", "room_classifier", "target_relevance", "question_relevance", "room_heatmap", "reasoner"),
}
# Where the model backends' config classes live (imported only when needed).
_SUB_CONFIGS = {
    "openai": ("fasteqa.perception.openai_api", "OpenAIConfig"),
    "hf": ("fasteqa.perception.hf", "HFConfig"),
}


def _sub_config_class(name: str) -> type | None:
    module, cls = _SUB_CONFIGS[name]
    try:
        return getattr(importlib.import_module(module), cls)
    except ModuleNotFoundError as e:
        if e.name == module:  # the backend module itself is absent from this installation
            return None
        raise


def _lazy(name: str):
    def make():
        cls = _sub_config_class(name)
        if cls is None:
            return None
        try:
            return cls()
        except ConfigError:  # no usable defaults (hf needs a model name): set it when used
            return None

    return field(default_factory=make)


@dataclass(frozen=True)
class SemanticConfig:
    """The built-in ``semantic`` backend (reads the simulator's instance and room label images).

    Pixel shares are fractions of the whole image, so they do not depend on the image size (memory
    keeps downsampled observations)."""

    min_room_fraction: float = 0.05
    """Room classifier: a room counts as visible when it covers at least this share of the view."""
    object_saturation_fraction: float = 0.01
    """Target relevance: f0 in 1 - exp(-f / f0), f = share of the view covered by matching objects
    (0.2 % of the view gives 0.18, 1 % gives 0.63, 3 % gives 0.95)."""
    room_saturation_fraction: float = 0.25
    """r0 in 1 - exp(-r / r0), r = share of the view covered by the target's room."""
    room_in_view_weight: float = 0.2
    """Score a target gets when only its room (qualifier, or implied room) fills the view."""
    min_object_fraction: float = 0.0005
    """Reasoner: an object counts as seen when it covers at least this share of a memory view
    (about 150 pixels, 12 x 12, of a 640 x 480 view)."""
    min_distinct_views: int = 3
    """Count and existence questions stop only after this many distinct views were checked."""
    near_distance_m: float = 1.5
    """Identification and location: objects within this distance count as "next to" each other."""
    heatmap_sigma_fraction: float = 0.02
    """Room heatmap: Gaussian smoothing sigma as a share of the image width."""

    def __post_init__(self) -> None:
        check_range("semantic.min_room_fraction", self.min_room_fraction, 0.0, 1.0)
        check_positive("semantic.object_saturation_fraction", self.object_saturation_fraction)
        check_positive("semantic.room_saturation_fraction", self.room_saturation_fraction)
        check_range("semantic.room_in_view_weight", self.room_in_view_weight, 0.0, 1.0)
        check_range("semantic.min_object_fraction", self.min_object_fraction, 0.0, 1.0)
        if (
            isinstance(self.min_distinct_views, bool)
            or not isinstance(self.min_distinct_views, int)
            or self.min_distinct_views < 1
        ):
            raise ConfigError(
                f"semantic.min_distinct_views must be an int >= 1, got {self.min_distinct_views!r}"
            )
        check_positive("semantic.near_distance_m", self.near_distance_m)
        check_range("semantic.heatmap_sigma_fraction", self.heatmap_sigma_fraction, 0.0, 0.5)


@dataclass(frozen=True)
class NoiseConfig:
    """Optional perception noise of the semantic backend, for robustness studies (off by default).

    Decisions are pseudo-random but deterministic in (seed, scene, object, view)."""

    miss_rate: float = 0.0
    """Probability that an object visible in a view is missed in that view (dropped from it)."""
    confusion_rate: float = 0.0
    """Probability that an object is perceived, in every view, as another category of the scene."""
    seed: int = 0
    """Seed of the noise decisions."""

    def __post_init__(self) -> None:
        check_range("noise.miss_rate", self.miss_rate, 0.0, 1.0)
        check_range("noise.confusion_rate", self.confusion_rate, 0.0, 1.0)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ConfigError(f"noise.seed must be an integer, got {self.seed!r}")

    @property
    def enabled(self) -> bool:
        return self.miss_rate > 0 or self.confusion_rate > 0


@dataclass(frozen=True)
class PerceptionConfig:
    """Which backend serves each perception role (``semantic``, ``lexical``, ``openai``, ``hf``)."""

    parser: str = "semantic"
    """Question parser backend (``semantic`` and ``lexical`` both use the lexical parser)."""
    room_classifier: str = "semantic"
    """Room classifier backend (image -> room types in view)."""
    target_relevance: str = "semantic"
    """Target relevance backend (the CLIP role)."""
    question_relevance: str = "semantic"
    """Question relevance backend (the VLM p("yes") role)."""
    room_heatmap: str = "semantic"
    """Room heatmap backend (the dense language-aligned feature role)."""
    reasoner: str = "semantic"
    """Stop decider and answerer backend."""
    judge: str = "semantic"
    """Judge of open answers; ``semantic``/``lexical`` = the deterministic lexical judge."""
    room_vocabulary: tuple[str, ...] = DEFAULT_ROOM_VOCABULARY
    """Room types R is drawn from and the room classifier names."""
    semantic: SemanticConfig = field(default_factory=SemanticConfig)
    """Settings of the semantic backend."""
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    """Perception noise of the semantic backend."""
    openai: Any = _lazy("openai")
    """Settings of the ``openai`` backend (``openai_api.OpenAIConfig``)."""
    hf: Any = _lazy("hf")
    """Settings of the ``hf`` backend (``hf.HFConfig``); None until a model is named."""
    cache_dir: str | None = None
    """Directory of the on-disk model response cache; None = no cache."""

    def __post_init__(self) -> None:
        for role in ROLES:
            backend = getattr(self, role)
            check_choice(f"perception.{role} backend", backend, tuple(BACKEND_ROLES))
            if role not in BACKEND_ROLES[backend]:
                valid = [b for b, roles in BACKEND_ROLES.items() if role in roles]
                raise ConfigError(
                    f"backend {backend!r} cannot serve the {role} role; valid: {', '.join(valid)}"
                )
        if isinstance(self.room_vocabulary, str) or not self.room_vocabulary:
            raise ConfigError(
                f"perception.room_vocabulary must be a non-empty list of room types, "
                f"got {self.room_vocabulary!r}"
            )
        object.__setattr__(self, "room_vocabulary", tuple(self.room_vocabulary))
        for name, cls in (("semantic", SemanticConfig), ("noise", NoiseConfig)):
            value = getattr(self, name)
            if isinstance(value, Mapping):
                object.__setattr__(self, name, _build(cls, value, name))
            elif not isinstance(value, cls):
                raise ConfigError(f"perception.{name} must be a {cls.__name__}, got {value!r}")
        for name in _SUB_CONFIGS:
            value = getattr(self, name)
            if isinstance(value, Mapping):
                cls = _sub_config_class(name)
                if cls is None:
                    raise ConfigError(f"perception.{name} is set but the {name} backend is not available")
                object.__setattr__(self, name, _build(cls, value, name))

    @property
    def backends(self) -> tuple[str, ...]:
        """The distinct backends this config uses, in role order."""
        out: list[str] = []
        for role in ROLES:
            b = getattr(self, role)
            if b not in out:
                out.append(b)
        return tuple(out)


def _build(cls: type, values: Mapping[str, Any], name: str) -> Any:
    try:
        return cls(**values)
    except TypeError as e:
        raise ConfigError(f"invalid perception.{name} settings {dict(values)!r}: {e}") from e
