"""The perception backend family: which backends exist, which roles each serves, its settings.

A backend is registered by the ``"module:Class"`` of its class (imported only when it is built),
the roles it can serve and, optionally, the ``"module:Class"`` of its settings dataclass.
``PerceptionConfig`` checks every ``perception.<role>`` against this registry and
``factory.build_perception`` builds the backends from it, so adding a backend is its module plus
one ``register_backend`` call (from a ``$FASTEQA_PLUGINS`` module for a backend defined outside
the package).

Constructor convention: ``build_perception`` builds one object per backend name with

    cls.from_config(config: PerceptionConfig, *, settings, cache, fallback_parser)

- ``settings``: the backend's settings object (an instance of ``BackendSpec.config``; the
  ``PerceptionConfig`` field of the backend's name holds it when there is one, e.g.
  ``perception.openai``, else the settings class's defaults), or None when the spec has no
  settings class;
- ``cache``: a ``ResponseCache`` under ``perception.cache_dir/<name>`` for a spec with
  ``cached=True`` when ``perception.cache_dir`` is set, else None;
- ``fallback_parser``: the lexical parser over ``perception.room_vocabulary``, for model parsers
  that cannot read a reply.

and returns the backend object. Every backend takes its room vocabulary from
``config.room_vocabulary`` (the model backends' settings carry the same vocabulary:
``PerceptionConfig`` keeps them in step).

A backend object serves each of its roles itself unless it has ``for_role(role)``, which returns
the object that serves ``role`` (the semantic backend hands out its lexical parser and a lexical
judge, whose ``score`` differs from target relevance's ``score``).

Text-only endpoints: a settings class may have ``text_only_roles(roles) -> tuple[str, ...]``, the
roles among ``roles`` it serves from captions instead of pixels (``perception.openai.vision``
false). ``PerceptionConfig`` then requires a ``captioner`` and ``build_perception`` hands it to
every backend object that has ``use_captioner``. A settings class may also have
``servable_roles(roles) -> tuple[str, ...]``: the roles it can serve with these settings (the
openai backend serves target relevance and the room heatmap only from captions); a role assigned
outside them is a ``ConfigError``, and ``--perception NAME`` treats it as one NAME cannot serve.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from fasteqa.errors import ConfigError
from fasteqa.perception.base import ROLES
from fasteqa.registry import Registry


@dataclass(frozen=True)
class BackendSpec:
    name: str
    target: str
    """``"module:Class"`` of the backend (see the module docstring for how it is built)."""
    roles: tuple[str, ...]
    """The roles it can serve (a subset of ``base.ROLES``)."""
    config: str | None = None
    """``"module:Class"`` of its settings dataclass, or None when it has no settings."""
    help: str = ""
    cached: bool = False
    """Whether it gets a response cache under ``perception.cache_dir/<name>`` (model backends)."""
    oracle: bool = False
    """Whether it reads the simulator's ground truth: every role it serves is an *oracle role*,
    listed in config.json, rows, summary.json, the report header and the CLI summary line."""


BACKENDS: Registry[BackendSpec] = Registry("perception backend")


def register_backend(
    name: str,
    target: str,
    roles: tuple[str, ...],
    config: str | None = None,
    help: str = "",
    cached: bool = False,
    replace: bool = False,
    oracle: bool = False,
) -> BackendSpec:
    """Add a perception backend; ConfigError for roles outside ``base.ROLES``."""
    roles = tuple(roles)
    unknown = [r for r in roles if r not in ROLES]
    if unknown or not roles:
        raise ConfigError(
            f"perception backend {name!r}: unknown roles {unknown or roles!r}; valid: {', '.join(ROLES)}"
        )
    if config is not None and ":" not in config:
        raise ConfigError(f"perception backend {name!r}: config must be 'module:Class', got {config!r}")
    return BACKENDS.register(BackendSpec(name, target, roles, config, help, cached, oracle), replace=replace)


def backends_for_role(role: str) -> tuple[str, ...]:
    """Names of the backends that can serve ``role``, in registration order."""
    return tuple(s.name for s in BACKENDS if role in s.roles)


def settings_class(name: str) -> type | None:
    """The settings class of backend ``name``; None when it has none or when the module that
    defines it is not part of this installation."""
    spec = BACKENDS.get(name)
    if spec.config is None:
        return None
    module, _, attr = spec.config.partition(":")
    try:
        return getattr(importlib.import_module(module), attr)
    except ModuleNotFoundError as e:
        if e.name == module:  # the backend module itself is absent from this installation
            return None
        raise


register_backend(
    "semantic",
    "fasteqa.perception.semantic.backend:SemanticBackend",
    ROLES,
    "fasteqa.perception.config:SemanticConfig",
    "ground truth from the simulator's label images (no model): an oracle",
    oracle=True,
)
register_backend(
    "lexical",
    "fasteqa.perception.lexical.parser:LexicalParser",
    ("parser", "judge"),
    None,
    "vocabulary look-up parser and judge (no model)",
)
register_backend(
    "learned",
    "fasteqa.perception.learned.backend:LearnedBackend",
    ROLES,  # parser and judge: the lexical ones (neither reads the scene); chooser and detector
    # over the perceived objects
    "fasteqa.perception.learned.backend:LearnedConfig",
    "a compact network trained on rendered procedural views: pixels only, not an oracle "
    "(onnxruntime; the default model ships with the package)",
)
register_backend(
    "openai",
    "fasteqa.perception.openai.backend:OpenAIBackend",
    # target_relevance and room_heatmap only from captions (OpenAIConfig.servable_roles); the
    # chooser in openai.chooser; no detector (a chat model gives no masks)
    tuple(r for r in ROLES if r != "detector"),
    "fasteqa.perception.openai.config:OpenAIConfig",
    "any OpenAI-compatible chat-completions server (extra: openai)",
    cached=True,
)
register_backend(
    "hf",
    "fasteqa.perception.hf.backend:HFBackend",
    (
        "parser",
        "captioner",
        "room_classifier",
        "target_relevance",
        "question_relevance",
        "room_heatmap",
        "reasoner",
        "chooser",
    ),
    "fasteqa.perception.hf.backend:HFConfig",
    "local Hugging Face models (extra: hf)",
    cached=True,
)
