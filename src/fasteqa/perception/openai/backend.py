"""The ``openai`` backend: any OpenAI-compatible chat-completions server (GPT-4o, vLLM, llama.cpp
server, Ollama) serving the parser, room classifier, question relevance, reasoner and judge roles.

Target relevance and the room heatmap are not served: a chat model gives neither a calibrated
image-text similarity nor a dense map (use ``hf`` or ``semantic`` for those roles).

Behaviour at the boundary (documented contract):
- The API key is read from the environment variable ``OpenAIConfig.api_key_env`` when the client is
  first needed. It is passed to the client only: never logged, cached, put in error messages
  (scrubbed) or in the config (which holds the variable's name).
- Transient failures are retried by the client itself (``max_retries``; each request's timeout is
  ``timeout_s``, or with the pre-flight's ``measured_speed`` one derived from the tokens it may
  produce, never below ``timeout_s``: ``ChatClient.request_timeout_s``); malformed, HTML and empty
  bodies are asked for again as often. Whatever still fails surfaces as ``ModelResponseError``,
  chained, naming the role, the model (and the id the server reported), the server actually used
  (``base_url``, else ``$OPENAI_BASE_URL``) and the kind of failure (timeout, connection, http N,
  malformed, html, empty, refusal, unreadable).
- The parser and the room classifier ask for structured outputs (``json_schema``: the parser's
  schema needs at least one target, rooms come from the vocabulary). A 400 reply that names the
  response format turns structured outputs off for this backend (``json_object`` is asked for
  instead), a second one turns JSON mode off; a 400 naming logprobs turns logprobs off; the request
  is sent again each time. A 400 that names none of them (a context overflow, ...) is an error of
  that call and turns nothing off. Every fallback is counted per role (``usage.fallbacks``).
- Each reply's served model id (``response.model``) is counted per role (``usage.served``) and
  names the parser's ``ParsedQuestion.source``.
- Parser: a malformed, HTML or empty body (after its retries) goes to the lexical parser;
  malformed JSON in the reply text is repaired (code fences, first ``{...}``), then re-asked once, then the
  lexical parser answers (``ParsedQuestion.source == "fallback"``); a refusal goes straight to the
  lexical parser. Every other role raises ``ModelResponseError`` on a refusal. A stop decision or
  final answer that the reply's last line does not give is read by a short follow-up, its
  log-probabilities, ... (``decisions``, ``readable_decisions``); without that, an unreadable stop
  means "continue" and an unreadable answer is ``""`` with the raw reply.
- p("yes") comes from the first token's top_logprobs (yes-like vs no-like mass) when the server
  returns them, else from the parsed reply (1.0 / 0.0); ``p_yes_source`` counts which was used.
- Captioner: the ``caption`` prompt with the view; only on an endpoint with vision.
- A text-only endpoint (``vision`` false) sends no image: room classification, p("yes"), stop
  and answer use the ``*_text`` prompts with the views' captions (``captions``); with
  ``joint_view`` one structured request per view serves the room classifier, target and question
  relevance (``view``).
"""

from __future__ import annotations

import logging
from collections import Counter
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from fasteqa.errors import ConfigError, ModelResponseError
from fasteqa.perception.base import Captioner, RoomDetection
from fasteqa.perception.cache import ResponseCache
from fasteqa.perception.lexical.lexicon import yes_no
from fasteqa.perception.lexical.parser import ParserFallback
from fasteqa.perception.openai import decisions, view
from fasteqa.perception.openai.chat import BODY_FAILURES, ChatClient, ChatReply, OpenAIConfig
from fasteqa.perception.openai.judge import OpenAIJudge
from fasteqa.perception.openai.reasoner import OpenAIReasoner
from fasteqa.perception.shared import prompts
from fasteqa.perception.shared.captions import CaptionSource, text_prompt, view_descriptions
from fasteqa.perception.shared.prompt_sets import PromptSet
from fasteqa.types import Observation, ParsedQuestion

