"""Views as text, for roles served by a text-only model (OpenEQA's "Socratic" setting).

A text-only endpoint (``perception.openai.vision`` false) cannot see the views, so its roles read
their captions instead: the ``captioner`` role's short description of each view. The agent
captions each view once, when it is sensed (``Perception.described``: ``Observation.caption``),
and the memory keeps the captioned copy; a view that reaches a role without a caption (a direct
call, ``check_perception``) is captioned by the captioner the factory gave the backend.

The text prompts are the image prompts' ``*_text`` variants (``prompts/*_text.txt``): the same
question and reply format, with ``{caption}`` (one view) or ``{view_descriptions}`` (the memory
views, and the current view) where the images were.
"""

from __future__ import annotations

from collections.abc import Sequence

from fasteqa.errors import ConfigError
from fasteqa.perception.base import Captioner
from fasteqa.perception.shared.prompts import kept_for
from fasteqa.records import MemoryItem
from fasteqa.types import Observation, ParsedQuestion


def text_prompt(name: str) -> str:
    """The name of the caption variant of the image prompt ``name`` (``stop`` -> ``stop_text``)."""
    return f"{name}_text"


class CaptionSource:
    """Where a text-only backend gets a view's caption: the view's own (``Observation.caption``),
    else its captioner (``use_captioner``)."""

    def __init__(self, owner: str):
        self.owner = owner
        self.captioner: Captioner | None = None

    def caption_of(self, obs: Observation) -> str:
        if obs.caption is not None:
            return obs.caption
        if self.captioner is None:
            raise ConfigError(
                f"{self.owner} is text-only (vision false) and got a view without a caption, but no "
                "captioner: set perception.captioner (e.g. semantic or hf)"
            )
        return self.captioner.caption(obs)


def view_descriptions(
    memory: Sequence[MemoryItem],
    parsed: ParsedQuestion,
    captions: CaptionSource,
    current: Observation | None = None,
) -> str:
    """One paragraph per view, in the order the image prompts attach the images: each memory
    view with what it was kept for and its caption, then the current view's."""
    lines = []
    for i, item in enumerate(memory):
        what = kept_for(item, parsed)
        text = _one_line(captions.caption_of(item.observation))
        lines.append(f"View {i + 1}, kept for '{what}' (step {item.step}): {text}")
    if current is not None:
        text = _one_line(captions.caption_of(current))
        lines.append(f"View {len(memory) + 1}, the robot's current view: {text}")
    return "\n".join(lines) if lines else "(no views were kept)"


def _one_line(text: str) -> str:
    return " ".join(text.split()) or "(no description)"
