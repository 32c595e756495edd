"""The openai backend against a local chat-completions server (no network)."""

from __future__ import annotations

import base64
import dataclasses
import io
import json
import logging
import pickle
import time

import numpy as np
import pytest

openai = pytest.importorskip("openai")

from fake_openai_server import FakeChatServer, Reply  # noqa: E402
from PIL import Image  # noqa: E402

from fasteqa.errors import ConfigError, ModelResponseError  # noqa: E402
from fasteqa.perception.base import QuestionParser, QuestionRelevance, Reasoner, RoomClassifier  # noqa: E402
from fasteqa.perception.cache import ResponseCache  # noqa: E402
from fasteqa.perception.openai.backend import OpenAIBackend, OpenAIConfig  # noqa: E402
from fasteqa.perception.shared.prompts import yes_probability  # noqa: E402
from fasteqa.records import MemoryItem  # noqa: E402
from fasteqa.types import Observation, ParsedQuestion, Pose, Question, Target  # noqa: E402

KEY_ENV = "FASTEQA_TEST_OPENAI_KEY"
SECRET = "sk-test-9f8e7d6c5b4a-DO-NOT-LEAK"


class StubParser:
    """Stands in for the lexical parser so the fallback wiring is tested on its own."""

    def parse(self, question, choices=None):
        return ParsedQuestion(targets=(Target("stub"),), rooms=(), question_type="other", source="lexical")


@pytest.fixture
def server():
    s = FakeChatServer()
    yield s
    s.close()


@pytest.fixture(autouse=True)
def api_key(monkeypatch):
    monkeypatch.setenv(KEY_ENV, SECRET)


def make(server, cache=None, **kw) -> OpenAIBackend:
    cfg = dict(model="fake-vlm", base_url=server.url, api_key_env=KEY_ENV, timeout_s=2.0, max_retries=2)
    cfg.update(kw)
    return OpenAIBackend(OpenAIConfig(**cfg), cache=cache, fallback_parser=StubParser())


def obs(seed: int = 0, h: int = 48, w: int = 64) -> Observation:
    rgb = np.random.default_rng(seed).integers(0, 255, (h, w, 3), dtype=np.uint8)
    return Observation(
        rgb=rgb, depth=np.ones((h, w), np.float32), T_world_camera=np.eye(4), K=np.eye(3), pose=Pose(0, 0)
    )


def memory(n: int = 2) -> list[MemoryItem]:
    return [
        MemoryItem(0, step=i, observation=obs(i), score=0.5, clip_score=0.5, vqa_score=0.5) for i in range(n)
    ]


QUESTION = Question(
    "q1", "procedural:1", "What color is the sofa?", choices=("red", "blue", "green", "black")
)
PARSED = ParsedQuestion(
    targets=(Target("sofa", "living room"),), rooms=("living room",), question_type="attribute"
)
GOOD_JSON = json.dumps(
    {
        "targets": [{"name": "Sofa", "room": "Living Room"}],
        "rooms": ["living room", "attic"],
        "question_type": "attribute",
    }
)


def image_parts(recorded) -> list[str]:
    content = recorded.body["messages"][-1]["content"]
    return [p["image_url"]["url"] for p in content if p["type"] == "image_url"]


def test_config_rejects_bad_values():
    with pytest.raises(ConfigError, match="timeout_s"):
        OpenAIConfig(timeout_s=0)
    with pytest.raises(ConfigError, match="api_key_env"):
        OpenAIConfig(api_key_env="sk-not-a-name!")
    with pytest.raises(ConfigError, match="image_detail"):
        OpenAIConfig(image_detail="ultra")
    with pytest.raises(ConfigError, match="base_url"):
        OpenAIConfig(base_url="localhost:8000")
    with pytest.raises(ConfigError, match="max_retries"):
        OpenAIConfig(max_retries=-1)


