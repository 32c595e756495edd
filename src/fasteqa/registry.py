"""One small registry type shared by every family (simulators, perception backends, policies and
presets, benchmark kinds).

Each family keeps one ``Registry`` in its own package (``fasteqa.sim.registry``,
``fasteqa.perception.registry``, ``fasteqa.agent.registry``, ``fasteqa.bench.registry``). An entry
is a frozen spec dataclass with at least ``name`` and ``target`` (``"module:attribute"``, imported
only when the member is built) plus whatever metadata the family needs. The command line's choices
and help, config validation, metric selection and the runner's checks all read the registries, so
adding a member is its module plus one ``register`` call.

Members defined outside the package (a research prototype, a test) are registered from a module
named in the environment variable ``FASTEQA_PLUGINS`` (comma-separated module names). Every
registry imports those modules the first time it is consulted, in every process, worker processes
and Ray tasks included, so a plugin member works with ``fasteqa eval --workers N`` too.
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Iterator, Sequence
from typing import Any, Generic, Protocol, TypeVar

from fasteqa.errors import ConfigError

PLUGINS_ENV = "FASTEQA_PLUGINS"


class Spec(Protocol):
    name: str
    target: str


S = TypeVar("S", bound=Spec)

_plugins_loaded: set[str] = set()

# Where each family's registry is defined; ``family(name)`` imports it on first use, so that code
# below the families (the config's checks) can name a family without importing its package.
FAMILY_MODULES = {
    "simulator": "fasteqa.sim.registry",
    "perception backend": "fasteqa.perception.registry",
    "policy": "fasteqa.agent.registry",
    "preset": "fasteqa.agent.registry",
    "benchmark kind": "fasteqa.bench.registry",
}
_families: dict[str, Registry] = {}


def family(name: str) -> Registry:
    """The registry of the family called ``name`` (a key of ``FAMILY_MODULES``)."""
    if name not in _families:
        if name not in FAMILY_MODULES:
            raise ConfigError(f"unknown family {name!r}; valid: {', '.join(FAMILY_MODULES)}")
        importlib.import_module(FAMILY_MODULES[name])
    return _families[name]


def load_plugins() -> None:
    """Import every module named in ``$FASTEQA_PLUGINS`` once per process (they register members)."""
    for module in filter(None, (m.strip() for m in os.environ.get(PLUGINS_ENV, "").split(","))):
        if module in _plugins_loaded:
            continue
        _plugins_loaded.add(module)
        try:
            importlib.import_module(module)
        except ImportError as e:
            _plugins_loaded.discard(module)
            raise ConfigError(f"cannot import plugin module {module!r} (from ${PLUGINS_ENV}): {e}") from e


def load_target(target: str) -> Any:
    """The object a ``"module:attribute"`` string names (ConfigError when it cannot be imported)."""
    module, sep, attr = target.partition(":")
    if not sep or not module or not attr:
        raise ConfigError(f"a registry target must look like 'module:attribute', got {target!r}")
    obj: Any = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


class Registry(Generic[S]):
    """Named specs of one family, in registration order."""

    def __init__(self, family: str):
        self.family = family
        """What the members are called in messages ("simulator", "policy", ...)."""
        self._specs: dict[str, S] = {}
        _families.setdefault(family, self)

    def register(self, spec: S, replace: bool = False) -> S:
        """Add ``spec``; a second member of the same name is an error unless ``replace``."""
        if ":" not in spec.target:
            raise ConfigError(f"{self.family} {spec.name!r}: target must be 'module:attribute'")
        if spec.name in self._specs and not replace:
            raise ConfigError(f"{self.family} {spec.name!r} is already registered")
        self._specs[spec.name] = spec
        return spec

    def unregister(self, name: str) -> None:
        """Remove a member (tests that add a toy member clean up with this)."""
        self._specs.pop(name, None)

    def names(self) -> tuple[str, ...]:
        load_plugins()
        return tuple(self._specs)

    def specs(self) -> tuple[S, ...]:
        load_plugins()
        return tuple(self._specs.values())

    def get(self, name: str) -> S:
        """The spec of ``name``; ConfigError listing the valid names otherwise."""
        load_plugins()
        try:
            return self._specs[name]
        except (KeyError, TypeError):
            raise ConfigError(f"unknown {self.family} {name!r}; valid: {', '.join(self._specs)}") from None

    def load(self, name: str) -> Any:
        """Import and return the object the member's target names."""
        return load_target(self.get(name).target)

    def __contains__(self, name: object) -> bool:
        load_plugins()
        return name in self._specs

    def __iter__(self) -> Iterator[S]:
        return iter(self.specs())

    def __len__(self) -> int:
        return len(self.names())


def missing_members(obj: object, members: Sequence[tuple[str, type | None]]) -> list[str]:
    """What ``obj`` lacks of a family's declared members, in the order given: each ``(name,
    None)`` is a method its class must define, each ``(name, type)`` an attribute of that type
    (listed as ``"name (a type)"``). The family checkers (policies, frontier strategies, stop
    triggers) raise one ``ConfigError`` naming them."""
    missing = []
    for name, kind in members:
        if kind is None:
            if not callable(getattr(type(obj), name, None)):
                missing.append(name)
        elif not isinstance(getattr(obj, name, None), kind):
            missing.append(f"{name} (a {kind.__name__})")
    return missing
