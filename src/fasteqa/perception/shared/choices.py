"""What the model backends' choosers share: the options as prompt text, the reply's JSON schema
(the label an enum of the option labels), reading the label back, and the option probabilities
from the label token's alternatives (logprobs or next-token probabilities).

The images of a choice are numbered in the order they are attached: the shared views first
(``views``; an option's ``pixel`` is a point drawn on the first), then each option's own view in
option order. On a text-only endpoint the same numbering names the captions instead.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

from fasteqa.errors import ConfigError
from fasteqa.perception.base import Choice, ChoiceOption
from fasteqa.types import Observation

ANSWER_FIELD = ', "answer": "<your answer to the question, or why you chose this option>"'
"""The ``answer_field`` of the ``choose`` prompts when a free-text answer is asked for."""


class BackendChooser:
    """A chooser that works through the model backend that built it (its client or models, cache,
    usage and trial): what the hf and the openai choosers share."""

    def __init__(self, backend: Any):  # not typed: the backend's module imports the chooser's
        self.backend = backend

    @property
    def usage(self):
        """The backend's usage counter (``Perception.usage`` sums it once)."""
        return self.backend.usage

    def set_trial(self, trial: int) -> None:
        self.backend.set_trial(trial)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.backend!r})"


def labels_of(options: Sequence[ChoiceOption]) -> list[str]:
    """The options' labels; ``ConfigError`` when two are the same (a model could not tell them
    apart)."""
    labels = [o.label for o in options]
    if len(set(labels)) != len(labels):
        raise ConfigError(f"chooser: option labels must be distinct, got {labels}")
    return labels


def images_of(options: Sequence[ChoiceOption], views: Sequence[Observation]) -> list[Observation]:
    """The images of a choice, in the order they are numbered (see the module docstring)."""
    return [*views, *(o.view for o in options if o.view is not None)]


def views_text(
    options: Sequence[ChoiceOption], views: Sequence[Observation], captions: Sequence[str] | None = None
) -> str:
    """One line per image: what it is (a shared view, an option's view) and, on a text-only
    endpoint, its caption (``captions``, one per image of ``images_of``)."""
    names = [
        f"the robot's current view{' (the options are points drawn on it)' if i == 0 else ''}"
        for i in range(len(views))
    ]
    names += [f"the view of option {o.label}" for o in options if o.view is not None]
    lines = []
    for k, name in enumerate(names):
        text = f": {' '.join(captions[k].split())}" if captions is not None else ""
        lines.append(f"Image {k + 1} is {name}{text}")
    return "\n".join(lines) if lines else "(no images)"


def options_text(options: Sequence[ChoiceOption], n_views: int) -> str:
    """One line per option: its label, its text, and where it is (its image, its point)."""
    lines, image = [], n_views
    for o in options:
        parts = [o.text.strip()] if o.text.strip() else []
        if o.view is not None:
            image += 1
            parts.append(f"shown in image {image}")
        if o.pixel is not None:
            parts.append(f"the point labelled {o.label} in image 1")
        if o.position is not None and not parts:
            parts.append("a place in the house")
        lines.append(f"{o.label}. {'; '.join(parts) or '(no description)'}")
    return "\n".join(lines)


def choice_schema(labels: Sequence[str], want_answer: bool) -> dict:
    """JSON schema of the reply: ``{"label": one of labels}`` (and ``"answer"`` when asked)."""
    properties: dict = {"label": {"type": "string", "enum": list(labels)}}
    if want_answer:
        properties["answer"] = {"type": "string"}
    return {
        "type": "object",
        "properties": properties,
        "required": list(properties),
        "additionalProperties": False,
    }


def read_label(obj: Mapping | None, text: str, labels: Sequence[str]) -> str | None:
    """The label of the reply: the JSON ``label`` when it is one, else the first label standing
    alone in the text ("B", "Option B", "(B)"); None when there is none."""
    if obj is not None:
        said = str(obj.get("label", "")).strip().strip(".").strip()
        for lab in labels:
            if said.lower() == lab.lower() or said.lower() == f"option {lab.lower()}":
                return lab
    found = []
    for lab in labels:
        m = re.search(rf"(?<![A-Za-z0-9]){re.escape(lab)}(?![A-Za-z0-9])", text)
        if m:
            found.append((m.start(), lab))
    return min(found)[1] if found else None


def _token_label(token: str, labels: Sequence[str]) -> str | None:
    word = token.strip().strip('"').strip()
    return word if word in labels else None


def label_probabilities(top_logprobs, labels: Sequence[str]) -> tuple[float, ...] | None:
    """One probability per label from the first generated token that is a label (the top
    alternative of that position): the alternatives' mass per label, normalised; None when the
    reply carried no logprobs or no position holds a label."""
    for alternatives in top_logprobs or ():
        if not alternatives:
            continue
        best = max(alternatives, key=lambda a: a[1])
        if _token_label(best[0], labels) is None:
            continue
        mass = dict.fromkeys(labels, 0.0)
        for token, logprob in alternatives:
            lab = _token_label(token, labels)
            if lab is not None:
                mass[lab] += math.exp(logprob)
        total = sum(mass.values())
        return tuple(mass[lab] / total for lab in labels) if total > 0 else None
    return None


def make_choice(
    labels: Sequence[str], label: str | None, probabilities: Sequence[float] | None, answer: str = ""
) -> Choice:
    """The ``Choice`` of a reply: the chosen index, the probabilities and a ranking that starts
    with the choice (the rest by probability; only the choice when there are no probabilities).
    Without a label, the most probable option when there are probabilities, else None."""
    probs = tuple(float(p) for p in probabilities) if probabilities else ()
    index = list(labels).index(label) if label is not None else None
    if index is None and probs:
        index = max(range(len(probs)), key=lambda i: (probs[i], -i))
    if index is None:
        return Choice(None, answer, probs)
    rest = (
        sorted((i for i in range(len(labels)) if i != index), key=lambda i: (-probs[i], i)) if probs else []
    )
    return Choice(index, answer, probs, (index, *rest))