def test_missing_key_for_openai_api_is_a_config_error(monkeypatch):
    monkeypatch.delenv(KEY_ENV)
    backend = OpenAIBackend(OpenAIConfig(api_key_env=KEY_ENV))
    with pytest.raises(ConfigError, match=KEY_ENV):
        backend.p_yes(obs(), "Is there a sofa?")


def test_roles_are_served():
    b = OpenAIBackend(OpenAIConfig())
    for proto in (QuestionParser, RoomClassifier, QuestionRelevance, Reasoner):
        assert isinstance(b, proto)


def test_p_yes_from_logprobs_and_request_shape(server):
    server.push(Reply("Yes", top_logprobs={"Yes": 0.6, "No": 0.3, " yes": 0.05, "Maybe": 0.05}))
    b = make(server, max_image_side_px=32)
    p = b.p_yes(obs(h=48, w=64), "Is the stove on?")
    assert p == pytest.approx(0.65 / 0.95, rel=1e-6)
    assert b.p_yes_source == {"logprobs": 1}
    body = server.requests[0].body
    assert body["temperature"] == 0 and body["seed"] == 0 and body["model"] == "fake-vlm"
    assert body["logprobs"] is True and body["top_logprobs"] == 10
    assert "Is the stove on?" in body["messages"][0]["content"][0]["text"]
    (url,) = image_parts(server.requests[0])
    assert url.startswith("data:image/jpeg;base64,")
    sent = Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1])))
    assert sent.size == (32, 24)  # max side 32, aspect kept
    assert server.requests[0].headers["authorization"] == f"Bearer {SECRET}"


def test_p_yes_without_logprobs_is_parsed_and_flagged(server):
    server.push(Reply("No, it is not.", top_logprobs={"No": 0.9, "Yes": 0.1}, send_logprobs=False))
    server.push(Reply("Yes."))
    b = make(server)
    assert b.p_yes(obs(), "q?") == 0.0
    assert b.p_yes(obs(), "q?") == 1.0
    assert b.p_yes_source == {"text": 2}


def test_server_rejecting_logprobs_turns_them_off(server):
    server.reject_logprobs = True
    server.push(Reply("Yes"), Reply("No"))
    b = make(server)
    assert b.p_yes(obs(), "q?") == 1.0
    assert b.p_yes(obs(), "q?") == 0.0
    assert len(server.requests) == 3  # rejected, resent, then sent without logprobs directly
    assert "logprobs" not in server.requests[2].body
    assert b.fallbacks["logprobs"] == 1


def test_yes_probability_edge_cases():
    assert yes_probability(None) is None
    assert yes_probability(((("Maybe", 0.0),),)) is None
    # whitespace first token is skipped
    assert yes_probability(((("\n", 0.0),), (("No", np.log(0.5)), ("yes", np.log(0.5))))) == pytest.approx(
        0.5
    )


def test_parser_json_mode_and_vocabulary_filter(server):
    server.push(Reply(GOOD_JSON))
    b = make(server)
    parsed = b.parse("What color is the sofa in the living room?")
    assert parsed.targets == (Target("sofa", "living room"),)
    assert parsed.rooms == ("living room",)  # "attic" is not in the vocabulary
    assert parsed.question_type == "attribute" and parsed.source == "fake-vlm"
    fmt = server.requests[0].body["response_format"]
    assert fmt["type"] == "json_schema" and fmt["json_schema"]["name"] == "parser"
    schema = fmt["json_schema"]["schema"]
    assert schema["properties"]["targets"]["minItems"] == 1
    assert "living room" in schema["properties"]["rooms"]["items"]["enum"]


