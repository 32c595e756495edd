"""A toy perception backend serving the reasoner role, registered with one call: it stops once the
memory holds two views and always answers the first option."""

from __future__ import annotations

from fasteqa.perception.registry import register_backend
from fasteqa.records import AnswerResult, StopDecision


class FirstOptionReasoner:
    @classmethod
    def from_config(cls, config, *, settings, cache, fallback_parser):
        return cls()

    def should_stop(self, question, parsed, memory, current=None):
        return StopDecision(len(memory) >= 2, f"{len(memory)} views in memory")

    def answer(self, question, parsed, memory, chain_of_thought=True):
        return AnswerResult("A" if question.choices else "a sofa", reasoning="the first option, always")


register_backend("first-option", "toy_perception:FirstOptionReasoner", ("reasoner",), replace=True)
