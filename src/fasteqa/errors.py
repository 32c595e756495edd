"""Exception hierarchy. Every error fasteqa raises on purpose is a ``FastEQAError``."""

from __future__ import annotations


class FastEQAError(Exception):
    """Base class of all fasteqa errors; the CLI prints these as one line."""


class ConfigError(FastEQAError, ValueError):
    """A configuration value or argument is invalid; the message names the value."""


class BackendNotInstalled(FastEQAError, ImportError):
    """An optional dependency is missing; the message names the extra to install."""

    def __init__(self, what: str, extra: str, hint: str | None = None):
        msg = f"{what} is not installed: pip install 'fasteqa[{extra}]'"
        if hint:
            msg += f" ({hint})"
        super().__init__(msg)
        self.extra = extra


class ModelResponseError(FastEQAError):
    """A model backend failed, timed out or returned output that could not be used."""


class SceneError(FastEQAError):
    """A scene cannot be built or loaded, or a pose lies outside it."""


class DataFormatError(FastEQAError, ValueError):
    """A benchmark or data file is malformed; the message names the file and the line."""

    def __init__(self, message: str, path: str | None = None, line: int | None = None):
        where = ""
        if path is not None:
            where = f"{path}:{line}: " if line is not None else f"{path}: "
        super().__init__(where + message)
        self.path = path
        self.line = line


class RenderError(FastEQAError):
    """No OpenGL context could be created or rendering failed."""