def test_json_mode_rejected_falls_back_without_it(server):
    server.reject_response_format = True
    server.push(Reply(GOOD_JSON), Reply(GOOD_JSON))
    b = make(server)
    assert b.parse("What color is the sofa?").targets[0].name == "sofa"
    # json_schema rejected, json_object rejected, then plain text
    assert [(r.body.get("response_format") or {}).get("type") for r in server.requests] == [
        "json_schema",
        "json_object",
        None,
    ]
    assert b.fallbacks["json_schema"] == 1 and b.fallbacks["json_mode"] == 1
    assert b.usage.fallbacks["parser"] == {"json_schema": 1, "json_mode": 1}


def test_json_schema_rejected_falls_back_to_json_object(server):
    server.reject_json_schema = True
    server.push(Reply(GOOD_JSON), Reply(GOOD_JSON))
    b = make(server)
    assert b.parse("What color is the sofa?").source == "fake-vlm"
    assert b.parse("Where is the sofa?").source == "fake-vlm"
    kinds = [(r.body.get("response_format") or {}).get("type") for r in server.requests]
    assert kinds == ["json_schema", "json_object", "json_object"]  # schema off for good, JSON mode kept
    assert dict(b.fallbacks) == {"json_schema": 1}


def test_json_schema_off_by_config_asks_json_object(server):
    server.push(Reply(GOOD_JSON))
    make(server, json_schema=False).parse("What color is the sofa?")
    assert server.requests[0].body["response_format"] == {"type": "json_object"}


def test_other_400_is_an_error_of_that_call_only(server):
    server.push(
        Reply(status=400, error_message="This model's maximum context length is 4096 tokens"),
        Reply(GOOD_JSON),
    )
    b = make(server)
    with pytest.raises(ModelResponseError) as e:
        b.classify(obs(), ["kitchen", "bedroom"])
    assert e.value.kind == "http 400"
    assert b.parse("What color is the sofa?").source == "fake-vlm"
    assert server.requests[1].body["response_format"]["type"] == "json_schema"  # nothing turned off
    assert not b.fallbacks
    server.push(Reply(status=400, error_message="image too large"), Reply("Yes", top_logprobs={"Yes": 0.9}))
    with pytest.raises(ModelResponseError):
        b.p_yes(obs(), "q?")
    b.p_yes(obs(), "q?")
    assert server.requests[-1].body["logprobs"] is True and not b.fallbacks


def test_served_model_id_is_recorded_and_names_the_parse(server):
    server.served_model = "qwen2.5-1.5b-instruct-q4_k_m.gguf"
    server.push(Reply(GOOD_JSON), Reply("No", top_logprobs={"No": 0.9, "Yes": 0.1}))
    b = make(server, model="gpt-4o")
    assert b.parse("What color is the sofa?").source == "qwen2.5-1.5b-instruct-q4_k_m.gguf"
    b.p_yes(obs(), "q?")
    prov = b.usage.provenance()
    assert prov["parser"] == {"served:qwen2.5-1.5b-instruct-q4_k_m.gguf": 1}
    assert prov["question_relevance"] == {"served:qwen2.5-1.5b-instruct-q4_k_m.gguf": 1}


def test_p_yes_from_text_counts_a_fallback(server):
    server.push(Reply("No", send_logprobs=False))
    b = make(server)
    assert b.p_yes(obs(), "q?") == 0.0
    assert b.usage.fallbacks["question_relevance"] == {"p_yes_text": 1}


def test_malformed_json_repaired_without_reasking(server):
    server.push(Reply(f"Here you go:\n```json\n{GOOD_JSON}\n```\nAnything else?"))
    b = make(server)
    assert b.parse("What color is the sofa?").targets[0].name == "sofa"
    assert len(server.requests) == 1


def test_malformed_json_reasked_once(server):
    server.push(Reply('{"targets": [{"name": "sofa", '), Reply(GOOD_JSON))
    b = make(server)
    assert b.parse("What color is the sofa?").source == "fake-vlm"
    second = server.requests[1].body["messages"]
    assert [m["role"] for m in second] == ["user", "assistant", "user"]
    assert "could not be read as a JSON object" in second[2]["content"]
    assert b.usage.calls["parser"] == 2


