"""Model-server faults at the client: every failure names role, model and server; malformed
bodies are retried; Retry-After is honoured; the defaults bound what a dead server costs."""

from __future__ import annotations

import time

import pytest

from fasteqa.errors import ModelResponseError
from fasteqa.perception.openai.backend import OpenAIBackend
from fasteqa.perception.openai.chat import ChatClient, OpenAIConfig

MESSAGES = [{"role": "user", "content": "Say something."}]


def client(server, **kw) -> ChatClient:
    kw = {"timeout_s": 0.5, "max_retries": 0, **kw}
    return ChatClient(OpenAIConfig(model="fault-model", base_url=server.url, **kw))


@pytest.mark.parametrize(
    "mode, kind",
    [
        ("500", "http 500"),
        ("429", "http 429"),
        ("hang", "timeout"),
        ("malformed", "malformed"),
        ("html", "html"),
        ("empty", "empty"),
        ("echo", "http 500"),
    ],
)
def test_every_failure_names_role_model_server_and_kind(server, mode, kind, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-fault-model-key-0123456789")
    server.mode, server.hang_s = mode, 3.0
    with pytest.raises(ModelResponseError) as info:
        client(server).chat("reasoner", MESSAGES)
    e = info.value
    text = str(e)
    assert "reasoner" in text and "'fault-model'" in text and server.url in text and f"({kind})" in text
    assert (e.role, e.model, e.server, e.kind) == ("reasoner", "fault-model", server.url, kind)
    assert "sk-fault-model-key-0123456789" not in text  # the echoed key is scrubbed
    if mode == "echo":
        assert server.keys[-1] == "sk-fault-model-key-0123456789" and "***" in text


def test_a_refusal_names_role_model_and_server(server):
    server.mode = "refusal"
    backend = OpenAIBackend(OpenAIConfig(model="fault-model", base_url=server.url, max_retries=0))
    with pytest.raises(ModelResponseError, match=r"judge.*'fault-model'.*127\.0\.0\.1.*\(refusal\)") as info:
        backend.score("What is on the sofa?", "a cushion", "a cat")
    assert info.value.kind == "refusal"


@pytest.mark.parametrize("mode", ["malformed", "html", "empty"])
def test_malformed_bodies_are_retried(server, mode):
    server.mode, server.fail_times = mode, 1
    reply = client(server, max_retries=1).chat("reasoner", MESSAGES)
    assert "Answer: A" in reply.text and server.requests == 2


def test_parser_falls_back_to_lexical_after_malformed_bodies(server):
    server.mode = "malformed"
    backend = OpenAIBackend(OpenAIConfig(model="fault-model", base_url=server.url, max_retries=1))
    parsed = backend.parse("Is there a sofa in the living room?", ("yes", "no"))
    assert parsed.source == "fallback" and parsed.targets and server.requests == 2


def test_429_with_retry_after_is_honoured(server):
    server.mode, server.fail_times, server.retry_after = "429", 1, 0.6
    t0 = time.perf_counter()
    reply = client(server, max_retries=1, timeout_s=5).chat("reasoner", MESSAGES)
    assert reply.text and server.requests == 2 and time.perf_counter() - t0 >= 0.5


@pytest.mark.slow
def test_defaults_bound_a_dead_server_to_about_a_minute_per_call():
    c = OpenAIConfig()
    assert (1 + c.max_retries) * c.timeout_s <= 60
    # and the bound holds in practice: a hanging server costs (1 + retries) timeouts, no more
    from fault_server import FaultServer

    with FaultServer("hang", hang_s=5.0) as s:
        t0 = time.perf_counter()
        with pytest.raises(ModelResponseError, match="timeout"):
            client(s, timeout_s=0.3, max_retries=2).chat("parser", MESSAGES)
        elapsed = time.perf_counter() - t0
    assert s.requests == 3 and elapsed < 3 * 0.3 + 4.0  # plus the client's short back-off
