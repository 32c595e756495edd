"""Headless OpenGL contexts for the renderer (moderngl on EGL; Mesa llvmpipe works on a CPU).

An EGL context does not survive ``fork()``: create one per process, lazily, and release it when
done. ``create_context`` turns every failure into one ``RenderError`` line naming what to install.
"""

from __future__ import annotations

import os

from fasteqa.errors import RenderError

INSTALL_HINT = "apt-get install libegl1 libgl1-mesa-dri (headless EGL with Mesa)"
MIN_GL_VERSION = 330


def create_context():
    """A new standalone moderngl context on EGL (OpenGL >= 3.3 core).

    Raises RenderError with one line naming the missing library when no context can be created.
    """
    try:
        import moderngl
    except ImportError as e:  # moderngl is a core dependency; this means a broken install
        raise RenderError(f"moderngl cannot be imported ({e}); pip install moderngl glcontext") from e
    try:
        ctx = moderngl.create_standalone_context(backend="egl", require=MIN_GL_VERSION)
    except Exception as e:  # glcontext raises plain Exception subclasses for every EGL failure
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise RenderError(
            f"cannot create a headless OpenGL context with EGL ({first}); {INSTALL_HINT}"
        ) from e
    return ctx


class ProcessLocalContext:
    """A context that is created on first use and refuses to be used from a forked child."""

    def __init__(self) -> None:
        self._ctx = None
        self._pid: int | None = None

    def get(self):
        if self._ctx is None:
            self._ctx = create_context()
            self._pid = os.getpid()
        elif self._pid != os.getpid():
            raise RenderError(
                "an OpenGL context was created in another process (EGL does not survive fork()); "
                "create the renderer in the process that uses it"
            )
        return self._ctx

    @property
    def created(self) -> bool:
        return self._ctx is not None

    @property
    def owned(self) -> bool:
        """True when a context exists and was created by this process."""
        return self._ctx is not None and self._pid == os.getpid()

    def release(self) -> None:
        """Release the context if this process created it; forget it in any case."""
        if self.owned:
            self._ctx.release()
        self._ctx = None
        self._pid = None
