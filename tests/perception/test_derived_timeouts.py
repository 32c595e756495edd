"""The pre-flight's speed measurement, the per-request timeouts derived from it
(``perception.openai.derive_timeouts``) and errors that name the endpoint actually used."""

from __future__ import annotations

import pytest

openai = pytest.importorskip("openai")

from fake_openai_server import FakeChatServer, Reply  # noqa: E402

from fasteqa.config import FastEQAConfig  # noqa: E402
from fasteqa.errors import ConfigError, ModelResponseError  # noqa: E402
from fasteqa.perception.openai.chat import ChatClient, ChatReply  # noqa: E402
from fasteqa.perception.openai.config import OpenAIConfig  # noqa: E402
from fasteqa.perception.openai.speed import speed_from  # noqa: E402
from fasteqa.runner.checks import preflight, with_measured_speed  # noqa: E402

KEY_ENV = "FASTEQA_TEST_OPENAI_KEY"
LLAMA_TIMINGS = {
    "prompt_n": 30, "prompt_ms": 150.0, "prompt_per_token_ms": 5.0,
    "predicted_n": 16, "predicted_ms": 1600.0, "predicted_per_token_ms": 100.0,
}


@pytest.fixture
def server():
    s = FakeChatServer()
    yield s
    s.close()


@pytest.fixture(autouse=True)
def api_key(monkeypatch):
    monkeypatch.setenv(KEY_ENV, "sk-test")
    monkeypatch.delenv("OPENAI_BASE_URL", raising=False)


def settings(server, **kw) -> OpenAIConfig:
    cfg = dict(model="alias", base_url=server.url, api_key_env=KEY_ENV, timeout_s=0.5, max_retries=0)
    cfg.update(kw)
    return OpenAIConfig(**cfg)


def test_timeout_is_derived_from_the_tokens_a_request_may_produce():
    speed = {"latency_s": 0.5, "s_per_token": 0.1, "prompt_s_per_token": 0.01}
    c = ChatClient(OpenAIConfig(timeout_s=20.0, measured_speed=speed))
    # 2 x (0.5 + 350 chars / 3.5 x 0.01 + 512 x 0.1) = 105.4
    assert c.request_timeout_s(512, 350) == pytest.approx(105.4)
    assert c.request_timeout_s(2, 350) == 20.0  # never below the configured value
    assert ChatClient(OpenAIConfig(timeout_s=20.0)).request_timeout_s(512, 350) == 20.0  # no measurement
    off = OpenAIConfig(timeout_s=20.0, measured_speed=speed, derive_timeouts=False)
    assert ChatClient(off).request_timeout_s(512, 350) == 20.0


def test_bad_speed_and_margin_are_refused():
    with pytest.raises(ConfigError, match="measured_speed"):
        OpenAIConfig(measured_speed={"tokens": 3.0})
    with pytest.raises(ConfigError, match="measured_speed"):
        OpenAIConfig(measured_speed={"s_per_token": -1})
    with pytest.raises(ConfigError, match="timeout_margin"):
        OpenAIConfig(timeout_margin=0.5)


def test_a_slow_server_times_out_at_the_configured_value_and_not_with_a_derived_one(server):
    server.push(Reply("slow", sleep_s=1.0), Reply("slow", sleep_s=1.0))
    plain = ChatClient(settings(server))
    said = r"at http://127\.0\.0\.1:\d+/v1 failed \(timeout\): no reply within 0\.5 s"
    with pytest.raises(ModelResponseError, match=said):
        plain.chat("reasoner", [{"role": "user", "content": "hi"}], max_tokens=20)
    derived = ChatClient(settings(server, measured_speed={"latency_s": 0.2, "s_per_token": 0.05}))
    assert derived.request_timeout_s(20) == pytest.approx(2.4)
    assert derived.chat("reasoner", [{"role": "user", "content": "hi"}], max_tokens=20).text == "slow"


def test_a_server_slower_than_measured_gets_one_longer_try(server):
    # Measured fast (derived timeout 0.6 s), the server now takes 1 s: one more try with 4 x 0.6 s.
    server.push(Reply("late", sleep_s=1.0), Reply("late", sleep_s=1.0))
    fast = {"latency_s": 0.1, "s_per_token": 0.01}
    client = ChatClient(settings(server, timeout_s=0.2, measured_speed=fast))
    assert client.request_timeout_s(20) == pytest.approx(0.6)
    assert client.chat("reasoner", [{"role": "user", "content": "hi"}], max_tokens=20).text == "late"
    assert client.usage.fallbacks["reasoner"]["longer_timeout"] == 1
    # A timeout that is the configured value (no measurement) is not stretched: it fails.
    server.push(Reply("late", sleep_s=1.0))
    plain = ChatClient(settings(server, timeout_s=0.6))
    with pytest.raises(ModelResponseError, match="no reply within 0.6 s"):
        plain.chat("reasoner", [{"role": "user", "content": "hi"}], max_tokens=20)


def test_a_probe_that_times_out_keeps_the_check_figures(server):
    from fasteqa.perception.openai.speed import measure_speed

    server.push(Reply("1"), Reply("1 2 3", sleep_s=1.0))
    quick, patient = ChatClient(settings(server, timeout_s=5.0)), ChatClient(settings(server))
    speed, reply = measure_speed(quick, patient)
    assert reply.text == "1" and speed["latency_s"] == speed["s_per_token"] > 0


