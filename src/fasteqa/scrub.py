"""Keeping API keys out of every byte fasteqa writes (rows, error files, logs, caches, reports).

The keys are read from the environment variables a configuration names (every ``api_key_env``
field, and ``OPENAI_API_KEY``); ``scrub`` replaces each of them by ``***``. The writers of the run
directory, the response cache and the log handlers call it on what they write, so a key that a
server echoes in an error message, and that ends up in a chained traceback, never reaches a file.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from typing import Any

MASK = "***"
DEFAULT_KEY_VARIABLES = ("OPENAI_API_KEY",)
_MIN_LENGTH = 8  # shorter values would mask ordinary words
_SECRETS: set[str] = set()


def register_secret(value: str | None) -> None:
    """Mask ``value`` from now on in this process (ignored when empty or very short)."""
    if value and len(value) >= _MIN_LENGTH:
        _SECRETS.add(value)


def key_variables(config: Any) -> list[str]:
    """The environment variables named by ``api_key_env`` anywhere in ``config`` (a config
    dataclass with ``to_dict`` or a mapping), plus ``OPENAI_API_KEY``."""
    names = list(DEFAULT_KEY_VARIABLES)
    try:
        data = config.to_dict() if hasattr(config, "to_dict") else config
    except Exception:  # noqa: BLE001 - a test double without to_dict: defaults only
        data = None

    def walk(node: Any) -> None:
        if isinstance(node, Mapping):
            for k, v in node.items():
                if k == "api_key_env" and isinstance(v, str) and v not in names:
                    names.append(v)
                else:
                    walk(v)
        elif isinstance(node, (list, tuple)):
            for v in node:
                walk(v)

    walk(data)
    return names


def register_config(config: Any, variables: Iterable[str] = ()) -> None:
    """Mask the values of the key variables of ``config`` (and of ``variables``)."""
    for name in [*key_variables(config), *variables]:
        register_secret(os.environ.get(name))


def scrub(text: str) -> str:
    """``text`` with every registered key replaced by ``***``."""
    if not _SECRETS or not isinstance(text, str):
        return text
    for secret in sorted(_SECRETS, key=len, reverse=True):
        if secret in text:
            text = text.replace(secret, MASK)
    return text


def scrub_obj(obj: Any) -> Any:
    """A JSON-like value with ``scrub`` applied to every string in it (keys included)."""
    if not _SECRETS:
        return obj
    if isinstance(obj, str):
        return scrub(obj)
    if isinstance(obj, Mapping):
        return {scrub_obj(k): scrub_obj(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [scrub_obj(v) for v in obj]
    return obj


def scrub_bytes(data: bytes) -> bytes:
    """``scrub`` for bytes (UTF-8 keys in any binary file)."""
    for secret in sorted(_SECRETS, key=len, reverse=True):
        raw = secret.encode("utf-8")
        if raw in data:
            data = data.replace(raw, MASK.encode())
    return data
