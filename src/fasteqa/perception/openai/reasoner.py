"""The reasoner role of the ``openai`` backend: the stop check and the final answer over the memory
views (or their captions on a text-only endpoint), each decision read from the reply's fixed last
line, else by a short follow-up in the same conversation, its log-probabilities, ...
(``decisions``; ``OpenAIConfig.readable_decisions``). ``OpenAIBackend`` inherits it: the methods
use the backend's client, prompts, usage and locks."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fasteqa.perception.openai import decisions
from fasteqa.perception.openai.chat import ChatReply
from fasteqa.perception.shared import prompts
from fasteqa.records import AnswerResult, MemoryItem, StopDecision
from fasteqa.types import EpisodeTask, Observation, ParsedQuestion


class OpenAIReasoner:
    """``Reasoner`` methods of ``OpenAIBackend`` (a mixin of it: not used alone)."""

    def should_stop(
        self,
        question: EpisodeTask,
        parsed: ParsedQuestion,
        memory: Sequence[MemoryItem],
        current: Observation | None = None,
    ) -> StopDecision:
        """Stop when the final line says "Stop: yes"; unreadable: read by a follow-up
        (``decisions``), else continue (counted)."""
        memory = self._capped(memory, 1 if current is not None else 0)
        fields = self.prompts.reasoner_fields(question, parsed, memory, current is not None)
        brief = self.config.stop_max_tokens
        if brief is not None:  # a bounded reasoning, the verdict in the same fixed last line
            fields["max_words"] = max(10, int(brief * 0.6))
        name = "stop" if brief is None else "stop_brief"
        prompt, images = self._memory_prompt(name, fields, parsed, memory, current)
        asked = self._messages(prompt, images)
        reply = self.chat("reasoner", *asked, max_tokens=brief)
        if self._refused(reply):
            self._raise_refusal("reasoner", reply)
        decision = prompts.parse_stop(reply.text)
        if decision is None:
            self.note_fallback("reasoner", "unread_stop")
            if self.config.readable_decisions:
                decision = self._follow_up_stop(asked, reply.text)
        return StopDecision(stop=bool(decision), reasoning=reply.text.strip())

    def _messages(self, prompt: str, images: Sequence[np.ndarray]) -> tuple[list[dict], list[str]]:
        """(messages, image hashes) of a one-prompt request."""
        content, hashes = self._content(prompt, images)
        return [{"role": "user", "content": content}], hashes

    def _follow_up(self, asked: tuple[list[dict], list[str]], said: str, prompt: str, **kw) -> ChatReply:
        """A short follow-up to the reasoner's reply ``said`` to ``asked`` (same conversation, so
        a prompt cache reuses it)."""
        messages, hashes = asked
        turn = [{"role": "assistant", "content": said}, {"role": "user", "content": prompt}]
        limit = self.config.follow_up_max_tokens
        return self.chat("reasoner", messages + turn, hashes, max_tokens=limit, **kw)

    def _follow_up_stop(self, asked, said: str) -> bool | None:
        reply = self._follow_up(
            asked, said, self.prompts.render("stop_follow_up"), json_mode=True,
            schema=decisions.STOP_SCHEMA, logprobs=True,
        )
        verdict = None if self._refused(reply) else decisions.stop_in_reply(reply.text)
        if verdict is not None:
            self.note_fallback("reasoner", "stop_follow_up")
            return verdict
        p = decisions.yes_from_logprobs(reply.top_logprobs)
        if p is not None:
            self.note_fallback("reasoner", "stop_logprobs")
            return p >= 0.5
        return None

    def answer(
        self,
        question: EpisodeTask,
        parsed: ParsedQuestion,
        memory: Sequence[MemoryItem],
        chain_of_thought: bool = True,
    ) -> AnswerResult:
        """A letter (multiple choice) or phrase from the "Answer:" line; "" when unreadable."""
        memory = self._capped(memory, 0)
        fields = self.prompts.reasoner_fields(question, parsed, memory)
        name = "answer" if chain_of_thought else "answer_no_cot"
        prompt, images = self._memory_prompt(name, fields, parsed, memory)
        asked = self._messages(prompt, images)
        reply = self.chat("reasoner", *asked)
        if self._refused(reply):
            self._raise_refusal("reasoner", reply)
        value = prompts.parse_answer(reply.text, question)
        if question.choices is None and value is not None and not prompts.final_value(reply.text, "answer"):
            value = None if self.config.readable_decisions else value  # a last line is no answer line
        if value is None:
            self.note_fallback("reasoner", "unread_answer")
            if self.config.readable_decisions:
                value = self._follow_up_answer(asked, reply.text, question)
        reasoning = reply.text.strip() if chain_of_thought else ""
        return AnswerResult(answer=value or "", reasoning=reasoning, raw=reply.text)

    def _follow_up_answer(self, asked, said: str, question: EpisodeTask) -> str:
        """The answer of a reply that gives none (``decisions``); never empty."""
        if not question.choices:
            prompt = self.prompts.render("answer_follow_up_open", question=question.question)
            reply = self._follow_up(asked, said, prompt)
            value = None if self._refused(reply) else decisions.short_answer(reply.text)
            if value is not None:
                self.note_fallback("reasoner", "answer_follow_up")
                return value
            self.note_fallback("reasoner", "answer_last_line")
            return decisions.short_answer("\n".join(reversed(said.strip().splitlines()))) or "unknown"
        letters = decisions.letters_of(question)
        prompt = self.prompts.render(
            "answer_follow_up", choices=prompts.choices_text(question.choices),
            answer_format=prompts.answer_format(question),
        )
        reply = self._follow_up(
            asked, said, prompt, json_mode=True, schema=decisions.choice_schema(letters), logprobs=True
        )
        text = "" if self._refused(reply) else reply.text
        for kind, read in (
            ("answer_follow_up", lambda: decisions.choice_in_reply(text, question)),
            ("answer_logprobs", lambda: decisions.letter_from_logprobs(reply.top_logprobs, letters)),
            ("answer_mentioned", lambda: decisions.mentioned_choice(said, question)),
            ("answer_first_choice", lambda: letters[0]),
        ):
            value = read()
            if value is not None:
                self.note_fallback("reasoner", kind)
                return value
        raise AssertionError("unreachable: the first choice is always there")

    def _capped(self, memory: Sequence[MemoryItem], extra: int) -> list[MemoryItem]:
        """The memory views that fit ``max_images_per_request`` beside ``extra`` other images: the
        lowest scores are dropped first (of equal scores the later view), the rest keep their
        order; the number dropped is counted (``images_dropped``). A text-only endpoint sends no
        image and keeps every view."""
        cap = self.config.max_images_per_request
        memory = list(memory)
        if cap is None or not self.config.vision or len(memory) + extra <= cap:
            return memory
        room = max(cap - extra, 0)
        ranked = sorted(range(len(memory)), key=lambda i: (-memory[i].score, memory[i].step, i))
        keep = set(ranked[:room])
        dropped = len(memory) - len(keep)
        with self._lock:
            self.fallbacks["images_dropped"] += dropped
            self.usage.fallback("reasoner", "images_dropped", dropped)
        return [m for i, m in enumerate(memory) if i in keep]