if TYPE_CHECKING:
    from fasteqa.perception.config import PerceptionConfig

__all__ = ["ChatReply", "OpenAIBackend", "OpenAIConfig"]

log = logging.getLogger(__name__)


class OpenAIBackend(OpenAIReasoner, OpenAIJudge, ChatClient):
    """Parser, room classifier, question relevance, reasoner and judge over chat completions."""

    def __init__(
        self,
        config: OpenAIConfig,
        cache: ResponseCache | None = None,
        fallback_parser=None,
        prompt_set: str = "default",
    ):
        super().__init__(config, cache)
        self.prompts = PromptSet(prompt_set)
        self.p_yes_source: Counter = Counter()  # "logprobs" / "text"
        self._fallback = ParserFallback(fallback_parser, config.room_vocabulary)
        self._captions = CaptionSource(f"the openai endpoint {config.model!r}")

    @classmethod
    def from_config(
        cls,
        config: PerceptionConfig,
        *,
        settings: OpenAIConfig,
        cache: ResponseCache | None = None,
        fallback_parser=None,
    ) -> OpenAIBackend:
        """The registry's constructor convention (``settings`` is ``config.openai``; the prompts are
        ``config.prompt_set``'s)."""
        return cls(settings, cache=cache, fallback_parser=fallback_parser, prompt_set=config.prompt_set)

    def for_role(self, role: str) -> object:
        """The object serving ``role``: this backend, or for a role with endpoint overrides
        (``OpenAIConfig.roles``) a separate backend with its own client (made once); for target
        relevance and the room heatmap of a text-only endpoint, ``text.CaptionRelevance``; for
        the chooser, ``chooser.OpenAIChooser`` over the role's endpoint."""
        if role == "chooser":
            if "_chooser" not in self.__dict__:
                from fasteqa.perception.openai.chooser import OpenAIChooser

                self._chooser = OpenAIChooser(self._endpoint(role))
            return self._chooser
        if role in ("target_relevance", "room_heatmap"):
            from fasteqa.perception.openai.text import CaptionRelevance

            relevance = self.__dict__.setdefault("_relevance", {})
            if role not in relevance:
                backend = self._endpoint(role)
                if backend.config.vision:
                    raise ConfigError(
                        f"the openai backend serves {role} only from captions "
                        "(perception.openai.vision=false); with images use hf or semantic"
                    )
                relevance[role] = CaptionRelevance(backend)
            return relevance[role]
        return self._endpoint(role)

    def _endpoint(self, role: str) -> OpenAIBackend:
        """This backend, or the separate one of a role with endpoint overrides."""
        if role not in self.config.roles:
            return self
        per_role = self.__dict__.setdefault("_per_role", {})
        if role not in per_role:
            per_role[role] = OpenAIBackend(
                self.config.for_role(role),
                cache=self.cache,
                fallback_parser=self._fallback.parser,
                prompt_set=self.prompts.name,
            )
            per_role[role]._captions.captioner = self._captions.captioner
        return per_role[role]

    @property
    def captioner(self) -> Captioner | None:
        """The captioner given by ``use_captioner`` (None until then)."""
        return self._captions.captioner

    def use_captioner(self, captioner: Captioner) -> None:
        """The captioner of views that reach a text-only role without a caption (also for the
        per-role backends)."""
        self._captions.captioner = captioner
        for backend in self.__dict__.get("_per_role", {}).values():
            if backend is not captioner:
                backend._captions.captioner = captioner

    def __repr__(self) -> str:
        return f"OpenAIBackend(model={self.config.model!r}, base_url={self.config.base_url!r})"

    def _ask(self, role: str, prompt: str, images: Sequence[np.ndarray] = (), **kw) -> ChatReply:
        content, hashes = self._content(prompt, images)
        return self.chat(role, [{"role": "user", "content": content}], hashes, **kw)

    @staticmethod
    def _refused(reply: ChatReply) -> bool:
        return bool(reply.refusal) or prompts.is_refusal(reply.text)

    def _raise_refusal(self, role: str, reply: ChatReply) -> None:
        said = (reply.refusal or reply.text).strip()[:160]
        raise self._fail(role, "refusal", f"the model refused: {said!r}")


    # ------------------------------------------------------------------ parser

    def parse(self, question: str, choices: Sequence[str] | None = None) -> ParsedQuestion:
        """Targets, rooms and type from the model's JSON; repair, re-ask once, then lexical."""
        vocab = self.config.room_vocabulary
        prompt = self.prompts.render("parse_question", **prompts.parser_fields(question, choices, vocab))
        messages: list[dict] = [{"role": "user", "content": prompt}]
        for attempt in range(2):
            try:
                reply = self.chat("parser", messages, json_mode=True, schema=prompts.parser_schema(vocab))
            except ModelResponseError as e:
                if e.kind not in BODY_FAILURES:  # the server is down or refuses: not the parser's
                    raise
                log.warning("%s; the lexical parser answers", e)
                break
            if self._refused(reply):
                break
            obj = prompts.extract_json_object(reply.text)
            if obj is not None:
                try:
                    source = reply.served_model or self.config.model
                    return prompts.parsed_question_from_json(obj, vocab, source=source)
                except ValueError as e:
                    log.debug("parser reply unusable (%s)", e)
            if attempt == 0:
                messages += [
                    {"role": "assistant", "content": reply.text},
                    {"role": "user", "content": self.prompts.render("json_retry")},
                ]
        self.note_fallback("parser", "parser")
        return self._fallback.parse(question, choices)

    # ------------------------------------------------------------------ per-step roles

    def caption(self, obs: Observation) -> str:
        """A short description of the view (captioner role; needs an endpoint with vision)."""
        if not self.config.vision:
            raise ConfigError(
                f"the openai endpoint {self.config.model!r} is text-only (vision false) and cannot "
                "caption views: set perception.captioner to semantic or hf"
            )
        reply = self._ask("captioner", self.prompts.render("caption"), [obs.rgb])
        if self._refused(reply):
            self._raise_refusal("captioner", reply)
        if not reply.text.strip():
            raise self._fail("captioner", "unreadable", "the reply holds no caption")
        return " ".join(reply.text.split())

    def _view_prompt(self, name: str, obs: Observation, **fields) -> tuple[str, list[np.ndarray]]:
        """The prompt about one view and its images: the view itself, or on a text-only
        endpoint the caption variant of the prompt with the view's caption and no image."""
        if self.config.vision:
            return self.prompts.render(name, **fields), [obs.rgb]
        caption = self._captions.caption_of(obs)
        return self.prompts.render(text_prompt(name), caption=caption, **fields), []

    def _memory_prompt(
        self, name: str, fields: dict, parsed: ParsedQuestion, memory, current=None
    ) -> tuple[str, list[np.ndarray]]:
        """The stop or answer prompt and its images (memory views, then the current view), or
        on a text-only endpoint its caption variant with the views' captions."""
        if self.config.vision:
            images = [m.observation.rgb for m in memory] + ([current.rgb] if current is not None else [])
            return self.prompts.render(name, **fields), images
        views = view_descriptions(memory, parsed, self._captions, current)
        return self.prompts.render(text_prompt(name), view_descriptions=views, **fields), []

    def classify(self, obs: Observation, vocabulary: Sequence[str]) -> list[RoomDetection]:
        """Room types from ``vocabulary`` named in the JSON reply (or, failing JSON, in the text)."""
        prompt, images = self._view_prompt("classify_room", obs, rooms=", ".join(vocabulary))
        reply = self._ask(
            "room_classifier", prompt, images, json_mode=True, schema=prompts.rooms_schema(vocabulary)
        )
        if self._refused(reply):
            self._raise_refusal("room_classifier", reply)
        obj = prompts.extract_json_object(reply.text)
        named = obj.get("rooms") if obj is not None else None
        if not isinstance(named, list):
            named = prompts.vocabulary_mentions(reply.text, vocabulary)
        return self._rooms_named(named, vocabulary)

    @staticmethod
    def _rooms_named(named: Sequence, vocabulary: Sequence[str]) -> list[RoomDetection]:
        """The room types of ``vocabulary`` in ``named``, once each, in order."""
        by_norm = {v.lower(): v for v in vocabulary}
        out: list[RoomDetection] = []
        for r in named:
            v = by_norm.get(str(r).strip().lower())
            if v is not None and all(d.room != v for d in out):
                out.append(RoomDetection(v, 1.0))
        return out

    def senses_jointly(self, target_relevance: object, question_relevance: object) -> bool:
        """Whether one request per view serves this room classifier, ``target_relevance`` and
        ``question_relevance`` (``joint_view`` on a text-only endpoint serving all three)."""
        from fasteqa.perception.openai.text import CaptionRelevance

        return (
            self.config.joint_view
            and not self.config.vision
            and question_relevance is self
            and isinstance(target_relevance, CaptionRelevance)
            and target_relevance.backend is self
        )

    def sense_view(
        self, obs: Observation, vocabulary: Sequence[str], targets: Sequence[str], question: str
    ) -> tuple[list[RoomDetection], list[float], float]:
        """(rooms in view, p("yes") per target, p("yes") for the question) from one structured
        request (``view``); a reply that cannot be read is served by the separate requests
        (counted as ``joint_view_split``)."""
        fields = view.view_fields(vocabulary, targets, question, self._captions.caption_of(obs))
        reply = self._ask(
            "room_classifier", self.prompts.render("view_text", **fields), json_mode=True,
            schema=view.view_schema(vocabulary, len(targets)), logprobs=True,
            max_tokens=view.view_max_tokens(len(targets)),
        )
        obj = None if self._refused(reply) else prompts.extract_json_object(reply.text)
        read = view.read_view(obj, len(targets)) if obj is not None else None
        if read is None:
            self.note_fallback("room_classifier", "joint_view_split")
            from fasteqa.perception.openai.text import CaptionRelevance

            rooms = self.classify(obs, vocabulary)
            return rooms, list(CaptionRelevance(self).score(obs, targets)), self.p_yes(obs, question)
        named, target_yes, question_yes = read
        said = [*target_yes, question_yes]
        probs = decisions.yes_positions(reply.top_logprobs)
        if len(probs) == len(said) and all((p >= 0.5) == y for p, y in zip(probs, said, strict=True)):
            with self._lock:
                self.p_yes_source["logprobs"] += len(said)
        else:
            probs = [1.0 if y else 0.0 for y in said]
            with self._lock:
                self.p_yes_source["text"] += len(said)
                self.usage.fallback("room_classifier", "p_yes_text")
        return self._rooms_named(named, vocabulary), probs[:-1], probs[-1]

    def p_yes(self, obs: Observation, question: str) -> float:
        """p("yes") that the view suffices to answer ``question`` (see the module docstring)."""
        return self.yes_probability("question_relevance", "question_relevance", obs, question=question)

    def yes_probability(self, role: str, name: str, obs: Observation, **fields) -> float:
        """p("yes") of the reply to prompt ``name`` about the view ``obs``: from the logprobs,
        else from the Yes/No text (counted as ``p_yes_text``)."""
        prompt, images = self._view_prompt(name, obs, **fields)
        reply = self._ask(role, prompt, images, logprobs=True, max_tokens=2)
        p = prompts.yes_probability(reply.top_logprobs)
        if p is not None:
            with self._lock:
                self.p_yes_source["logprobs"] += 1
            return p
        if self._refused(reply):
            self._raise_refusal(role, reply)
        said = yes_no(reply.text, reply=True)
        if said is None:
            raise self._fail(role, "unreadable", f"expected Yes or No, got {reply.text[:80]!r}")
        with self._lock:
            self.p_yes_source["text"] += 1
            self.usage.fallback(role, "p_yes_text")
        return 1.0 if said else 0.0
