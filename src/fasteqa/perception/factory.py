"""Build a ``Perception`` bundle from a ``PerceptionConfig``: one backend object per backend name,
shared by every role it serves, each built from its ``registry.BACKENDS`` entry (see the registry
for the constructor convention). Model backends are imported only when a role asks for them."""

from __future__ import annotations

from pathlib import Path

from fasteqa.errors import ConfigError
from fasteqa.perception.base import ROLES, CaptionReader, Perception, serving
from fasteqa.perception.config import PerceptionConfig
from fasteqa.perception.registry import BACKENDS, backends_for_role, settings_class
from fasteqa.registry import load_target


def build_perception(config: PerceptionConfig | None = None) -> Perception:
    """One implementation per role as the config says; ``ConfigError`` for unknown backends,
    ``BackendNotInstalled`` when a model backend's dependencies are missing."""
    config = config or PerceptionConfig()
    if not isinstance(config, PerceptionConfig):
        raise ConfigError(f"build_perception needs a PerceptionConfig, got {type(config).__name__}")
    backends: dict[str, object] = {}
    chosen: dict[str, object] = {}
    for role in config.active_roles:
        name = config.backend_of(role)  # checked against the registry by PerceptionConfig
        if name not in backends:
            backends[name] = build_backend(name, config)
        chosen[role] = serving(backends[name], role)
    unserved = {role: tuple(backends_for_role(role)) for role in ROLES if role not in chosen}
    perception = Perception(**chosen, servers=unserved)
    captioner = chosen.get("captioner")
    if captioner is not None:  # text-only roles caption the views that reach them uncaptioned
        for obj in perception.members():
            if obj is not captioner and isinstance(obj, CaptionReader):
                obj.use_captioner(captioner)
    return perception


def build_judge(config: PerceptionConfig | None = None) -> object:
    """Only the judge role of ``build_perception(config)`` (the runner scores open answers in its
    own process, where the other roles' models are not needed)."""
    config = config or PerceptionConfig()
    if not isinstance(config, PerceptionConfig):
        raise ConfigError(f"build_judge needs a PerceptionConfig, got {type(config).__name__}")
    return serving(build_backend(config.judge, config), "judge")


def build_backend(name: str, config: PerceptionConfig) -> object:
    """The backend ``name`` as ``build_perception`` makes it (the registry's constructor convention)."""
    spec = BACKENDS.get(name)
    settings = config.settings(name)
    if spec.config is not None and settings is None:
        raise ConfigError(
            f"perception backend {name!r} needs its settings: set perception.{name} "
            f"(e.g. {{'clip_model': ...}} for hf)"
            if settings_class(name) is not None
            else f"perception backend {name!r} is not part of this installation"
        )
    cls = load_target(spec.target)
    cache = None
    if spec.cached and config.cache_dir is not None:
        from fasteqa.perception.cache import ResponseCache

        cache = ResponseCache(Path(config.cache_dir) / name)
    from fasteqa.perception.lexical.parser import LexicalParser

    return cls.from_config(
        config, settings=settings, cache=cache, fallback_parser=LexicalParser(config.room_vocabulary)
    )
