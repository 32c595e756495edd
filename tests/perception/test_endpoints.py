"""Per-role endpoints of the openai backend (perception.openai.roles): the reasoner on one server,
the judge on another, each with its own client; checked like the shared settings."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("openai")

from fake_openai_server import FakeChatServer, Reply  # noqa: E402

from fasteqa.config import FastEQAConfig  # noqa: E402
from fasteqa.errors import ConfigError, ModelResponseError  # noqa: E402
from fasteqa.perception.factory import build_perception  # noqa: E402
from fasteqa.perception.openai.backend import OpenAIConfig  # noqa: E402

KEY_ENV = "FASTEQA_TEST_OPENAI_KEY"
JUDGE_KEY_ENV = "FASTEQA_TEST_JUDGE_KEY"


@pytest.fixture
def servers():
    local, judge = FakeChatServer(), FakeChatServer(default=lambda body: Reply("Score: 4"))
    yield local, judge
    local.close()
    judge.close()


@pytest.fixture(autouse=True)
def keys(monkeypatch):
    monkeypatch.setenv(KEY_ENV, "sk-local-key")
    monkeypatch.setenv(JUDGE_KEY_ENV, "sk-judge-key")


def config(local, judge) -> FastEQAConfig:
    roles = {"judge": {"base_url": judge.url, "model": "judge-model", "api_key_env": JUDGE_KEY_ENV}}
    return FastEQAConfig().with_overrides(
        {
            "perception.parser": "openai",
            "perception.reasoner": "openai",
            "perception.judge": "openai",
            "perception.openai.base_url": local.url,
            "perception.openai.model": "local-model",
            "perception.openai.api_key_env": KEY_ENV,
            "perception.openai.roles": roles,
        }
    )


def test_judge_and_reasoner_on_separate_endpoints(servers):
    local, judge = servers
    cfg = config(local, judge)
    p = build_perception(cfg.perception)
    assert p.judge is not p.reasoner and p.parser is p.reasoner
    assert p.judge.score("What color is the sofa?", "red", "red") == 4
    parsed = {"targets": [{"name": "sofa", "room": None}], "rooms": [], "question_type": "attribute"}
    local.push(Reply(json.dumps(parsed)))
    assert p.parser.parse("What color is the sofa?").source == "local-model"
    assert [r.body["model"] for r in judge.requests] == ["judge-model"]
    assert [r.body["model"] for r in local.requests] == ["local-model"]
    assert judge.requests[0].headers["authorization"] == "Bearer sk-judge-key"
    assert local.requests[0].headers["authorization"] == "Bearer sk-local-key"
    usage = p.usage()
    assert usage["judge"]["calls"] == 1 and usage["parser"]["calls"] == 1
    text = json.dumps(cfg.to_dict())  # config.json holds variable names, never keys
    assert "sk-judge-key" not in text and "sk-local-key" not in text and JUDGE_KEY_ENV in text


def test_preflight_checks_each_endpoint(servers):
    from fasteqa.evaluate import preflight

    local, judge = servers
    cfg = config(local, judge)
    judge.push(Reply(status=500, error_message="down"), Reply(status=500), Reply(status=500))
    with pytest.raises(ModelResponseError, match=r"\(judge\)") as e:
        preflight(cfg)
    assert judge.url in str(e.value)
    assert len(local.requests) == 2  # the shared endpoint answered its own check and speed probe


def test_bad_overrides_are_config_errors():
    with pytest.raises(ConfigError, match="unknown role 'room_heatmap'"):
        OpenAIConfig(roles={"room_heatmap": {"model": "x"}})
    with pytest.raises(ConfigError, match="must set only"):
        OpenAIConfig(roles={"judge": {"temperature": 1.0}})
    with pytest.raises(ConfigError, match="base_url"):
        OpenAIConfig(roles={"judge": {"base_url": "localhost:8000"}})
    assert OpenAIConfig(roles={"judge": {"model": "gpt-4o"}}).for_role("judge").model == "gpt-4o"
    assert OpenAIConfig().for_role("judge").model == "gpt-4o"
