"""Build a ``Perception`` bundle from a ``PerceptionConfig``: one backend object per backend name,
shared by every role it serves. Model backends are imported only when a role asks for them."""

from __future__ import annotations

import importlib
from pathlib import Path

from fasteqa.errors import ConfigError
from fasteqa.perception.base import ROLES, Perception
from fasteqa.perception.config import PerceptionConfig, _sub_config_class

# backend name -> "module:Class" of the model backends (imported lazily).
_MODEL_BACKENDS = {
    "openai": "fasteqa.perception.openai_api:OpenAIBackend",
    "hf": "fasteqa.perception.hf:HFBackend",
}


def build_perception(config: PerceptionConfig | None = None) -> Perception:
    """One implementation per role as the config says; ``ConfigError`` for unknown backends,
    ``BackendNotInstalled`` when a model backend's dependencies are missing."""
    config = config or PerceptionConfig()
    if not isinstance(config, PerceptionConfig):
        raise ConfigError(f"build_perception needs a PerceptionConfig, got {type(config).__name__}")
    backends: dict[str, object] = {}
    chosen: dict[str, object] = {}
    for role in ROLES:
        name = getattr(config, role)  # checked against BACKEND_ROLES by PerceptionConfig
        if name not in backends:
            backends[name] = _make_backend(name, config)
        obj = backends[name]
        if role == "judge":
            obj = _judge_of(name, obj)
        elif role == "parser" and name in ("semantic", "lexical"):
            obj = _parser_of(obj)
        chosen[role] = obj
    return Perception(**chosen)


def _make_backend(name: str, config: PerceptionConfig) -> object:
    if name == "semantic":
        from fasteqa.perception.semantic import SemanticBackend

        return SemanticBackend(config.semantic, config.noise, config.room_vocabulary)
    if name == "lexical":
        from fasteqa.perception.lexical import LexicalParser

        return LexicalParser(config.room_vocabulary)
    module_name, cls_name = _MODEL_BACKENDS[name].split(":")
    sub_config = getattr(config, name)
    if sub_config is None:
        raise ConfigError(
            f"perception backend {name!r} needs its settings: set perception.{name} "
            f"(e.g. {{'clip_model': ...}} for hf)"
            if _sub_config_class(name) is not None
            else f"perception backend {name!r} is not part of this installation"
        )
    cls = getattr(importlib.import_module(module_name), cls_name)
    cache = None
    if config.cache_dir is not None:
        from fasteqa.perception.cache import ResponseCache

        cache = ResponseCache(Path(config.cache_dir) / name)
    from fasteqa.perception.lexical import LexicalParser

    return cls(sub_config, cache=cache, fallback_parser=LexicalParser(config.room_vocabulary))


def _parser_of(obj: object) -> object:
    """The semantic backend parses lexically; expose it as the parser object itself."""
    return getattr(obj, "parser", obj)


def _judge_of(name: str, obj: object) -> object:
    """The semantic and lexical judges are the lexical judge (its ``score`` differs from target
    relevance's ``score``, so it is a separate object)."""
    if name in ("semantic", "lexical"):
        from fasteqa.perception.lexical_judge import LexicalJudge

        lexicon = getattr(_parser_of(obj), "lexicon", None)
        return LexicalJudge(lexicon)
    return obj
