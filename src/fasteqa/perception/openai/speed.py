"""How fast an endpoint answers, measured once by the pre-flight, and the per-role timeouts
derived from it (``OpenAIConfig.derive_timeouts``).

One short request (count to twenty, at most ``PROBE_TOKENS`` tokens) gives the figures: from
llama.cpp's ``timings`` when the server sends them (time per generated and per prompt token, the
rest of the wall time as latency); from any other server the wall time alone, taken whole as the
latency and spread over the generated tokens as their rate (an overestimate on purpose: a
timeout is better too long than too short), with prompt tokens costing an eighth of a generated
one. A request's timeout is then ``timeout_margin`` x its expected time, never below
``timeout_s`` (``ChatClient.request_timeout_s``).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from fasteqa.perception.openai.chat import ChatClient, ChatReply
from fasteqa.perception.openai.config import OpenAIConfig
from fasteqa.perception.openai.view import view_max_tokens

PROBE_TOKENS = 16
PROBE_PROMPT = "Count from 1 to 20, separated by spaces. Reply with the numbers only."
NOMINAL_PROMPT_CHARS = 3500
"""The prompt size (about 1,000 tokens) at which the pre-flight line states each role's timeout."""
YES_NO_TOKENS = 2
"""What a p("yes") request may produce (``OpenAIBackend.yes_probability``)."""


def measure_speed(client: ChatClient) -> tuple[dict[str, float], ChatReply]:
    """The endpoint's ``measured_speed`` {latency_s, s_per_token, prompt_s_per_token} from one
    short request (module docstring), and its reply. Raises what ``ChatClient.chat`` raises."""
    t0 = time.perf_counter()
    reply = client.chat("preflight", [{"role": "user", "content": PROBE_PROMPT}], max_tokens=PROBE_TOKENS)
    wall_s = time.perf_counter() - t0
    return speed_from(reply, wall_s), reply


def speed_from(reply: ChatReply, wall_s: float) -> dict[str, float]:
    """The speed figures of one reply that took ``wall_s`` seconds (module docstring)."""
    t = reply.timings or {}
    per_token_ms, prompt_ms = t.get("predicted_per_token_ms"), t.get("prompt_per_token_ms")
    if isinstance(per_token_ms, (int, float)) and per_token_ms > 0:
        busy_s = (float(t.get("prompt_ms") or 0.0) + float(t.get("predicted_ms") or 0.0)) / 1000.0
        prompt = float(prompt_ms) / 1000.0 if isinstance(prompt_ms, (int, float)) else per_token_ms / 8000.0
        return {
            "latency_s": round(max(wall_s - busy_s, 0.0), 4),
            "s_per_token": round(per_token_ms / 1000.0, 5),
            "prompt_s_per_token": round(prompt, 6),
        }
    n = reply.completion_tokens if reply.completion_tokens > 0 else PROBE_TOKENS
    per_token = wall_s / n
    return {
        "latency_s": round(wall_s, 4),
        "s_per_token": round(per_token, 5),
        "prompt_s_per_token": round(per_token / 8.0, 6),
    }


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
