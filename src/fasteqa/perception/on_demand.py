"""The on-demand roles' data and protocols: the ``Chooser`` (pick one of K labelled options from
images and text) and the ``Detector`` (object instances per view). Policies call them themselves
(``Perception.require``) rather than the episode loop on every view; ``perception.base`` re-exports
them beside the other roles."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from fasteqa.types import Observation


@dataclass(frozen=True)
class ChoiceOption:
    """One labelled option a ``Chooser`` picks from. Any of ``text``, ``view``, ``pixel`` and
    ``position`` may be given; an option carries what it stands for, its label is what the model
    reads."""

    label: str
    """The letter shown to the model ("A", "B", ...)."""
    text: str = ""
    """What the option is, in words."""
    view: Observation | None = None
    """The option's own image (a snapshot, a frontier glimpse)."""
    pixel: tuple[int, int] | None = None
    """(u, v) of a point drawn on the shared view (``views[0]``): a prompt point."""
    position: tuple[float, float, float] | None = None
    """The world point (x, y, z, metres) the option stands for."""


@dataclass(frozen=True)
class Choice:
    """What a ``Chooser`` picked."""

    index: int | None
    """The chosen option (an index into the options); None only when nothing could be read."""
    answer: str = ""
    """A free-text answer or reason, when asked for (``want_answer``) or given."""
    probabilities: tuple[float, ...] = ()
    """One per option, summing to 1, when the backend has them; else empty."""
    ranking: tuple[int, ...] = ()
    """Option indices, most likely first (a choice of k options takes the top k)."""


@runtime_checkable
class Chooser(Protocol):
    def choose(
        self,
        prompt: str,
        options: Sequence[ChoiceOption],
        views: Sequence[Observation] = (),
        targets: Sequence[str] = (),
        want_answer: bool = False,
    ) -> Choice:
        """Pick one of ``options`` for ``prompt``. ``views`` are shared images shown with the
        options (the current view with the letters drawn on it, the ego view); an option's pixel
        refers to ``views[0]``. ``targets`` are the question's target texts (oracle rules read
        them). With ``want_answer`` the choice carries a free-text answer."""
        ...


@dataclass(frozen=True)
class Detection:
    """One object found in a view."""

    label: str
    """The category name."""
    mask: np.ndarray
    """(H, W) bool: its pixels."""
    score: float = 1.0
    """Confidence in [0, 1]."""
    instance: int | None = None
    """The object's instance id, where the backend has one (the oracle's ``ObjectInfo.id``, the
    learned backend's fused instance); None otherwise."""


@runtime_checkable
class Detector(Protocol):
    def detect(self, obs: Observation, classes: Sequence[str] | None = None) -> list[Detection]:
        """Objects in ``obs`` (of the category names in ``classes``, or of any category when
        None), one detection per object, largest first."""
        ...
