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
    """A model backend failed, timed out or returned output that could not be used.

    ``role``, ``model``, ``server`` and ``kind`` (``timeout``, ``connection``, ``http 500``,
    ``malformed``, ``html``, ``empty``, ``refusal``, ...) say which call failed and how, when
    the backend knows (the runner's circuit breaker compares role and kind)."""

    def __init__(
        self,
        message: str,
        *,
        role: str | None = None,
        model: str | None = None,
        server: str | None = None,
        kind: str | None = None,
    ):
        super().__init__(message)
        self.role, self.model, self.server, self.kind = role, model, server, kind

    def __reduce__(self):
        return _model_error, (str(self), self.role, self.model, self.server, self.kind)


def _model_error(message, role, model, server, kind) -> ModelResponseError:
    return ModelResponseError(message, role=role, model=model, server=server, kind=kind)


class Interrupted(KeyboardInterrupt):
    """The command was asked to stop by a signal (SIGINT or SIGTERM); ``signum`` says which."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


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