def test_malformed_json_twice_falls_back_to_lexical(server):
    server.push(Reply("not json"), Reply('{"targets": []}'))
    b = make(server)
    parsed = b.parse("What color is the sofa?")
    assert parsed.source == "fallback" and parsed.targets == (Target("stub"),)
    assert len(server.requests) == 2 and b.fallbacks["parser"] == 1


def test_real_lexical_fallback(server):
    lexical = pytest.importorskip("fasteqa.perception.lexical.parser")
    server.push(Reply("I'm sorry, but I can't help with that."))
    b = OpenAIBackend(OpenAIConfig(model="m", base_url=server.url, api_key_env=KEY_ENV))
    parsed = b.parse("Where is the microwave?")
    assert parsed.source == "fallback" and parsed.targets
    assert len(server.requests) == 1  # a refusal is not re-asked
    assert isinstance(lexical.LexicalParser().parse("Where is the microwave?"), ParsedQuestion)


def test_refusals_raise_model_response_error(server):
    server.push(Reply("I'm sorry, but I can't help with that."))
    b = make(server)
    with pytest.raises(ModelResponseError, match="refused"):
        b.classify(obs(), ["kitchen", "bedroom"])
    server.push(Reply("", refusal="I cannot assist with this request."))
    with pytest.raises(ModelResponseError, match="refused"):
        b.answer(QUESTION, PARSED, memory(1))
    server.push(Reply("I can't help with that."))
    with pytest.raises(ModelResponseError, match="refused"):
        b.p_yes(obs(), "q?")


def test_429_then_success_is_retried_by_the_client(server):
    server.push(
        Reply(status=429, error_message="rate limited", headers={"retry-after-ms": "5"}), Reply("Yes")
    )
    b = make(server)
    assert b.p_yes(obs(), "q?") == 1.0
    assert len(server.requests) == 2
    assert b.usage.calls["question_relevance"] == 1


def test_500_surfaces_as_model_response_error_after_retries(server):
    server.default = lambda body: Reply(status=500, error_message="boom", headers={"retry-after-ms": "5"})
    b = make(server, max_retries=1)
    with pytest.raises(ModelResponseError, match="InternalServerError") as info:
        b.classify(obs(), ["kitchen"])
    assert isinstance(info.value.__cause__, openai.InternalServerError)
    assert len(server.requests) == 2
    assert b.usage.calls["room_classifier"] == 0


def test_timeout_surfaces_as_model_response_error(server):
    server.default = lambda body: Reply("Yes", sleep_s=0.6)
    b = make(server, timeout_s=0.1, max_retries=1)
    t0 = time.perf_counter()
    want = r"question_relevance.*fake-vlm.*127.0.0.1.*\(timeout\)"
    with pytest.raises(ModelResponseError, match=want) as info:
        b.p_yes(obs(), "q?")
    assert isinstance(info.value.__cause__, openai.APITimeoutError)
    assert time.perf_counter() - t0 < 2.5
    assert len(server.requests) == 2  # the client retried the timed-out request once


def test_room_classifier_json_and_text(server):
    server.push(
        Reply('{"rooms": ["Kitchen", "garage", "dining room"]}'), Reply("I see a bedroom and a hallway.")
    )
    b = make(server)
    vocab = ["kitchen", "dining room", "bedroom", "hallway"]
    assert [d.room for d in b.classify(obs(), vocab)] == ["kitchen", "dining room"]
    assert [d.room for d in b.classify(obs(), vocab)] == ["bedroom", "hallway"]


