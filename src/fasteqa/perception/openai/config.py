"""Settings of the ``openai`` backend (``OpenAIConfig``): the server, the model, timeouts and
retries, structured outputs, images and per-role endpoints."""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from fasteqa.config import check_choice, check_count, check_positive, check_range
from fasteqa.errors import ConfigError
from fasteqa.perception.base import DEFAULT_ROOM_VOCABULARY

# Roles of the openai backend, and the endpoint settings each may override (``OpenAIConfig.roles``).
ENDPOINT_ROLES = (
    "parser",
    "captioner",
    "room_classifier",
    "target_relevance",
    "question_relevance",
    "reasoner",
    "judge",
    "chooser",
)  # the room heatmap of a text-only endpoint makes no request: it has no endpoint of its own
ENDPOINT_KEYS = ("base_url", "model", "api_key_env", "vision", "measured_speed")
# Roles that send views: a text-only endpoint (vision false) serves them from captions.
VIEW_ROLES = (
    "captioner", "room_classifier", "target_relevance", "question_relevance", "room_heatmap", "reasoner",
    "chooser",
)
# Roles served only from captions (a text-only endpoint): a chat model that sees the image gives
# no calibrated image-text similarity and no dense map.
CAPTION_ONLY_ROLES = ("target_relevance", "room_heatmap")

# What ``measured_speed`` holds (the pre-flight's figures, ``speed.measure_speed``).
SPEED_KEYS = ("latency_s", "s_per_token", "prompt_s_per_token")

