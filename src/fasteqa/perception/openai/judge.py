"""The judge role of the ``openai`` backend: LLM-Match ratings with the packaged ``judge`` prompt,
``judge_prompt_file``, or another prompt (``with_prompt``: ``fasteqa judge --prompt``).
``OpenAIBackend`` inherits it."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

from fasteqa.errors import ConfigError
from fasteqa.perception.shared import prompts


class OpenAIJudge:
    """``Judge`` methods of ``OpenAIBackend`` (a mixin of it: not used alone)."""

    @property
    def judge_prompt(self) -> tuple[str, str]:
        """(name, text) of the judge prompt this backend uses: ``judge_prompt_file`` or the
        packaged ``judge`` template (``default``)."""
        path = self.config.judge_prompt_file
        if not path:
            return "default", prompts.load("judge")
        try:
            with open(path, encoding="utf-8") as f:
                return os.path.basename(path), f.read()
        except OSError as e:
            raise ConfigError(f"cannot read judge_prompt_file {path!r}: {e}") from e

    def with_prompt(self, template: str) -> _PromptedJudge:
        """A judge over this backend's client that uses ``template`` as its prompt."""
        return _PromptedJudge(self, template)

    def score(self, question: str, answer: str, prediction: str, extra_answers: Sequence[str] = ()) -> int:
        """LLM-Match σ in 1..5 (judge role); ModelResponseError when no rating can be read."""
        name, template = self.judge_prompt
        return self.score_with(template, name, question, answer, prediction, extra_answers)

    def score_with(
        self,
        template: str,
        name: str,
        question: str,
        answer: str,
        prediction: str,
        extra_answers: Sequence[str] = (),
    ) -> int:
        """σ in 1..5 from the reply to ``template`` filled with the question and the answers."""
        fields = {
            "question": question,
            "answer": answer,
            "extra_answers": "; ".join(extra_answers) or "(none)",
            "prediction": prediction or "(no answer)",
        }
        reply = self._ask("judge", prompts.render_text(template, name=name, **fields))
        if self._refused(reply):
            self._raise_refusal("judge", reply)
        sigma = prompts.parse_score(reply.text)
        if sigma is None:
            raise self._fail("judge", "unreadable", f"no 1..5 score in reply {reply.text[-120:]!r}")
        return sigma


class _PromptedJudge:
    """The judge role of an ``OpenAIBackend`` with another prompt (``fasteqa judge --prompt``)."""

    def __init__(self, backend: Any, template: str):  # an OpenAIBackend
        self.backend, self.template = backend, template

    @property
    def judge_prompt(self) -> tuple[str, str]:
        return "custom", self.template

    def score(self, question: str, answer: str, prediction: str, extra_answers: Sequence[str] = ()) -> int:
        b = self.backend
        return b.score_with(self.template, "judge prompt", question, answer, prediction, extra_answers)