def test_stop_decision_and_images(server):
    server.push(
        Reply("The sofa is clearly blue.\nStop: yes"), Reply("Not seen yet.\n**Stop:** no"), Reply("hmm")
    )
    b = make(server, readable_decisions=False)  # follow-ups: test_readable_decisions
    d = b.should_stop(QUESTION, PARSED, memory(2), current=obs(9))
    assert d.stop is True and "clearly blue" in d.reasoning
    assert len(image_parts(server.requests[0])) == 3
    text = server.requests[0].body["messages"][0]["content"][0]["text"]
    assert (
        "What color is the sofa?" in text and "A. red; B. blue" in text and "sofa in the living room" in text
    )
    assert b.should_stop(QUESTION, PARSED, memory(1)).stop is False
    assert b.should_stop(QUESTION, PARSED, memory(1)).stop is False
    assert b.fallbacks["unread_stop"] == 1


def test_answer_cot_and_no_cot(server):
    server.push(
        Reply("Picture 1 shows a blue sofa.\nAnswer: (B) blue"), Reply("Answer: green"), Reply("no idea")
    )
    b = make(server, readable_decisions=False)  # follow-ups: test_readable_decisions
    a = b.answer(QUESTION, PARSED, memory(2))
    assert a.answer == "B" and "blue sofa" in a.reasoning
    assert "step by step" in server.requests[0].body["messages"][0]["content"][0]["text"]
    a = b.answer(QUESTION, PARSED, memory(2), chain_of_thought=False)
    assert a.answer == "C" and a.reasoning == ""
    assert "step by step" not in server.requests[1].body["messages"][0]["content"][0]["text"]
    assert b.answer(QUESTION, PARSED, memory(1)).answer == ""
    open_q = dataclasses.replace(QUESTION, choices=None)
    server.push(Reply("It looks navy.\nAnswer: dark blue"))
    assert b.answer(open_q, PARSED, memory(1)).answer == "dark blue"


def test_judge_and_custom_prompt(server, tmp_path):
    server.push(Reply("Both say blue.\nScore: 4"), Reply("5"), Reply("great"))
    b = make(server)
    assert b.score("What color?", "blue", "navy blue", ["light blue"]) == 4
    assert "light blue" in server.requests[0].body["messages"][0]["content"]
    custom = tmp_path / "judge.txt"
    custom.write_text("Q={question} A={answer} P={prediction}. Rate 1-5.")
    b2 = make(server, judge_prompt_file=str(custom))
    assert b2.score("What color?", "blue", "red") == 5
    assert server.requests[1].body["messages"][0]["content"] == "Q=What color? A=blue P=red. Rate 1-5."
    with pytest.raises(ModelResponseError, match="score"):
        b.score("What color?", "blue", "red")


def test_accounting_per_role(server):
    server.push(
        Reply("Yes", prompt_tokens=100, completion_tokens=1),
        Reply('{"rooms": []}', prompt_tokens=90, completion_tokens=5),
        Reply("Yes", prompt_tokens=100, completion_tokens=1),
    )
    b = make(server)
    b.p_yes(obs(), "q?")
    b.classify(obs(), ["kitchen"])
    b.p_yes(obs(1), "q?")
    snap = b.usage.snapshot()
    assert snap["question_relevance"] == {
        "calls": 2,
        "prompt_tokens": 200,
        "completion_tokens": 2,
        "cached": 0,
    }
    assert snap["room_classifier"] == {"calls": 1, "prompt_tokens": 90, "completion_tokens": 5, "cached": 0}


def test_cache_makes_reruns_free(server, tmp_path):
    server.default = lambda body: Reply("Yes", top_logprobs={"Yes": 0.8, "No": 0.2})
    cache = ResponseCache(tmp_path / "cache")
    b = make(server, cache=cache)
    p1 = b.p_yes(obs(), "q?")
    b2 = make(server, cache=ResponseCache(tmp_path / "cache"))  # a rerun: new process, same directory
    assert b2.p_yes(obs(), "q?") == p1 == pytest.approx(0.8)
    assert len(server.requests) == 1
    assert b2.usage.snapshot()["question_relevance"] == {
        "calls": 1,
        "prompt_tokens": 0,
        "completion_tokens": 0,
        "cached": 1,
    }
    b2.p_yes(obs(5), "q?")  # another image: a miss
    b2.p_yes(obs(), "another question?")  # another prompt: a miss
    assert len(server.requests) == 3
    off = make(server, cache=ResponseCache(tmp_path / "cache", enabled=False))
    off.p_yes(obs(), "q?")
    assert len(server.requests) == 4