# Bodies that are asked for again: what a flaky proxy or an overloaded server sends now and then.
BODY_FAILURES = ("malformed", "html", "empty")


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
    timeout_s: float = 20.0
    """Per-request timeout of the client, seconds. With ``max_retries`` it bounds what a dead or
    hanging server costs: (1 + max_retries) x timeout_s plus the back-off, about a minute per
    call with the defaults (docs/commands.md)."""
    max_retries: int = 2
    """Retries on 408/409/429/5xx, connection errors and timeouts (the client's back-off,
    honouring Retry-After), and on malformed, HTML or empty bodies."""
    temperature: float = 0.0
    """Sampling temperature (0 = greedy, for reproducible runs)."""
    seed: int | None = 0
    """Sampling seed sent to the server; None sends none."""
    max_tokens: int = 512
    """Completion token limit of the reasoning roles (stop, answer, judge, parser)."""
    vision: bool = True
    """Whether the model takes images. False (a text-only model): room classification, question
    relevance, stop and answer read the views' captions (``perception.captioner``) instead of
    the pixels, and no image is sent (OpenEQA's "Socratic" setting)."""
    max_image_side_px: int | None = None
    """Images are downscaled so that their longer side is at most this many pixels; None sends
    them at the observation's resolution (memory views at ``agent.memory.downsample``)."""
    max_images_per_request: int | None = None
    """At most this many images per request (vLLM's ``--limit-mm-per-prompt``); None = no cap.
    Over the cap, the stop and answer prompts keep the current view and drop memory views lowest
    score first (of equal scores the later view); the dropped views are counted per role
    (``fallbacks``: ``images_dropped``)."""
    image_format: str = "jpeg"
    """Encoding of the base64 data URLs: ``jpeg`` or ``png``."""
    image_detail: str = "auto"
    """OpenAI image ``detail`` hint: ``auto``, ``low`` or ``high`` (other servers ignore it)."""
    json_mode: bool = True
    """Ask for ``response_format={"type": "json_object"}`` where a JSON reply is expected."""
    json_schema: bool = True
    """Where a role has a JSON schema (parser, room classifier), ask for structured outputs,
    ``response_format={"type": "json_schema", ...}`` (OpenAI, vLLM, llama.cpp). A 400 that names
    it falls back to ``json_object`` (when ``json_mode``), a 400 naming that to plain text; each
    fallback is counted (``json_schema``, ``json_mode``)."""
    logprobs: bool = True
    """Ask for logprobs in the p("yes") role."""
    top_logprobs: int = 10
    """Alternatives per token requested with logprobs (OpenAI allows at most 20)."""
    room_vocabulary: tuple[str, ...] = DEFAULT_ROOM_VOCABULARY
    """Room types the parser may name as relevant rooms R."""
    max_concurrency: int = 4
    """Requests of one agent step this endpoint may have in flight at once (room classification,
    question relevance, ...: ``perception.concurrent``); 1 sends them one after another."""
    roles: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    """Per-role endpoint overrides, {role: {base_url, model, api_key_env, vision}}: e.g. the
    reasoner on a local server and ``{"judge": {"model": "gpt-4o", "base_url": null}}`` on the
    OpenAI API, or a vision model as captioner beside a text-only reasoner. A role with overrides
    gets its own client; every other setting is shared."""
    judge_prompt_file: str | None = None
    """A user-supplied judge prompt (fields ``{question}``, ``{answer}``, ``{extra_answers}``,
    ``{prediction}``); None = the packaged ``judge`` prompt."""
    readable_decisions: bool = True
    """Every decision is read while the server answers: a multiple-choice answer (or a stop
    verdict) that the reasoning's final line does not give is asked for again in a short
    constrained follow-up (a JSON schema whose value is one of the option letters, or yes / no;
    ``follow_up_max_tokens``; the reasoning given as context), else read from the follow-up's
    log-probabilities, else (answers only) the option the reasoning names last, else the first
    option; an open answer without an "Answer:" line is asked for in a follow-up for the short
    answer only. Each path is counted (``fallbacks``). False: an unreadable stop means
    "continue" and an unreadable answer is "" (what runs did before the field existed)."""
    follow_up_max_tokens: int = 24
    """Completion token limit of those follow-ups."""
    stop_max_tokens: int | None = None
    """Completion token limit of the stop check's reasoning; set, the stop prompt asks for a
    short reasoning (about 3/4 of this many words at most) ending in the fixed verdict line (the
    ``stop_brief`` prompts). None: ``max_tokens`` and the plain ``stop`` prompt (as before)."""
    joint_view: bool = False
    """On a text-only endpoint serving the room classifier, target relevance and question
    relevance alike: one structured request per view (rooms in view, yes / no per target,
    yes / no for the question, one JSON schema; p("yes") from the log-probabilities of each
    yes / no where the server returns them) instead of 2 + number of targets requests. It is
    counted under ``room_classifier``."""
    derive_timeouts: bool = True
    """Each request's timeout is derived from the endpoint's speed (``measured_speed``, measured
    by the pre-flight) and the tokens it may produce: ``timeout_margin`` x (latency + prompt
    tokens x prompt time per token + max_tokens x time per token), never below ``timeout_s``.
    False (or no measurement): ``timeout_s`` for every request."""
    timeout_margin: float = 2.0
    """Factor on the expected time of a request, for its derived timeout."""
    measured_speed: Mapping[str, float] = field(default_factory=dict)
    """The endpoint's speed, {latency_s, s_per_token, prompt_s_per_token}: filled for the
    episodes by the pre-flight (config.json keeps what was configured, normally empty); may be
    set by hand for runs without a pre-flight."""

    def __post_init__(self) -> None:
        if not self.model:
            raise ConfigError("openai.model must be a non-empty model name")
        if not self.api_key_env or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", self.api_key_env):
            raise ConfigError(
                f"openai.api_key_env must name an environment variable, got {self.api_key_env!r}"
            )
        if self.base_url is not None and not re.match(r"^https?://", self.base_url):
            raise ConfigError(f"openai.base_url must start with http:// or https://, got {self.base_url!r}")
        if not isinstance(self.vision, bool):
            raise ConfigError(f"openai.vision must be true or false, got {self.vision!r}")
        check_positive("openai.timeout_s", self.timeout_s)
        if not isinstance(self.max_retries, int) or self.max_retries < 0:
            raise ConfigError(f"openai.max_retries must be an int >= 0, got {self.max_retries!r}")
        check_range("openai.temperature", self.temperature, 0.0, 2.0)
        check_positive("openai.max_tokens", self.max_tokens)
        if self.max_image_side_px is not None:
            check_positive("openai.max_image_side_px", self.max_image_side_px)
        if self.max_images_per_request is not None and (
            isinstance(self.max_images_per_request, bool)
            or not isinstance(self.max_images_per_request, int)
            or self.max_images_per_request < 1
        ):
            raise ConfigError(
                "openai.max_images_per_request must be an int >= 1 or null, "
                f"got {self.max_images_per_request!r}"
            )
        check_choice("openai.image_format", self.image_format, ("jpeg", "png"))
        check_choice("openai.image_detail", self.image_detail, ("auto", "low", "high"))
        check_range("openai.top_logprobs", self.top_logprobs, 1, 20)
        check_count("openai.max_concurrency", self.max_concurrency)
        for name in ("readable_decisions", "joint_view", "derive_timeouts"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"openai.{name} must be true or false, got {getattr(self, name)!r}")
        check_count("openai.follow_up_max_tokens", self.follow_up_max_tokens)
        if self.stop_max_tokens is not None:
            check_count("openai.stop_max_tokens", self.stop_max_tokens)
        check_range("openai.timeout_margin", self.timeout_margin, 1.0, 100.0)
        speed = self.measured_speed
        if not isinstance(speed, Mapping) or set(speed) - set(SPEED_KEYS) or any(
            isinstance(v, bool) or not isinstance(v, (int, float)) or not v >= 0 for v in speed.values()
        ):
            raise ConfigError(
                f"openai.measured_speed must map {', '.join(SPEED_KEYS)} to numbers >= 0, got {speed!r}"
            )
        object.__setattr__(self, "measured_speed", {k: float(v) for k, v in speed.items()})
        if not self.room_vocabulary:
            raise ConfigError("openai.room_vocabulary must not be empty")
        if not isinstance(self.roles, Mapping):
            raise ConfigError(f"openai.roles must map roles to endpoint settings, got {self.roles!r}")
        roles = {}
        for role, over in self.roles.items():
            if role not in ENDPOINT_ROLES:
                raise ConfigError(f"openai.roles: unknown role {role!r}; valid: {', '.join(ENDPOINT_ROLES)}")
            if not isinstance(over, Mapping) or set(over) - set(ENDPOINT_KEYS):
                raise ConfigError(
                    f"openai.roles.{role} must set only {', '.join(ENDPOINT_KEYS)}, got {over!r}"
                )
            roles[role] = dict(over)
        object.__setattr__(self, "roles", roles)
        for role in roles:
            self.for_role(role)  # the overridden endpoint is checked like the shared one

    def for_role(self, role: str) -> OpenAIConfig:
        """The settings ``role`` is served with: these, with the role's endpoint overrides."""
        over = self.roles.get(role)
        if not over:
            return self
        return dataclasses.replace(self, **over, roles={})

    def text_only_roles(self, roles: Sequence[str]) -> tuple[str, ...]:
        """The roles among ``roles`` that send views to an endpoint without vision (they are
        served from captions); the registry's text-only convention."""
        return tuple(r for r in roles if r in VIEW_ROLES and not self.for_role(r).vision)

    def servable_roles(self, roles: Sequence[str]) -> tuple[str, ...]:
        """The roles among ``roles`` these settings can serve: target relevance and the room
        heatmap only on a text-only endpoint (from captions), the captioner only on one with
        vision; the registry's convention."""
        def servable(role: str) -> bool:
            vision = self.for_role(role).vision
            return (not vision) if role in CAPTION_ONLY_ROLES else (vision or role != "captioner")

        return tuple(r for r in roles if servable(r))

    def endpoints(self, roles: Sequence[str]) -> dict[tuple, list[str]]:
        """The distinct endpoints (base_url, model, api_key_env) serving ``roles``, with their roles."""
        out: dict[tuple, list[str]] = {}
        for role in roles:
            c = self.for_role(role)
            out.setdefault((c.base_url, c.model, c.api_key_env), []).append(role)
        return out
