"""Perception configuration: which backend serves each role, and the backends' settings.

The backends, the roles each can serve and their settings classes come from
``perception.registry.BACKENDS``. The ``openai`` and ``hf`` settings are defined next to their
backends (``openai.config.OpenAIConfig``, ``hf.backend.HFConfig``) and imported lazily through the registry,
so that building a ``PerceptionConfig`` never imports a model library.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from fasteqa.config import build_checked, check_choice, check_count, check_positive, check_range
from fasteqa.errors import ConfigError
from fasteqa.perception.base import (
    DEFAULT_ROOM_VOCABULARY,
    FOLLOWS,
    ON_DEMAND_ROLES,
    ROLES,
    SENSING_ROLES,
    servable_roles,
    text_only_roles,
)
from fasteqa.perception.registry import BACKENDS, backends_for_role, settings_class
from fasteqa.perception.shared.prompt_sets import check_prompt_set


def __getattr__(name: str) -> Any:
    # ``BACKEND_ROLES`` (backend -> the roles it serves) is read from the registry each time, so
    # that backends registered later (plugins, tests) are in it.
    if name == "BACKEND_ROLES":
        return {s.name: s.roles for s in BACKENDS}
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _lazy(name: str):
    """Default of the settings field of backend ``name``: its settings class's defaults, or None
    when the class is not installed or has no usable defaults (hf needs a model name)."""

    def make():
        cls = settings_class(name)
        if cls is None:
            return None
        try:
            return cls()
        except ConfigError:  # no usable defaults: set it when used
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
        check_count("semantic.min_distinct_views", self.min_distinct_views)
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
    """Which backend serves each perception role (a name of ``registry.BACKENDS``: ``semantic``,
    ``lexical``, ``learned``, ``openai``, ``hf``, ...), and the backends' settings."""

    parser: str = "semantic"
    """Question parser backend (``semantic`` and ``lexical`` both use the lexical parser)."""
    captioner: str | None = None
    """View captioner backend (image -> short text), needed when a role is served by a text-only
    endpoint (``perception.openai.vision`` false): ``learned`` (the network: no oracle role),
    ``semantic`` (from the labels: an oracle role), ``hf`` (``hf.caption_model``) or ``openai``
    with a vision endpoint. None = no captions."""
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
    chooser: str | None = None
    """Chooser backend (one of K labelled options from images and text: the peer methods' prompt
    points and snapshot choices): ``semantic`` (an oracle rule from the labels), ``learned``,
    ``openai`` or ``hf``. None = the reasoner's backend (``base.FOLLOWS``), so that
    ``--perception NAME`` moves it too; only policies that choose among options call it."""
    detector: str | None = None
    """Detector backend (object instances per view, for object maps): ``semantic`` (the instance
    label image: an oracle) or ``learned`` (its fused instances). None = the room classifier's
    backend where it detects (``base.FOLLOWS``); only policies that build object maps call it."""
    room_vocabulary: tuple[str, ...] = DEFAULT_ROOM_VOCABULARY
    """Room types R is drawn from and the room classifier names."""
    prompt_set: str = "default"
    """Wording of the model backends' prompts (``shared.prompt_sets.PROMPT_SETS``): ``default`` (ours) or
    ``reference`` (written after the paper and its code: five parser examples, room guessing)."""
    semantic: SemanticConfig = field(default_factory=SemanticConfig)
    """Settings of the semantic backend."""
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    """Perception noise of the semantic backend."""
    openai: Any = _lazy("openai")
    """Settings of the ``openai`` backend (``openai.config.OpenAIConfig``); its ``room_vocabulary`` is
    kept equal to ``perception.room_vocabulary``."""
    hf: Any = _lazy("hf")
    """Settings of the ``hf`` backend (``hf.backend.HFConfig``); None until a model is named. Its
    ``room_vocabulary`` is kept equal to ``perception.room_vocabulary``."""
    learned: Any = _lazy("learned")
    """Settings of the ``learned`` backend (``learned.backend.LearnedConfig``: the model file,
    threads, how perceived segments are fused; the semantic rules applied to perceived facts)."""
    cache_dir: str | None = None
    """Directory of the on-disk model response cache; None = no cache."""

    def __post_init__(self) -> None:
        for role in ROLES:
            backend = getattr(self, role)
            if backend is None and role in ("captioner", *ON_DEMAND_ROLES):
                continue
            check_choice(f"perception.{role} backend", backend, BACKENDS.names())
            if role not in BACKENDS.get(backend).roles:
                raise ConfigError(
                    f"backend {backend!r} cannot serve the {role} role; "
                    f"valid: {', '.join(backends_for_role(role))}"
                )
        if isinstance(self.room_vocabulary, str) or not self.room_vocabulary:
            raise ConfigError(
                f"perception.room_vocabulary must be a non-empty list of room types, "
                f"got {self.room_vocabulary!r}"
            )
        object.__setattr__(self, "room_vocabulary", tuple(self.room_vocabulary))
        check_prompt_set(self.prompt_set)
        for name, cls in (("semantic", SemanticConfig), ("noise", NoiseConfig)):
            value = getattr(self, name)
            if isinstance(value, Mapping):
                object.__setattr__(self, name, _build(cls, value, name))
            elif not isinstance(value, cls):
                raise ConfigError(f"perception.{name} must be a {cls.__name__}, got {value!r}")
        for name in _settings_fields():
            value = getattr(self, name)
            if name == "semantic":  # built and checked above
                continue
            if isinstance(value, Mapping):
                cls = settings_class(name)
                if cls is None:
                    raise ConfigError(f"perception.{name} is set but the {name} backend is not available")
                value = _build(cls, value, name)
            # Every backend uses perception.room_vocabulary: the model settings carry a copy.
            if getattr(value, "room_vocabulary", self.room_vocabulary) != self.room_vocabulary:
                value = dataclasses.replace(value, room_vocabulary=self.room_vocabulary)
            object.__setattr__(self, name, value)
        self._check_captions()

    def _check_captions(self) -> None:
        """Every role is servable with its backend's settings (``servable_roles``); a role on a
        text-only endpoint needs a captioner, and the captioner needs pixels."""
        for role in ROLES:
            backend = self.backend_of(role)
            if role == "captioner" or backend is None:  # the captioner: its own check, below
                continue
            if role not in servable_roles(self.settings(backend), (role,)):
                others = ", ".join(b for b in backends_for_role(role) if b != backend)
                raise ConfigError(
                    f"backend {backend!r} cannot serve the {role} role; valid: {others} ({backend} "
                    f"serves it only from captions: perception.{backend}.vision=false)"
                )
        readers = self.caption_roles
        if readers and self.captioner is None:
            others = "".join(
                f"{b}, " for b in backends_for_role("captioner") if b not in ("learned", "semantic", "openai")
            )
            raise ConfigError(
                f"perception roles {', '.join(readers)} are served by a text-only endpoint "
                "(perception.openai.vision is false): they work from captions, so assign a captioner: "
                "--set perception.captioner=learned (the learned network: no oracle role), "
                "semantic (ground-truth labels: an oracle role), "
                f"{others}or openai with a vision endpoint "
                '(perception.openai.roles={"captioner": {"vision": true, ...}})'
            )
        if self.captioner is not None and "captioner" in self._text_only("captioner"):
            raise ConfigError(
                f"perception.captioner={self.captioner!r} is a text-only endpoint (vision false), "
                "which cannot caption views: set perception.captioner=learned, semantic or hf, or give the "
                'captioner a vision endpoint: perception.openai.roles={"captioner": {"vision": true, ...}}'
            )

    def _text_only(self, role: str) -> tuple[str, ...]:
        backend = self.backend_of(role)
        return () if backend is None else text_only_roles(self.settings(backend), (role,))

    def backend_of(self, role: str) -> str | None:
        """The backend serving ``role``: the one named for it, or for an on-demand role left at
        None the backend of the role it follows (``base.FOLLOWS``) when that one can serve it
        (with its settings); None when nothing serves the role."""
        named = getattr(self, role)
        if named is not None or role not in ON_DEMAND_ROLES:
            return named
        followed = getattr(self, FOLLOWS[role])
        can = role in BACKENDS.get(followed).roles and servable_roles(self.settings(followed), (role,))
        return followed if can else None

    @property
    def active_roles(self) -> tuple[str, ...]:
        """The roles that are built: every role, but the captioner only when some role reads
        captions (``caption_roles``), and the on-demand roles (chooser, detector) only where a
        backend serves them (``backend_of``). An unused captioner is neither built nor an oracle
        role."""
        return tuple(
            r
            for r in ROLES
            if (r != "captioner" or (self.captioner is not None and self.caption_roles))
            and self.backend_of(r) is not None
        )

    @property
    def caption_roles(self) -> tuple[str, ...]:
        """The roles served from the views' captions instead of their pixels (text-only
        endpoints), in role order; () when every model sees the images."""
        return tuple(r for r in ROLES if r != "captioner" and r in self._text_only(r))

    def settings(self, backend: str) -> Any:
        """The settings object of ``backend``: the field of that name (``perception.openai``),
        else its settings class's defaults; None when it has no settings class."""
        if backend in _settings_fields():
            return getattr(self, backend)
        cls = settings_class(backend)
        return None if cls is None else cls()

    @property
    def oracle_roles(self) -> tuple[str, ...]:
        """The roles served by a backend that reads the simulator's ground truth (``semantic``),
        in role order; () for a run whose every role is served by a model or a lexical rule.
        The on-demand roles (chooser, detector) are left out: a run lists them only when it calls
        them (``oracle_roles_for``)."""
        return self.oracle_roles_for(())

    def oracle_roles_for(self, called: Sequence[str]) -> tuple[str, ...]:
        """``oracle_roles`` plus the on-demand roles among ``called`` (the roles a run called)
        that an oracle serves, in role order."""
        return tuple(
            role
            for role in self.active_roles
            if (role not in ON_DEMAND_ROLES or role in called) and BACKENDS.get(self.backend_of(role)).oracle
        )

    def oracle_roles_of_policy(
        self, named: Collection[str] | None, calls: Sequence[str] = (), senses_views: bool = True
    ) -> tuple[str, ...]:
        """The oracle roles of a run whose policy calls the roles ``named`` (a policy whose roles
        depend on its config: exactly those sensing and on-demand roles), or else the on-demand
        roles ``calls`` and, when it ``senses_views``, every per-view role."""
        if named is not None:
            roles = self.oracle_roles_for(tuple(named))
            return tuple(r for r in roles if r in named or r not in (*SENSING_ROLES, *ON_DEMAND_ROLES))
        roles = self.oracle_roles_for(tuple(calls))
        return roles if senses_views else tuple(r for r in roles if r not in SENSING_ROLES)

    @property
    def backends(self) -> tuple[str, ...]:
        """The distinct backends this config uses, in role order."""
        out: list[str] = []
        for role in self.active_roles:
            b = self.backend_of(role)
            if b not in out:
                out.append(b)
        return tuple(out)


def _build(cls: type, values: Mapping[str, Any], name: str) -> Any:
    # Field types are checked (and unknown keys refused) before the class sees the values.
    return build_checked(cls, values, f"perception.{name}.")


def _settings_fields() -> tuple[str, ...]:
    """Backends whose settings have a field of their name in ``PerceptionConfig``."""
    names = {f.name for f in dataclasses.fields(PerceptionConfig)}
    return tuple(s.name for s in BACKENDS if s.config is not None and s.name in names)