def test_trials_are_separate_samples_with_the_cache_on(server, tmp_path):
    server.default = lambda body: Reply("Yes", top_logprobs={"Yes": 0.8, "No": 0.2})
    b = make(server, cache=ResponseCache(tmp_path / "cache"), seed=7)
    b.p_yes(obs(), "q?")  # trial 0 (never told): the config's seed
    b.set_trial(0)
    b.p_yes(obs(), "q?")  # trial 0 again: a cache hit
    assert len(server.requests) == 1 and server.requests[0].body["seed"] == 7
    b.set_trial(2)
    b.p_yes(obs(), "q?")  # trial 2: its own sample, with its own seed and cache entry
    assert len(server.requests) == 2 and server.requests[1].body["seed"] == 9
    b.p_yes(obs(), "q?")
    assert len(server.requests) == 2  # and trial 2's reply is cached apart
    unseeded = make(server, cache=None, seed=None)
    unseeded.p_yes(obs(), "q?")
    unseeded.set_trial(1)
    unseeded.p_yes(obs(), "q?")
    assert "seed" not in server.requests[2].body and server.requests[3].body["seed"] == 1


def test_api_key_never_leaks(server, tmp_path, caplog):
    caplog.set_level(logging.DEBUG)
    server.default = lambda body: Reply(
        "Yes\nStop: yes\nAnswer: B\nScore: 3", top_logprobs={"Yes": 0.7, "No": 0.3}
    )
    cache = ResponseCache(tmp_path / "run" / "cache")
    b = make(server, cache=cache, max_retries=0)
    b.parse("Where is the sofa?")
    b.classify(obs(), ["kitchen"])
    b.p_yes(obs(), "q?")
    b.should_stop(QUESTION, PARSED, memory(1), obs(3))
    result = b.answer(QUESTION, PARSED, memory(1))
    b.score("q", "a", "b")
    errors = []
    server.push(Reply(status=401, error_message=f"Incorrect API key provided: {SECRET}."))
    with pytest.raises(ModelResponseError) as info:
        b.p_yes(obs(7), "q?")
    errors.append(str(info.value))
    # A run-like directory: resolved config, usage and a result row, as the runner writes them.
    run = tmp_path / "run"
    (run / "config.json").write_text(json.dumps({"openai": dataclasses.asdict(b.config), "repr": repr(b)}))
    row = {"answer": result.answer, "reasoning": result.raw, "tokens": b.usage.snapshot(), "error": errors[0]}
    (run / "results.jsonl").write_text(json.dumps(row) + "\n")
    assert server.requests[0].headers["authorization"] == f"Bearer {SECRET}"  # the key was in play
    assert len(cache) >= 5
    texts = [p.read_text() for p in run.rglob("*") if p.is_file()] + [caplog.text, *errors, repr(b)]
    assert caplog.records  # something was logged at all
    for t in texts:
        assert SECRET not in t
    assert "***" in errors[0]
    assert SECRET.encode() not in pickle.dumps(b)  # pickled for worker processes: no key inside
    assert pickle.loads(pickle.dumps(b)).p_yes(obs(8), "q?") == pytest.approx(0.7)


def test_backend_passes_the_conformance_checker(server):
    from fasteqa.perception.check import check_perception

    # One reply every role can read: parser JSON, rooms, stop and answer lines, a rating.
    content = (
        '{"targets": [{"name": "sofa", "room": "living room"}], "rooms": ["living room"], '
        '"question_type": "location"}\nStop: yes\nAnswer: A\nScore: 4'
    )
    server.default = lambda body: Reply(content, top_logprobs={"Yes": 0.7, "No": 0.3})
    b = make(server)
    roles = ("parser", "captioner", "room_classifier", "question_relevance", "reasoner", "judge", "chooser")
    assert check_perception(b) == roles
    assert b.p_yes_source["logprobs"] > 0 and not b.fallbacks


