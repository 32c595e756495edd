"""The ``openai`` backend: any OpenAI-compatible chat-completions server (GPT-4o, vLLM, llama.cpp
server, Ollama) serving the parser, room classifier, question relevance, reasoner and judge roles.

Target relevance and the room heatmap are not served: a chat model gives neither a calibrated
image-text similarity nor a dense map (use ``hf`` or ``semantic`` for those roles).

Behaviour at the boundary (documented contract):
- The API key is read from the environment variable ``OpenAIConfig.api_key_env`` when the client is
  first needed. It is passed to the client only: never logged, cached, put in error messages
  (scrubbed) or in the config (which holds the variable's name).
- Transient failures are retried by the client itself (``max_retries``, ``timeout_s``); whatever
  still fails (``openai.OpenAIError``) surfaces as ``ModelResponseError``, chained.
- A 400 reply to a request that used JSON mode or logprobs turns that feature off for this backend
  and the request is sent once more without it (servers that do not support them).
- Parser: malformed JSON is repaired (code fences, first ``{...}``), then re-asked once, then the
  lexical parser answers (``ParsedQuestion.source == "fallback"``); a refusal goes straight to the
  lexical parser. Every other role raises ``ModelResponseError`` on a refusal. An unreadable stop
  decision means "continue"; an unreadable final answer is returned as ``""`` with the raw reply.
- p("yes") comes from the first token's top_logprobs (yes-like vs no-like mass) when the server
  returns them, else from the parsed reply (1.0 / 0.0); ``p_yes_source`` counts which was used.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import re
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from fasteqa.config import check_choice, check_positive, check_range
from fasteqa.errors import BackendNotInstalled, ConfigError, ModelResponseError
from fasteqa.perception import prompts
from fasteqa.perception.base import DEFAULT_ROOM_VOCABULARY, RoomDetection, Usage
from fasteqa.perception.cache import ResponseCache
from fasteqa.perception.images import data_url, image_hash, resize_max_side
from fasteqa.types import AnswerResult, MemoryItem, Observation, ParsedQuestion, Question, StopDecision

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class OpenAIConfig:
    """An OpenAI-compatible chat-completions endpoint and how to call it."""

    model: str = "gpt-4o"
    """Model name as the server knows it (``gpt-4o``, a vLLM ``--served-model-name``, ...)."""
    base_url: str | None = None
    """Server URL ending in ``/v1``; None = the OpenAI API."""
    api_key_env: str = "OPENAI_API_KEY"
    """Name of the environment variable holding the API key (the key itself is never stored).
    When it is unset and ``base_url`` is given, a placeholder key is sent (local servers)."""
    timeout_s: float = 60.0
    """Per-request timeout of the client, seconds."""
    max_retries: int = 3
    """Retries of the client on 408/409/429/5xx and connection errors (with its back-off)."""
    temperature: float = 0.0
    """Sampling temperature (0 = greedy, for reproducible runs)."""
    seed: int | None = 0
    """Sampling seed sent to the server; None sends none."""
    max_tokens: int = 512
    """Completion token limit of the reasoning roles (stop, answer, judge, parser)."""
    max_image_side_px: int = 512
    """Images are downscaled so that their longer side is at most this many pixels."""
    image_format: str = "jpeg"
    """Encoding of the base64 data URLs: ``jpeg`` or ``png``."""
    image_detail: str = "auto"
    """OpenAI image ``detail`` hint: ``auto``, ``low`` or ``high`` (other servers ignore it)."""
    json_mode: bool = True
    """Ask for ``response_format={"type": "json_object"}`` where a JSON reply is expected."""
    logprobs: bool = True
    """Ask for logprobs in the p("yes") role."""
    top_logprobs: int = 10
    """Alternatives per token requested with logprobs (OpenAI allows at most 20)."""
    room_vocabulary: tuple[str, ...] = DEFAULT_ROOM_VOCABULARY
    """Room types the parser may name as relevant rooms R."""
    judge_prompt_file: str | None = None
    """A user-supplied judge prompt (fields ``{question}``, ``{answer}``, ``{extra_answers}``,
    ``{prediction}``); None = the packaged ``judge`` prompt."""

    def __post_init__(self) -> None:
        if not self.model:
            raise ConfigError("openai.model must be a non-empty model name")
        if not self.api_key_env or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", self.api_key_env):
            raise ConfigError(
                f"openai.api_key_env must name an environment variable, got {self.api_key_env!r}"
            )
        if self.base_url is not None and not re.match(r"^https?://", self.base_url):
            raise ConfigError(f"openai.base_url must start with http:// or https://, got {self.base_url!r}")
        check_positive("openai.timeout_s", self.timeout_s)
        if not isinstance(self.max_retries, int) or self.max_retries < 0:
            raise ConfigError(f"openai.max_retries must be an int >= 0, got {self.max_retries!r}")
        check_range("openai.temperature", self.temperature, 0.0, 2.0)
        check_positive("openai.max_tokens", self.max_tokens)
        check_positive("openai.max_image_side_px", self.max_image_side_px)
        check_choice("openai.image_format", self.image_format, ("jpeg", "png"))
        check_choice("openai.image_detail", self.image_detail, ("auto", "low", "high"))
        check_range("openai.top_logprobs", self.top_logprobs, 1, 20)
        if not self.room_vocabulary:
            raise ConfigError("openai.room_vocabulary must not be empty")


@dataclass(frozen=True)
class ChatReply:
    """What is kept of one completion (also what the cache stores).

    top_logprobs: per generated token (first few), the (token, logprob) alternatives; None when
    the server returned no logprobs."""

    text: str
    refusal: str | None = None
    top_logprobs: tuple[tuple[tuple[str, float], ...], ...] | None = None
    prompt_tokens: int = 0
    completion_tokens: int = 0


class OpenAIBackend:
    """Parser, room classifier, question relevance, reasoner and judge over chat completions."""

    def __init__(self, config: OpenAIConfig, cache: ResponseCache | None = None, fallback_parser=None):
        self.config = config
        self.cache = cache
        self.usage = Usage()
        self.p_yes_source: Counter = Counter()  # "logprobs" / "text"
        self.fallbacks: Counter = Counter()  # "parser", "json_mode", "logprobs", "unread_stop", ...
        self._fallback_parser = fallback_parser
        self._client = None
        self._secret: str | None = None
        self._json_ok = config.json_mode
        self._logprobs_ok = config.logprobs

    def __repr__(self) -> str:
        return f"OpenAIBackend(model={self.config.model!r}, base_url={self.config.base_url!r})"

    # ------------------------------------------------------------------ transport

    def _get_client(self):
        if self._client is None:
            try:
                import openai
            except ImportError as e:
                raise BackendNotInstalled("openai", extra="openai") from e
            key = os.environ.get(self.config.api_key_env, "")
            if not key:
                if self.config.base_url is None:
                    raise ConfigError(f"environment variable {self.config.api_key_env} holds no API key")
                key = "no-key"
            self._secret = key
            self._client = openai.OpenAI(
                api_key=key,
                base_url=self.config.base_url,
                timeout=self.config.timeout_s,
                max_retries=self.config.max_retries,
            )
        return self._client

    def _scrub(self, text: str) -> str:
        return text.replace(self._secret, "***") if self._secret else text

    def _content(self, prompt: str, images: Sequence[np.ndarray]) -> tuple[object, list[str]]:
        """The user message content (plain text, or text + image parts) and the image hashes."""
        if not images:
            return prompt, []
        parts: list[dict] = [{"type": "text", "text": prompt}]
        hashes = []
        for rgb in images:
            small = resize_max_side(rgb, self.config.max_image_side_px)
            hashes.append(image_hash(small))
            url = data_url(small, self.config.image_format)
            parts.append({"type": "image_url", "image_url": {"url": url, "detail": self.config.image_detail}})
        return parts, hashes

    def chat(
        self,
        role: str,
        messages: list[dict],
        image_hashes: Sequence[str] = (),
        json_mode: bool = False,
        logprobs: bool = False,
        max_tokens: int | None = None,
    ) -> ChatReply:
        """One chat completion (or its cached copy), accounted under ``role``."""
        c = self.config
        params: dict[str, object] = {"temperature": c.temperature, "max_tokens": max_tokens or c.max_tokens}
        if c.seed is not None:
            params["seed"] = c.seed
        if json_mode and self._json_ok:
            params["response_format"] = {"type": "json_object"}
        if logprobs and self._logprobs_ok:
            params.update(logprobs=True, top_logprobs=c.top_logprobs)
        key = None
        if self.cache is not None:
            text_only = json.dumps([_strip_images(m) for m in messages], sort_keys=True, ensure_ascii=False)
            cache_params = dict(params, max_image_side_px=c.max_image_side_px, detail=c.image_detail)
            key = self.cache.key(role, c.model, text_only, image_hashes, cache_params)
            hit = self.cache.get(key)
            if hit is not None:
                self.usage.add(role, cached=True)
                log.debug("openai %s: cache hit", role)
                return _reply_from_json(hit)
        reply = self._request(role, messages, params)
        self.usage.add(role, reply.prompt_tokens, reply.completion_tokens)
        log.debug("openai %s: %d+%d tokens", role, reply.prompt_tokens, reply.completion_tokens)
        if key is not None:
            self.cache.put(key, _reply_to_json(reply), role=role, model=c.model)
        return reply

    def _request(self, role: str, messages: list[dict], params: dict) -> ChatReply:
        import openai

        client = self._get_client()
        try:
            try:
                resp = client.chat.completions.create(model=self.config.model, messages=messages, **params)
            except openai.BadRequestError as e:
                if not self._drop_optional(params, str(e)):
                    raise
                resp = client.chat.completions.create(model=self.config.model, messages=messages, **params)
        except openai.OpenAIError as e:
            msg = self._scrub(f"{role} request to {self.config.model!r} failed: {type(e).__name__}: {e}")
            raise ModelResponseError(msg) from e
        if not getattr(resp, "choices", None):
            raise ModelResponseError(f"{role}: the server returned no choices")
        choice = resp.choices[0]
        msg = choice.message
        top = None
        lp = getattr(choice, "logprobs", None)
        if lp is not None and getattr(lp, "content", None):
            top = tuple(
                tuple((a.token, float(a.logprob)) for a in (t.top_logprobs or [t])) for t in lp.content[:4]
            )
        usage = getattr(resp, "usage", None)
        return ChatReply(
            text=msg.content or "",
            refusal=getattr(msg, "refusal", None),
            top_logprobs=top,
            prompt_tokens=int(getattr(usage, "prompt_tokens", 0) or 0),
            completion_tokens=int(getattr(usage, "completion_tokens", 0) or 0),
        )

    def _drop_optional(self, params: dict, message: str) -> bool:
        """After a 400: turn off what the error names (JSON mode, logprobs; both if it names
        neither). True when something was dropped and the request is worth sending again."""
        msg = message.lower()
        names_json, names_lp = ("response_format" in msg or "json" in msg), "logprob" in msg
        dropped = False
        if "response_format" in params and (names_json or not names_lp):
            del params["response_format"]
            self._json_ok, dropped = False, True
            self.fallbacks["json_mode"] += 1
        if "logprobs" in params and (names_lp or not names_json):
            del params["logprobs"], params["top_logprobs"]
            self._logprobs_ok, dropped = False, True
            self.fallbacks["logprobs"] += 1
        return dropped

    def __getstate__(self) -> dict:
        # Pickled backends (process pools, Ray) travel without the client and the key; the
        # worker reads the key from its own environment when it first calls the server.
        state = dict(self.__dict__)
        state.update(_client=None, _secret=None)
        return state

    def _ask(self, role: str, prompt: str, images: Sequence[np.ndarray] = (), **kw) -> ChatReply:
        content, hashes = self._content(prompt, images)
        return self.chat(role, [{"role": "user", "content": content}], hashes, **kw)

    @staticmethod
    def _refused(reply: ChatReply) -> bool:
        return bool(reply.refusal) or prompts.is_refusal(reply.text)

    def _raise_refusal(self, role: str, reply: ChatReply) -> None:
        said = (reply.refusal or reply.text).strip()[:160]
        raise ModelResponseError(f"{role}: model {self.config.model!r} refused: {said!r}")

    # ------------------------------------------------------------------ parser

    def parse(self, question: str, choices: Sequence[str] | None = None) -> ParsedQuestion:
        """Targets, rooms and type from the model's JSON; repair, re-ask once, then lexical."""
        vocab = self.config.room_vocabulary
        prompt = prompts.render("parse_question", **prompts.parser_fields(question, choices, vocab))
        messages: list[dict] = [{"role": "user", "content": prompt}]
        for attempt in range(2):
            reply = self.chat("parser", messages, json_mode=True)
            if self._refused(reply):
                break
            obj = prompts.extract_json_object(reply.text)
            if obj is not None:
                try:
                    return prompts.parsed_question_from_json(obj, vocab, source=self.config.model)
                except ValueError as e:
                    log.debug("parser reply unusable (%s)", e)
            if attempt == 0:
                messages += [
                    {"role": "assistant", "content": reply.text},
                    {"role": "user", "content": prompts.render("json_retry")},
                ]
        self.fallbacks["parser"] += 1
        return replace(self._lexical().parse(question, choices), source="fallback")

    def _lexical(self):
        if self._fallback_parser is None:
            from fasteqa.perception.lexical import LexicalParser

            self._fallback_parser = LexicalParser(room_vocabulary=self.config.room_vocabulary)
        return self._fallback_parser

    # ------------------------------------------------------------------ per-step roles

    def classify(self, obs: Observation, vocabulary: Sequence[str]) -> list[RoomDetection]:
        """Room types from ``vocabulary`` named in the JSON reply (or, failing JSON, in the text)."""
        prompt = prompts.render("classify_room", rooms=", ".join(vocabulary))
        reply = self._ask("room_classifier", prompt, [obs.rgb], json_mode=True)
        if self._refused(reply):
            self._raise_refusal("room_classifier", reply)
        obj = prompts.extract_json_object(reply.text)
        named = obj.get("rooms") if obj is not None else None
        if not isinstance(named, list):
            named = prompts.vocabulary_mentions(reply.text, vocabulary)
        by_norm = {v.lower(): v for v in vocabulary}
        out: list[RoomDetection] = []
        for r in named:
            v = by_norm.get(str(r).strip().lower())
            if v is not None and all(d.room != v for d in out):
                out.append(RoomDetection(v, 1.0))
        return out

    def p_yes(self, obs: Observation, question: str) -> float:
        """p("yes") that the view suffices to answer ``question`` (see the module docstring)."""
        prompt = prompts.render("question_relevance", question=question)
        reply = self._ask("question_relevance", prompt, [obs.rgb], logprobs=True, max_tokens=2)
        p = prompts.yes_probability(reply.top_logprobs)
        if p is not None:
            self.p_yes_source["logprobs"] += 1
            return p
        if self._refused(reply):
            self._raise_refusal("question_relevance", reply)
        said = prompts.parse_yes_no(reply.text)
        if said is None:
            raise ModelResponseError(f"question_relevance: expected Yes or No, got {reply.text[:80]!r}")
        self.p_yes_source["text"] += 1
        return 1.0 if said else 0.0

    # ------------------------------------------------------------------ reasoner and judge

    def should_stop(
        self,
        question: Question,
        parsed: ParsedQuestion,
        memory: Sequence[MemoryItem],
        current: Observation | None = None,
    ) -> StopDecision:
        """Stop when the final line says "Stop: yes"; unreadable -> continue (counted)."""
        fields = prompts.reasoner_fields(question, parsed, memory, current is not None)
        images = [m.observation.rgb for m in memory] + ([current.rgb] if current is not None else [])
        reply = self._ask("reasoner", prompts.render("stop", **fields), images)
        if self._refused(reply):
            self._raise_refusal("reasoner", reply)
        decision = prompts.parse_stop(reply.text)
        if decision is None:
            self.fallbacks["unread_stop"] += 1
        return StopDecision(stop=bool(decision), reasoning=reply.text.strip())

    def answer(
        self,
        question: Question,
        parsed: ParsedQuestion,
        memory: Sequence[MemoryItem],
        chain_of_thought: bool = True,
    ) -> AnswerResult:
        """A letter (multiple choice) or phrase from the "Answer:" line; "" when unreadable."""
        fields = prompts.reasoner_fields(question, parsed, memory)
        name = "answer" if chain_of_thought else "answer_no_cot"
        reply = self._ask("reasoner", prompts.render(name, **fields), [m.observation.rgb for m in memory])
        if self._refused(reply):
            self._raise_refusal("reasoner", reply)
        value = prompts.parse_answer(reply.text, question)
        if value is None:
            self.fallbacks["unread_answer"] += 1
        reasoning = reply.text.strip() if chain_of_thought else ""
        return AnswerResult(answer=value or "", reasoning=reasoning, raw=reply.text)

    def score(self, question: str, answer: str, prediction: str, extra_answers: Sequence[str] = ()) -> int:
        """LLM-Match σ in 1..5 (judge role); ModelResponseError when no rating can be read."""
        fields = {
            "question": question,
            "answer": answer,
            "extra_answers": "; ".join(extra_answers) or "(none)",
            "prediction": prediction or "(no answer)",
        }
        if self.config.judge_prompt_file:
            try:
                with open(self.config.judge_prompt_file, encoding="utf-8") as f:
                    template = f.read()
            except OSError as e:
                raise ConfigError(
                    f"cannot read judge_prompt_file {self.config.judge_prompt_file!r}: {e}"
                ) from e
            prompt = prompts.render_text(template, name=self.config.judge_prompt_file, **fields)
        else:
            prompt = prompts.render("judge", **fields)
        reply = self._ask("judge", prompt)
        if self._refused(reply):
            self._raise_refusal("judge", reply)
        sigma = prompts.parse_score(reply.text)
        if sigma is None:
            raise ModelResponseError(f"judge: no 1..5 score in reply {reply.text[-120:]!r}")
        return sigma


# ----------------------------------------------------------------------------- helpers


def _strip_images(message: dict) -> dict:
    """A message with image parts replaced by a marker (image hashes key the cache instead)."""
    content = message.get("content")
    if isinstance(content, list):
        content = [p if p.get("type") != "image_url" else {"type": "image_url"} for p in content]
    return {"role": message.get("role"), "content": content}


def _reply_to_json(reply: ChatReply) -> dict:
    return dataclasses.asdict(reply)


def _reply_from_json(d: dict) -> ChatReply:
    top = d.get("top_logprobs")
    if top is not None:
        top = tuple(tuple((str(a[0]), float(a[1])) for a in t) for t in top)
    return ChatReply(**{**d, "top_logprobs": top})
