"""Prompt sets: which wording of the templates the model backends use (``perception.prompt_set``).

``default`` is the packaged ``fasteqa/prompts/*.txt``. ``reference`` is written from the paper's
description and the intent of its public code: the parser guesses the rooms of vague questions
and shows five examples (multiple choice, open and multi-target comparison questions); the room,
relevance, stop and answer prompts are worded after the paper. A set other than ``default`` is a
folder ``fasteqa/prompts/<set>/`` holding the templates it rewords; every other template (the
judge's, the JSON retry) is the default one. ``static-first`` is the default wording of the
caption prompts (text-only endpoints) with the part that stays the same within an episode first
(instructions, question, choices, targets) and the views' descriptions last, so that a server's
prompt cache (llama.cpp, vLLM) reuses the start of one request in the next. Every set fills the
same fields.

Multi-target comparison questions (parsed type ``comparison`` with two or more targets) get the
``compare_targets`` line in their answer prompt: compare the first target with each other one.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from importlib import resources

from fasteqa.errors import ConfigError
from fasteqa.perception.shared import prompts
from fasteqa.records import MemoryItem
from fasteqa.types import EpisodeTask, ParsedQuestion

PROMPT_SETS = ("default", "reference", "static-first")


def check_prompt_set(name: object) -> str:
    """``name`` when it is a known prompt set; ConfigError listing the valid ones otherwise."""
    if not isinstance(name, str) or name not in PROMPT_SETS:
        raise ConfigError(f"unknown perception.prompt_set {name!r}; valid: {', '.join(PROMPT_SETS)}")
    return name


def is_multi_target_comparison(parsed: ParsedQuestion) -> bool:
    """A question that compares two or more targets ("Is the bed in the master bedroom bigger than
    the bed in the guest bedroom?"); the kind comes from the parse, since the agent never sees the
    benchmark's category."""
    return parsed.question_type == "comparison" and len(parsed.targets) >= 2


@dataclass(frozen=True)
class PromptSet:
    """The templates of one prompt set (see the module docstring)."""

    name: str = "default"

    def __post_init__(self) -> None:
        check_prompt_set(self.name)

    def own_templates(self) -> tuple[str, ...]:
        """The templates this set rewords (all of them for ``default``), sorted."""
        return prompts.template_names() if self.name == "default" else tuple(sorted(_own_texts(self.name)))

    def load(self, template: str) -> str:
        """The text of ``template`` in this set (the default text where the set has none)."""
        if self.name != "default":
            text = _own_texts(self.name).get(template)
            if text is not None:
                return text
        return prompts.load(template)

    def render(self, template: str, **fields: object) -> str:
        """Render ``template`` of this set (``prompts.render_text``: missing fields are an error)."""
        return prompts.render_text(self.load(template), name=f"{self.name}/{template}", **fields)

    def hashes(self) -> dict[str, str]:
        """sha256 (hex) of the text of every template as this set uses it, for config.json."""
        return {n: hashlib.sha256(self.load(n).encode("utf-8")).hexdigest() for n in prompts.template_names()}

    def reasoner_fields(
        self,
        question: EpisodeTask,
        parsed: ParsedQuestion,
        memory: Sequence[MemoryItem],
        current: bool = False,
    ) -> dict[str, object]:
        """``prompts.reasoner_fields`` plus this set's comparison line for multi-target
        comparison questions."""
        line = ""
        if is_multi_target_comparison(parsed):
            first, *others = (t.text for t in parsed.targets)
            line = self.render("compare_targets", first=first, others="; ".join(others)).strip()
        return prompts.reasoner_fields(question, parsed, memory, current, comparison=line)


@cache
def _own_texts(name: str) -> dict[str, str]:
    """Template name -> text of the templates in ``prompts/<name>/`` (read once)."""
    folder = resources.files(prompts.PACKAGE).joinpath(name)
    return {p.name[:-4]: p.read_text(encoding="utf-8") for p in folder.iterdir() if p.name.endswith(".txt")}