def test_images_go_at_the_observation_resolution_by_default(server):
    server.push(Reply("Stop: no"))
    b = make(server)
    b.should_stop(QUESTION, PARSED, memory(1), obs(h=120, w=160))
    for url in image_parts(server.requests[0]):
        img = Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1])))
        assert img.size in ((64, 48), (160, 120))  # as observed, not downscaled


def test_max_images_per_request_drops_lowest_scores_first(server):
    items = [
        MemoryItem(0, step=i, observation=obs(i), score=s, clip_score=s, vqa_score=s)
        for i, s in enumerate([0.9, 0.2, 0.5, 0.2])
    ]
    server.push(Reply("Stop: no"), Reply("Answer: A"))
    b = make(server, max_images_per_request=3)
    b.should_stop(QUESTION, PARSED, items, obs(9))  # current view + the two best memory views
    assert len(image_parts(server.requests[0])) == 3
    b.answer(QUESTION, PARSED, items)  # three memory views: the later of the two 0.2 views dropped
    sent = image_parts(server.requests[1])
    assert len(sent) == 3
    expected = OpenAIBackend(b.config)._content("x", [items[i].observation.rgb for i in (0, 1, 2)])[0]
    assert sent == [p["image_url"]["url"] for p in expected[1:]]
    assert b.usage.fallbacks["reasoner"] == {"images_dropped": 3}
    with pytest.raises(ConfigError, match="max_images_per_request"):
        OpenAIConfig(max_images_per_request=0)


def test_reference_prompt_set_parses_and_adds_the_comparison_line(server):
    from fasteqa.perception.config import PerceptionConfig

    settings = OpenAIConfig(model="fake-vlm", base_url=server.url, api_key_env=KEY_ENV, timeout_s=2.0)
    config = PerceptionConfig(parser="openai", reasoner="openai", prompt_set="reference")
    b = OpenAIBackend.from_config(config, settings=settings, fallback_parser=StubParser())
    assert b.prompts.name == "reference"
    reply = {"targets": [{"name": "mug", "room": None}], "rooms": ["kitchen"], "question_type": "location"}
    server.push(Reply(json.dumps(reply)))
    parsed = b.parse("Where is my mug?")
    assert parsed.targets == (Target("mug"),) and parsed.rooms == ("kitchen",) and parsed.source == "fake-vlm"
    sent = server.requests[0].body["messages"][0]["content"]
    assert "Five examples." in sent and "Where is my mug?" in sent and "rather than an empty list" in sent

    compare = ParsedQuestion(
        (Target("bed", "master bedroom"), Target("bed", "guest bedroom")), ("bedroom",), "comparison"
    )
    question = Question("q2", "procedural:1", "Is the master bed bigger?", choices=("yes", "no"))
    server.push(Reply("Answer: A"), Reply("Answer: B"))
    assert b.answer(question, compare, memory(1)).answer == "A"
    assert b.answer(question, PARSED, memory(1)).answer == "B"
    first, second = (r.body["messages"][0]["content"][0]["text"] for r in server.requests[1:3])
    line = "set the bed in the master bedroom against each other object in turn (bed in the guest bedroom)"
    assert line in first and "set the" not in second
    per_role = OpenAIBackend(
        dataclasses.replace(settings, roles={"judge": {"model": "judge-model"}}), prompt_set="reference"
    ).for_role("judge")
    assert per_role.prompts.name == "reference"
    with pytest.raises(ConfigError, match="valid: default, reference"):
        OpenAIBackend(settings, prompt_set="paper")