def test_a_busy_server_gets_one_patient_check_before_it_is_called_dead(server):
    from fasteqa.perception.openai.speed import measure_speed

    # The one-token check times out (0.2 s: a local server still busy with another request), is
    # asked once more 4 x as patient (0.8 s), then the probe measures the speed.
    server.push(Reply("OK", sleep_s=0.4), Reply("OK", sleep_s=0.4), Reply("1 2 3"))
    quick = ChatClient(settings(server, timeout_s=0.2))
    patient = ChatClient(settings(server, timeout_s=3.0))
    speed, reply = measure_speed(quick, patient)
    assert reply.text == "1 2 3" and speed["s_per_token"] > 0 and not server.queue
    # Still no reply then: the check fails, naming the longer timeout (a hanging server fails
    # within 5 x the check's timeout).
    server.push(Reply("OK", sleep_s=1.0), Reply("OK", sleep_s=1.0))
    with pytest.raises(ModelResponseError, match="no reply within 0.8 s"):
        measure_speed(quick, patient)


def test_speed_from_llama_cpp_timings_or_from_the_wall_time():
    s = speed_from(ChatReply("1 2 3", completion_tokens=16, timings=LLAMA_TIMINGS), wall_s=2.0)
    assert s == {"latency_s": 0.25, "s_per_token": 0.1, "prompt_s_per_token": 0.005}
    cached = {**LLAMA_TIMINGS, "prompt_n": 1, "prompt_ms": 6000.0, "prompt_per_token_ms": 6000.0}
    s = speed_from(ChatReply("1 2 3", completion_tokens=16, timings=cached), wall_s=8.0)
    assert s["prompt_s_per_token"] == 0.0125  # one prompt token (the rest cached): an eighth of a token
    slow = {**LLAMA_TIMINGS, "prompt_per_token_ms": 500.0}  # 30 prompt tokens, mostly overhead
    s = speed_from(ChatReply("1 2 3", completion_tokens=16, timings=slow), wall_s=8.0)
    assert s["prompt_s_per_token"] == 0.1  # at most a generated token's time
    s = speed_from(ChatReply("1 2 3", completion_tokens=8), wall_s=2.0)  # any other server: whole wall time
    assert s == {"latency_s": 2.0, "s_per_token": 0.25, "prompt_s_per_token": 0.03125}
    s = speed_from(ChatReply("1 2 3", completion_tokens=9), wall_s=2.0, first_s=0.4)  # after the check
    assert s == {"latency_s": 0.4, "s_per_token": 0.2, "prompt_s_per_token": 0.025}


def test_preflight_measures_prints_and_the_episodes_get_the_figures(server):
    server.served_model = "qwen2.5-coder-1.5b-instruct-q4_k_m"
    server.push(Reply("1", completion_tokens=1))
    server.push(Reply("1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16", completion_tokens=16, timings=LLAMA_TIMINGS))
    cfg = FastEQAConfig().with_overrides(
        {
            "perception.reasoner": "openai",
            "perception.parser": "openai",
            "perception.openai.base_url": server.url,
            "perception.openai.model": "alias",
            "perception.openai.api_key_env": KEY_ENV,
        }
    )
    (measured,) = preflight(cfg)
    check, probe = (r.body for r in server.requests)
    assert check["max_tokens"] == 1 and probe["max_tokens"] == 16  # a dead server fails the check fast
    assert "Count from 1 to 20" in probe["messages"][0]["content"]
    assert {"parser", "reasoner"} <= set(measured.roles) and measured.speed["s_per_token"] == 0.1
    line = measured.line
    assert server.url in line and "served as 'qwen2.5-coder-1.5b-instruct-q4_k_m'" in line
    assert "10.0 tokens/s" in line and "reasoner" in line and "parser" in line
    # 2 x (latency (0: the fake answers faster than its timings say) + 1000 prompt tokens x 5 ms
    # + 512 x 100 ms) = 112.4 s
    assert "latency 0.00 s" in line and "reasoner 112.4 s" in line
    episodes = with_measured_speed(cfg, [measured])
    assert episodes.perception.openai.measured_speed == measured.speed
    assert cfg.perception.openai.measured_speed == {}  # config.json keeps what was configured


def test_errors_name_the_endpoint_used_and_the_served_model(server, monkeypatch):
    monkeypatch.setenv("OPENAI_BASE_URL", server.url)
    monkeypatch.delenv(KEY_ENV)
    server.served_model = "served-id"
    client = ChatClient(OpenAIConfig(model="gpt-4o", api_key_env=KEY_ENV, max_retries=0))
    assert client.server == server.url
    assert client.chat("reasoner", [{"role": "user", "content": "hi"}]).served_model == "served-id"
    server.push(Reply(status=500, error_message="overloaded"))
    with pytest.raises(ModelResponseError) as e:
        client.chat("reasoner", [{"role": "user", "content": "again"}])
    msg = str(e.value)
    assert server.url in msg and "api.openai.com" not in msg and "served as 'served-id'" in msg
    assert e.value.server == server.url and e.value.model == "served-id"
