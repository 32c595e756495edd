"""Every decision readable while the server answers (``perception.openai.readable_decisions``),
the stop check's bounded reasoning, and one structured request per view (``joint_view``), against
the recorded fake chat server."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

openai = pytest.importorskip("openai")

from fake_openai_server import FakeChatServer, Reply  # noqa: E402

from fasteqa.perception.base import Perception, joint_sensing  # noqa: E402
from fasteqa.perception.openai.backend import OpenAIBackend, OpenAIConfig  # noqa: E402
from fasteqa.perception.shared.concurrent import sense_view  # noqa: E402
from fasteqa.records import MemoryItem  # noqa: E402
from fasteqa.types import Observation, ParsedQuestion, Pose, Question, Target  # noqa: E402

KEY_ENV = "FASTEQA_TEST_OPENAI_KEY"
QUESTION = Question(
    "q1", "procedural:1", "What color is the sofa?", choices=("red", "blue", "green", "black")
)
OPEN = dataclasses.replace(QUESTION, choices=None)
PARSED = ParsedQuestion(
    targets=(Target("sofa", "living room"),), rooms=("living room",), question_type="attribute"
)


@pytest.fixture
def server():
    s = FakeChatServer()
    yield s
    s.close()


@pytest.fixture(autouse=True)
def api_key(monkeypatch):
    monkeypatch.setenv(KEY_ENV, "sk-test")


def make(server, **kw) -> OpenAIBackend:
    cfg = dict(model="fake", base_url=server.url, api_key_env=KEY_ENV, timeout_s=5.0, max_retries=0)
    cfg.update(kw)
    return OpenAIBackend(OpenAIConfig(**cfg))


def obs(caption: str | None = None, seed: int = 0) -> Observation:
    rgb = np.random.default_rng(seed).integers(0, 255, (24, 32, 3), dtype=np.uint8)
    return Observation(
        rgb=rgb, depth=np.ones((24, 32), np.float32), T_world_camera=np.eye(4), K=np.eye(3),
        pose=Pose(0, 0), caption=caption,
    )


def memory(n: int = 2) -> list[MemoryItem]:
    views = [obs(f"a living room with a blue sofa ({i})", i) for i in range(n)]
    return [MemoryItem(0, i, v, 0.5, 0.5, 0.5) for i, v in enumerate(views)]


def follow_ups(server) -> list[dict]:
    return [r.body for r in server.requests[1:]]


# ----------------------------------------------------------------------------- multiple choice


def test_answer_line_read_without_a_follow_up(server):
    server.push(Reply("The sofa is blue.\nAnswer: B"))
    b = make(server)
    assert b.answer(QUESTION, PARSED, memory()).answer == "B"
    assert len(server.requests) == 1 and not b.fallbacks


def test_unreadable_answer_asks_a_constrained_follow_up(server):
    server.push(Reply("The views show a sofa; it could be several colours"), Reply('{"answer": "C"}'))
    b = make(server)
    a = b.answer(QUESTION, PARSED, memory())
    assert a.answer == "C" and "several colours" in a.reasoning
    (body,) = follow_ups(server)
    fmt = body["response_format"]
    assert fmt["type"] == "json_schema"
    assert fmt["json_schema"]["schema"]["properties"]["answer"]["enum"] == ["A", "B", "C", "D"]
    assert body["max_tokens"] == 24 and body["logprobs"] is True
    roles = [m["role"] for m in body["messages"]]
    assert roles == ["user", "assistant", "user"]  # the reasoning is the context
    assert body["messages"][0] == server.requests[0].body["messages"][0]  # same prefix: prompt cache
    assert "several colours" in body["messages"][1]["content"]
    assert b.fallbacks["unread_answer"] == 1 and b.fallbacks["answer_follow_up"] == 1
    assert b.usage.fallbacks["reasoner"]["answer_follow_up"] == 1


def test_follow_up_unreadable_takes_the_highest_logprob_letter(server):
    positions = [{'{"': 0.99, "{": 0.01}, {"answer": 0.99}, {'":"': 0.99}, {"D": 0.6, "B": 0.3, "A": 0.1}]
    server.push(Reply("no verdict here"), Reply("{garbled", positions=positions))
    b = make(server)
    assert b.answer(QUESTION, PARSED, memory()).answer == "D"
    assert b.fallbacks["answer_logprobs"] == 1


def test_no_logprobs_takes_the_option_the_reasoning_names_last(server):
    server.push(Reply("At first I thought red, but the second view shows a green sofa."), Reply("..."))
    b = make(server)
    assert b.answer(QUESTION, PARSED, memory()).answer == "C"
    assert b.fallbacks["answer_mentioned"] == 1


def test_prediction_is_never_empty_while_the_server_answers(server):
    server.push(Reply("The views are unclear."), Reply("..."))
    b = make(server)
    assert b.answer(QUESTION, PARSED, memory()).answer == "A"
    assert b.fallbacks["answer_first_choice"] == 1


def test_off_keeps_the_empty_prediction(server):
    server.push(Reply("The views are unclear."))
    b = make(server, readable_decisions=False)
    assert b.answer(QUESTION, PARSED, memory()).answer == ""
    assert len(server.requests) == 1


# ----------------------------------------------------------------------------- open questions


def test_open_answer_without_an_answer_line_asks_for_the_short_answer(server):
    server.push(Reply("The views show a sofa in the living room.\nIt is a dark shade."), Reply("navy blue\n"))
    b = make(server)
    assert b.answer(OPEN, PARSED, memory()).answer == "navy blue"
    (body,) = follow_ups(server)
    assert "short answer" in body["messages"][-1]["content"] and "response_format" not in body
    assert b.fallbacks["answer_follow_up"] == 1


def test_open_answer_line_is_read_directly(server):
    server.push(Reply("It looks navy.\nAnswer: dark blue"))
    assert make(server).answer(OPEN, PARSED, memory()).answer == "dark blue"
    assert len(server.requests) == 1


# ----------------------------------------------------------------------------- the stop check


def test_unreadable_stop_asks_a_yes_no_follow_up(server):
    server.push(Reply("The sofa is visible and clearly blue"), Reply('{"stop": "yes"}'))
    b = make(server, vision=False)
    d = b.should_stop(QUESTION, PARSED, memory(), current=obs("a hallway"))
    assert d.stop is True
    (body,) = follow_ups(server)
    assert body["response_format"]["json_schema"]["schema"]["properties"]["stop"]["enum"] == ["yes", "no"]
    assert b.fallbacks["unread_stop"] == 1 and b.fallbacks["stop_follow_up"] == 1


def test_stop_from_logprobs_then_continue(server):
    positions = [{'{"': 0.99}, {"stop": 0.99}, {'":"': 0.99}, {"no": 0.7, "yes": 0.3}]
    server.push(Reply("hmm"), Reply("{", positions=positions), Reply("hmm"), Reply("..."))
    b = make(server, vision=False)
    assert b.should_stop(QUESTION, PARSED, memory()).stop is False
    assert b.fallbacks["stop_logprobs"] == 1
    assert b.should_stop(QUESTION, PARSED, memory()).stop is False  # nothing readable: continue
    assert b.fallbacks["unread_stop"] == 2


def test_bounded_stop_reasoning(server):
    server.push(Reply("Blue sofa seen.\nStop: yes"))
    b = make(server, vision=False, stop_max_tokens=96)
    assert b.should_stop(QUESTION, PARSED, memory(), current=obs("a hallway")).stop is True
    body = server.requests[0].body
    assert body["max_tokens"] == 96
    text = body["messages"][0]["content"]
    assert "at most 57 words" in text and '"Stop: yes"' in text


# ----------------------------------------------------------------------------- one request per view


def _perception(b: OpenAIBackend) -> Perception:
    return Perception(
        parser=b,
        room_classifier=b.for_role("room_classifier"),
        target_relevance=b.for_role("target_relevance"),
        question_relevance=b.for_role("question_relevance"),
        room_heatmap=b.for_role("room_heatmap"),
        reasoner=b,
    )


def test_joint_view_is_one_structured_request(server):
    said = {"rooms": ["living room"], "target_1": "yes", "target_2": "no", "answers_question": "yes"}
    reply = json.dumps(said)
    yes_no = [{"yes": 0.8, "no": 0.2}, {"x": 0.99}, {"no": 0.9, "yes": 0.1}, {"yes": 0.6, "no": 0.4}]
    positions = [{"x": 0.99}] * 5 + yes_no
    server.push(Reply(reply, positions=positions))
    b = make(server, vision=False, joint_view=True)
    p = _perception(b)
    assert joint_sensing(p) is b
    rooms, clip, vqa = sense_view(p, obs("a living room with a blue sofa"), ("kitchen", "living room"),
                                  ["sofa", "lamp"], QUESTION.question)
    assert [r.room for r in rooms] == ["living room"]
    assert clip == pytest.approx([0.8, 0.1]) and vqa == pytest.approx(0.6)
    (req,) = server.requests
    schema = req.body["response_format"]["json_schema"]["schema"]
    assert list(schema["properties"]) == ["rooms", "target_1", "target_2", "answers_question"]
    text = req.body["messages"][0]["content"]
    assert text.index(QUESTION.question) < text.index("a blue sofa")  # static part first
    assert b.usage.calls["room_classifier"] == 1 and len(b.usage.calls) == 1


def test_joint_view_values_without_logprobs_and_split_on_garbage(server):
    server.push(Reply(json.dumps({"rooms": [], "target_1": "no", "answers_question": "yes"})))
    b = make(server, vision=False, joint_view=True)
    p = _perception(b)
    rooms, clip, vqa = sense_view(p, obs("a hallway"), ("kitchen",), ["sofa"], QUESTION.question)
    assert rooms == [] and list(clip) == [0.0] and vqa == 1.0
    assert b.usage.fallbacks["room_classifier"]["p_yes_text"] == 1
    server.push(Reply("not json"), Reply('{"rooms": ["kitchen"]}'), Reply("Yes"), Reply("No"))
    rooms, clip, vqa = sense_view(p, obs("a kitchen"), ("kitchen",), ["sofa"], QUESTION.question)
    assert [r.room for r in rooms] == ["kitchen"] and list(clip) == [1.0] and vqa == 0.0
    assert b.fallbacks["joint_view_split"] == 1


def test_joint_view_off_or_with_vision_keeps_separate_requests(server):
    for kw in ({"vision": False}, {"vision": True, "joint_view": True}):
        b = make(server, **kw)
        p = _perception(b) if not kw["vision"] else None
        if p is not None:
            assert joint_sensing(p) is None
        else:
            assert not b.senses_jointly(b, b)
