"""How fast an endpoint answers, measured once by the pre-flight, and the per-role timeouts
derived from it (``OpenAIConfig.derive_timeouts``).

The pre-flight's check (one token, a short timeout: a dead server fails fast) is followed by one
short request (count to twenty, at most ``PROBE_TOKENS`` tokens, a generous timeout). From
llama.cpp's ``timings``, when the server sends them: the time per generated and per prompt token,
the rest of the wall time as latency. From any other server: the check's wall time as the
latency, the probe's extra time per extra token as the rate, and prompt tokens at an eighth of a
generated one (a timeout is better too long than too short). A request's timeout is then
``timeout_margin`` x its expected time, never below ``timeout_s`` (``ChatClient.request_timeout_s``).
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Sequence

from fasteqa.errors import ModelResponseError
from fasteqa.perception.openai.chat import LONGER_TIMEOUT_FACTOR, ChatClient, ChatReply
from fasteqa.perception.openai.config import OpenAIConfig
from fasteqa.perception.openai.view import view_max_tokens

PROBE_TOKENS = 16
CHECK_PROMPT = "Reply with the word OK."
PROBE_PROMPT = "Count from 1 to 20, separated by spaces. Reply with the numbers only."
"""Another prompt than the check's, so that the server's prompt cache does not hide its prompt time."""
MIN_PROMPT_TOKENS = 8
"""llama.cpp's time per prompt token is trusted only when it processed at least this many."""
NOMINAL_PROMPT_CHARS = 3500
"""The prompt size (about 1,000 tokens) at which the pre-flight line states each role's timeout."""
YES_NO_TOKENS = 2
"""What a p("yes") request may produce (``OpenAIBackend.yes_probability``)."""

log = logging.getLogger(__name__)


def measure_speed(check: ChatClient, probe: ChatClient) -> tuple[dict[str, float], ChatReply]:
    """The endpoint's ``measured_speed`` {latency_s, s_per_token, prompt_s_per_token}: the check
    request through ``check`` (one token), then the probe through ``probe`` (module docstring);
    and the last reply. A probe that times out leaves the check's figures alone (its wall time as
    the latency and as the time per token). Raises what ``ChatClient.chat`` raises."""
    t0 = time.perf_counter()
    ask = [{"role": "user", "content": CHECK_PROMPT}]
    try:
        first = check.chat("preflight", ask, max_tokens=1)
    except ModelResponseError as e:
        if e.kind != "timeout":
            raise
        # Busy (a local server still finishing another client's request) or very slow: ask once
        # more, LONGER_TIMEOUT_FACTOR times as patient, before calling it dead.
        longer = round(LONGER_TIMEOUT_FACTOR * check.config.timeout_s, 1)
        log.warning("%s; asking once more, waiting up to %g s", e, longer)
        t0 = time.perf_counter()
        again = ChatClient(dataclasses.replace(check.config, timeout_s=longer))
        first = again.chat("preflight", ask, max_tokens=1)
    first_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    try:
        reply = probe.chat("preflight", [{"role": "user", "content": PROBE_PROMPT}], max_tokens=PROBE_TOKENS)
    except ModelResponseError as e:
        if e.kind != "timeout":
            raise
        t = round(first_s, 4)
        return {"latency_s": t, "s_per_token": t, "prompt_s_per_token": round(t / 8, 6)}, first
    return speed_from(reply, time.perf_counter() - t0, first_s), reply


def speed_from(reply: ChatReply, wall_s: float, first_s: float | None = None) -> dict[str, float]:
    """The speed figures of one reply that took ``wall_s`` seconds, after a one-token request
    that took ``first_s`` (module docstring)."""
    t = reply.timings or {}
    per_token_ms, prompt_ms = t.get("predicted_per_token_ms"), t.get("prompt_per_token_ms")
    if isinstance(per_token_ms, (int, float)) and per_token_ms > 0:
        busy_s = (float(t.get("prompt_ms") or 0.0) + float(t.get("predicted_ms") or 0.0)) / 1000.0
        counted = isinstance(prompt_ms, (int, float)) and float(t.get("prompt_n") or 0) >= MIN_PROMPT_TOKENS
        prompt = float(prompt_ms) / 1000.0 if counted else per_token_ms / 8000.0
        return {
            "latency_s": round(max(wall_s - busy_s, 0.0), 4),
            "s_per_token": round(per_token_ms / 1000.0, 5),
            # a short prompt's time per token is mostly the batch's overhead: never above a
            # generated token's, which it is on any server (prompt tokens go in batches)
            "prompt_s_per_token": round(min(prompt, per_token_ms / 1000.0), 6),
        }
    n = reply.completion_tokens if reply.completion_tokens > 0 else PROBE_TOKENS
    if first_s is not None and n > 1 and wall_s > first_s:
        latency, per_token = first_s, (wall_s - first_s) / (n - 1)
    else:
        latency, per_token = wall_s, wall_s / n
    return {
        "latency_s": round(latency, 4),
        "s_per_token": round(per_token, 5),
        "prompt_s_per_token": round(per_token / 8.0, 6),
    }


PROBE_TIMEOUT_S = 120.0
"""At least this long for the probe (the server answered the check already)."""


def role_max_tokens(settings: OpenAIConfig, role: str) -> int:
    """The most tokens one request of ``role`` may produce: p("yes") two, the one request per view
    (``joint_view``) enough for its rooms and three yes / no, the other roles ``max_tokens``."""
    if role in ("question_relevance", "target_relevance"):
        return YES_NO_TOKENS
    if role == "room_classifier" and settings.joint_view and not settings.vision:
        return view_max_tokens(3)
    return settings.max_tokens


def role_timeouts(client: ChatClient, roles: Sequence[str]) -> dict[str, float]:
    """Each role's derived timeout at a nominal prompt of about 1,000 tokens (the pre-flight line);
    the room heatmap, which makes no request, is left out."""
    return {
        r: client.request_timeout_s(role_max_tokens(client.config, r), NOMINAL_PROMPT_CHARS)
        for r in roles
        if r != "room_heatmap"
    }


def speed_line(client: ChatClient, reply: ChatReply, roles: Sequence[str]) -> str:
    """One line: the endpoint (and the model id it reported), its figures and each role's timeout."""
    c = client.config
    s = c.measured_speed
    served = reply.served_model
    model = repr(c.model) + (f" (served as {served!r})" if served and served != c.model else "")
    rate = 1.0 / s["s_per_token"] if s.get("s_per_token") else float("inf")
    head = (
        f"pre-flight {client.server} model {model}: latency {s.get('latency_s', 0.0):.2f} s, "
        f"{rate:.1f} tokens/s generated, {1000 * s.get('prompt_s_per_token', 0.0):.1f} ms per prompt token"
    )
    if not c.derive_timeouts:
        return f"{head}; timeouts {c.timeout_s:g} s (perception.openai.derive_timeouts is false)"
    parts = ", ".join(f"{r} {t:g} s" for r, t in role_timeouts(client, roles).items())
    return (
        f"{head}; timeouts ({c.timeout_margin:g}x the expected time of the role's longest reply at a "
        f"1000-token prompt, at least {c.timeout_s:g} s): {parts}"
    )
