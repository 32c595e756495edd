"""Chat completions for the ``openai`` backend: its settings (``OpenAIConfig``), what is kept of a
reply (``ChatReply``) and the transport (``ChatClient``: the client, the response cache, usage, the
fallbacks after a 400). The roles built on it are in ``backend``; the contract at the boundary
is documented there.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import threading
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fasteqa.errors import BackendNotInstalled, ConfigError, ModelResponseError
from fasteqa.perception.base import Usage
from fasteqa.perception.cache import ResponseCache
from fasteqa.perception.openai.config import (  # noqa: F401  (re-exported)
    BODY_FAILURES,
    ENDPOINT_KEYS,
    ENDPOINT_ROLES,
    OpenAIConfig,
)
from fasteqa.perception.shared.images import data_url, image_hash, resize_max_side
from fasteqa.scrub import register_secret, scrub

log = logging.getLogger(__name__)

# Words of a 400 that blame the requested response format (structured outputs / JSON mode).
_FORMAT_WORDS = (
    "response_format", "json_schema", "json_object", "json mode", "json_mode", "structured output"
)

LONGER_TIMEOUT_FACTOR = 4.0
"""A request whose derived timeout ran out is sent once more with this many times that timeout."""


@dataclass(frozen=True)
class ChatReply:
    """What is kept of one completion (also what the cache stores).

    top_logprobs: per generated token (first few), the (token, logprob) alternatives; None when
    the server returned no logprobs."""

    text: str
    refusal: str | None = None
    served_model: str = ""
    """The model id the server reported (``response.model``); "" when it sent none."""
    system_fingerprint: str | None = None
    top_logprobs: tuple[tuple[tuple[str, float], ...], ...] | None = None
    prompt_tokens: int = 0
    completion_tokens: int = 0
    timings: dict | None = None
    """llama.cpp's ``timings`` of the reply (prompt_ms, predicted_per_token_ms, ...) when the
    server sent them; None otherwise."""


# The OpenAI client's own default, when neither ``base_url`` nor ``$OPENAI_BASE_URL`` is set.
OPENAI_API_URL = "https://api.openai.com/v1"


def resolved_base_url(base_url: str | None) -> str:
    """The server a client made with ``base_url`` talks to: it, else ``$OPENAI_BASE_URL`` (which
    the OpenAI client reads), else the OpenAI API."""
    return base_url or os.environ.get("OPENAI_BASE_URL") or OPENAI_API_URL


class ChatClient:
    """Chat completions against one endpoint: the client (made when first needed), the response
    cache, usage accounting (calls, tokens, served model ids, fallbacks per role), and the 400
    fallbacks for structured outputs, JSON mode and logprobs (taken only when the 400 names them)."""

    def __init__(self, config: OpenAIConfig, cache: ResponseCache | None = None):
        self.config = config
        self.cache = cache
        self.usage = Usage()
        self.fallbacks: Counter = Counter()  # "parser", "json_mode", "logprobs", "unread_stop", ...
        self._client = None
        self._secret: str | None = None
        self._lock = threading.Lock()  # accounting and the lazily made client (concurrent calls)
        self._schema_ok = config.json_schema
        self._json_ok = config.json_mode
        self._logprobs_ok = config.logprobs
        self._served_id = ""  # the model id the server reported last (error messages)
        self.trial = 0
        """The trial of the question being answered (``set_trial``): offsets the sampling seed
        and keys the cache for trials after the first."""

    def set_trial(self, trial: int) -> None:
        """The next requests belong to trial ``trial`` of their question (``TrialAware``)."""
        self.trial = int(trial)

    # ------------------------------------------------------------------ transport

    @property
    def max_concurrency(self) -> int:
        """Requests of one step that may be in flight at once (``perception.concurrent``)."""
        return self.config.max_concurrency

    def _get_client(self):
        with self._lock:
            return self._make_client()

    def _make_client(self):
        if self._client is None:
            try:
                import openai
            except ImportError as e:
                raise BackendNotInstalled("openai", extra="openai") from e
            key = os.environ.get(self.config.api_key_env, "")
            if not key:
                if self.server == OPENAI_API_URL:
                    raise ConfigError(f"environment variable {self.config.api_key_env} holds no API key")
                key = "no-key"
            self._secret = key
            register_secret(key)
            self._client = openai.OpenAI(
                api_key=key,
                base_url=self.server,
                timeout=self.config.timeout_s,
                max_retries=self.config.max_retries,
            )
        return self._client

    def _scrub(self, text: str) -> str:
        text = text.replace(self._secret, "***") if self._secret else text
        return scrub(text)

    @property
    def server(self) -> str:
        """The endpoint actually used (``resolved_base_url``), as error messages name it."""
        return resolved_base_url(self.config.base_url)

    def request_timeout_s(self, max_tokens: int, prompt_chars: int = 0, n_images: int = 0) -> float:
        """The timeout of one request that may produce ``max_tokens`` tokens from a prompt of
        ``prompt_chars`` characters and ``n_images`` images: ``timeout_margin`` x its expected
        time at the ``measured_speed`` (about 3.5 characters and 800 tokens per image to a
        token), never below ``timeout_s``; ``timeout_s`` without a measurement."""
        c = self.config
        speed = c.measured_speed
        if not c.derive_timeouts or "s_per_token" not in speed:
            return c.timeout_s
        prompt_tokens = prompt_chars / 3.5 + 800 * n_images
        expected = (
            speed.get("latency_s", 0.0)
            + prompt_tokens * speed.get("prompt_s_per_token", 0.0)
            + max_tokens * speed["s_per_token"]
        )
        return max(c.timeout_s, round(c.timeout_margin * expected, 1))

    def note_fallback(self, role: str, kind: str) -> None:
        """Count a fallback of ``kind`` in ``role`` (``fallbacks`` and the per-role usage)."""
        with self._lock:
            self.fallbacks[kind] += 1
            self.usage.fallback(role, kind)

    def _fail(self, role: str, kind: str, detail: str) -> ModelResponseError:
        """The error of a failed ``role`` call, naming role, model (and the id the server last
        reported for it) and the server actually used."""
        model, served = self.config.model, self._served_id
        said = f"model {model!r}" + (f" (served as {served!r})" if served and served != model else "")
        msg = self._scrub(f"{role} request to {said} at {self.server} failed ({kind}): {detail}")
        return ModelResponseError(msg, role=role, model=served or model, server=self.server, kind=kind)

    def _content(self, prompt: str, images: Sequence[np.ndarray]) -> tuple[object, list[str]]:
        """The user message content (plain text, or text + image parts) and the image hashes."""
        if not images:
            return prompt, []
        parts: list[dict] = [{"type": "text", "text": prompt}]
        hashes = []
        for rgb in images:
            side = self.config.max_image_side_px
            small = rgb if side is None else resize_max_side(rgb, side)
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
        schema: dict | None = None,
    ) -> ChatReply:
        """One chat completion (or its cached copy), accounted under ``role``. With ``json_mode``
        a JSON reply is asked for: constrained by ``schema`` (structured outputs) while the server
        takes it, else ``json_object``, else nothing."""
        c = self.config
        params: dict[str, object] = {"temperature": c.temperature, "max_tokens": max_tokens or c.max_tokens}
        if c.seed is not None or self.trial:
            params["seed"] = (c.seed or 0) + self.trial  # each trial its own sample
        if json_mode and schema is not None and self._schema_ok:
            params["response_format"] = {
                "type": "json_schema",
                "json_schema": {"name": role, "schema": schema, "strict": True},
            }
        elif json_mode and self._json_ok:
            params["response_format"] = {"type": "json_object"}
        if logprobs and self._logprobs_ok:
            params.update(logprobs=True, top_logprobs=c.top_logprobs)
        key = None
        if self.cache is not None:
            text_only = json.dumps([_strip_images(m) for m in messages], sort_keys=True, ensure_ascii=False)
            cache_params = dict(params, max_image_side_px=c.max_image_side_px, detail=c.image_detail)
            key = self.cache.key(role, c.model, text_only, image_hashes, cache_params, trial=self.trial)
            hit = self.cache.get(key)
            if hit is not None:
                log.debug("openai %s: cache hit", role)
                reply = _reply_from_json(hit)
                with self._lock:
                    self.usage.add(role, cached=True)
                    self.usage.served_by(role, reply.served_model or c.model)
                return reply
        chars = sum(len(_text_of(m)) for m in messages)
        timeout_s = self.request_timeout_s(int(params["max_tokens"]), chars, len(image_hashes))
        reply = self._request(role, messages, params, timeout_s)
        with self._lock:
            self._served_id = reply.served_model or self._served_id
            self.usage.add(role, reply.prompt_tokens, reply.completion_tokens)
            self.usage.served_by(role, reply.served_model or c.model)
        log.debug("openai %s: %d+%d tokens", role, reply.prompt_tokens, reply.completion_tokens)
        if key is not None:
            self.cache.put(key, _reply_to_json(reply), role=role, model=c.model)
        return reply

    def _request(
        self, role: str, messages: list[dict], params: dict, timeout_s: float | None = None
    ) -> ChatReply:
        """One completion; a malformed, HTML or empty body is asked for again (up to
        ``max_retries`` times) like the client retries a 5xx."""
        attempts = 1 + self.config.max_retries
        # A timeout derived from the pre-flight's speed is an estimate: a server that has slowed
        # down since (a shared machine) gets one more, longer, try before the call fails.
        patience = 1 if timeout_s is not None and timeout_s > self.config.timeout_s else 0
        attempt = 0
        while True:
            try:
                return self._request_once(role, messages, params, timeout_s)
            except ModelResponseError as e:
                if e.kind == "timeout" and patience > 0:
                    patience -= 1
                    timeout_s = round(LONGER_TIMEOUT_FACTOR * float(timeout_s), 1)
                    self.note_fallback(role, "longer_timeout")
                    log.warning("%s; the server is slower than the pre-flight measured: asking "
                                "again with %g s", e, timeout_s)
                    continue
                attempt += 1
                if e.kind not in BODY_FAILURES or attempt >= attempts:
                    raise
                log.warning("%s; asking again", e)
                time.sleep(min(0.5 * 2 ** (attempt - 1), 4.0))

    def _request_once(
        self, role: str, messages: list[dict], params: dict, timeout_s: float | None = None
    ) -> ChatReply:
        import openai

        client = self._get_client()
        timeout_s = self.config.timeout_s if timeout_s is None else timeout_s
        try:
            while True:
                try:
                    resp = client.chat.completions.create(
                        model=self.config.model, messages=messages, timeout=timeout_s, **params
                    )
                    break
                except openai.BadRequestError as e:
                    # Each pass drops at least one optional parameter, so this ends.
                    if not self._drop_optional(role, params, str(e)):
                        raise
        except openai.APITimeoutError as e:
            raise self._fail(role, "timeout", f"no reply within {timeout_s:g} s") from e
        except openai.APIConnectionError as e:
            raise self._fail(role, "connection", f"{type(e).__name__}: {e}") from e
        except openai.APIStatusError as e:
            raise self._fail(role, f"http {e.status_code}", f"{type(e).__name__}: {e}") from e
        except openai.OpenAIError as e:
            raise self._fail(role, "error", f"{type(e).__name__}: {e}") from e
        except ValueError as e:  # json.JSONDecodeError: a body cut short or not JSON
            raise self._fail(role, "malformed", f"the reply is not valid JSON ({e})") from e
        if isinstance(resp, (str, bytes)):  # a proxy's HTML page, served as 200
            text = resp if isinstance(resp, str) else resp.decode("utf-8", "replace")
            raise self._fail(role, "html", f"the reply is not JSON: {' '.join(text.split())[:120]!r}")
        if not getattr(resp, "choices", None):
            raise self._fail(role, "empty", "the server returned no choices")
        choice = resp.choices[0]
        msg = getattr(choice, "message", None)
        if msg is None:
            raise self._fail(role, "malformed", "the first choice has no message")
        top = None
        lp = getattr(choice, "logprobs", None)
        if lp is not None and getattr(lp, "content", None):
            top = tuple(
                tuple((a.token, float(a.logprob)) for a in (t.top_logprobs or [t])) for t in lp.content
            )
        usage = getattr(resp, "usage", None)
        served = getattr(resp, "model", None)
        timings = getattr(resp, "timings", None)
        fingerprint = getattr(resp, "system_fingerprint", None)
        return ChatReply(
            text=msg.content or "",
            refusal=getattr(msg, "refusal", None),
            served_model=served if isinstance(served, str) else "",
            system_fingerprint=fingerprint if isinstance(fingerprint, str) else None,
            top_logprobs=top,
            prompt_tokens=int(getattr(usage, "prompt_tokens", 0) or 0),
            completion_tokens=int(getattr(usage, "completion_tokens", 0) or 0),
            timings=dict(timings) if isinstance(timings, dict) else None,
        )

    def _drop_optional(self, role: str, params: dict, message: str) -> bool:
        """After a 400: turn off what the error names, and only that: structured outputs (down to
        ``json_object``), JSON mode, logprobs. True when something was dropped and the request is
        worth sending again; a 400 that names none of them (a context overflow, a bad image) is an
        error of that call and changes nothing."""
        msg = message.lower()
        names_format = any(w in msg for w in _FORMAT_WORDS)
        names_lp = "logprob" in msg
        dropped = False
        fmt = params.get("response_format")
        if isinstance(fmt, dict) and names_format:
            if fmt.get("type") == "json_schema":
                self._schema_ok = False
                self.note_fallback(role, "json_schema")
                if self._json_ok:
                    params["response_format"] = {"type": "json_object"}
                else:
                    del params["response_format"]
            else:
                del params["response_format"]
                self._json_ok = False
                self.note_fallback(role, "json_mode")
            dropped = True
        if "logprobs" in params and names_lp:
            del params["logprobs"], params["top_logprobs"]
            self._logprobs_ok, dropped = False, True
            self.note_fallback(role, "logprobs")
        return dropped

    def __getstate__(self) -> dict:
        # Pickled backends (process pools, Ray) travel without the client and the key; the
        # worker reads the key from its own environment when it first calls the server.
        state = dict(self.__dict__)
        state.update(_client=None, _secret=None)
        del state["_lock"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._lock = threading.Lock()


# ----------------------------------------------------------------------------- helpers


def _strip_images(message: dict) -> dict:
    """A message with image parts replaced by a marker (image hashes key the cache instead)."""
    content = message.get("content")
    if isinstance(content, list):
        content = [p if p.get("type") != "image_url" else {"type": "image_url"} for p in content]
    return {"role": message.get("role"), "content": content}


def _text_of(message: dict) -> str:
    """The text of a message (its text parts, for one with images)."""
    content = message.get("content")
    if isinstance(content, list):
        return " ".join(str(p.get("text", "")) for p in content if isinstance(p, dict))
    return str(content or "")


def _reply_to_json(reply: ChatReply) -> dict:
    return dataclasses.asdict(reply)


def _reply_from_json(d: dict) -> ChatReply:
    top = d.get("top_logprobs")
    if top is not None:
        top = tuple(tuple((str(a[0]), float(a[1])) for a in t) for t in top)
    return ChatReply(**{**d, "top_logprobs": top})
