"""Prompt templates and the reading of model replies."""

from __future__ import annotations

import hashlib
import json
import re

import numpy as np
import pytest

from fasteqa.errors import ConfigError
from fasteqa.perception.shared import prompts
from fasteqa.records import MemoryItem
from fasteqa.types import QUESTION_TYPES, Observation, ParsedQuestion, Pose, Question, Target

REQUIRED = {
    "parse_question",
    "json_retry",
    "classify_room",
    "question_relevance",
    "stop",
    "answer",
    "answer_no_cot",
    "judge",
}
MC = Question(
    "q", "procedural:0", "How many chairs are in the kitchen?", choices=("one", "two", "three", "four")
)
PARSED = ParsedQuestion(targets=(Target("chair", "kitchen"),), rooms=("kitchen",), question_type="count")


def _memory(n: int) -> list[MemoryItem]:
    o = Observation(
        np.zeros((4, 4, 3), np.uint8), np.zeros((4, 4), np.float32), np.eye(4), np.eye(3), Pose(0, 0)
    )
    return [
        MemoryItem(0, step=3 + i, observation=o, score=0.5, clip_score=0.5, vqa_score=0.5) for i in range(n)
    ]


# The fields each backend passes to each template.
FIELDS = {
    "parse_question": prompts.parser_fields("Where is the mug?", None, ["kitchen", "bedroom"]),
    "json_retry": {},
    "classify_room": {"rooms": "kitchen, bedroom"},
    "question_relevance": {"question": "Where is the mug?"},
    "stop": prompts.reasoner_fields(MC, PARSED, _memory(2), current=True),
    "answer": prompts.reasoner_fields(MC, PARSED, _memory(2)),
    "answer_no_cot": prompts.reasoner_fields(MC, PARSED, _memory(2)),
    "judge": {"question": "q", "answer": "a", "extra_answers": "(none)", "prediction": "p"},
}


def test_required_templates_exist_and_render_completely():
    assert set(prompts.template_names()) >= REQUIRED
    for name, fields in FIELDS.items():
        assert prompts.placeholders(prompts.load(name)) <= set(fields), name
        text = prompts.render(name, **fields)
        assert not prompts.placeholders(text), f"{name} left a placeholder"


def test_missing_field_and_unknown_template_are_clear_errors():
    with pytest.raises(ConfigError, match="question"):
        prompts.render("question_relevance")
    with pytest.raises(ConfigError, match="unknown prompt template 'nope'; valid: .*judge"):
        prompts.load("nope")
    assert prompts.render_text("a {x} b {y}", x=1, y="two", unused=3) == "a 1 b two"


def test_json_examples_are_valid_json_and_braces_are_literal():
    text = prompts.render("parse_question", **FIELDS["parse_question"])
    examples = [ln for ln in text.splitlines() if ln.startswith("{")]
    assert examples, "the parser prompt shows an example reply"
    for ln in examples:
        obj = json.loads(ln)
        assert obj["question_type"] in QUESTION_TYPES
        prompts.parsed_question_from_json(obj, ["bedroom", "living room"], source="x")
    assert '{"name": ..., "room": ...}' in text
    assert "comparison" in text and "kitchen, bedroom" in text


def test_prompt_content_requirements():
    stop = prompts.load("stop")
    assert "how many" in stop and "several different views" in stop and '"Stop: yes"' in stop
    assert "step by step" in prompts.load("answer") and '"Answer: X"' in prompts.load("answer")
    assert "step by step" not in prompts.load("answer_no_cot")
    rendered = prompts.render("answer", **FIELDS["answer"])
    assert "A. one; B. two; C. three; D. four" in rendered and "(A, B, C, D)" in rendered
    assert "Picture 2: a view kept for 'chair in the kitchen' (step 4)." in rendered
    assert "Picture 3: the robot's current view." in prompts.render("stop", **FIELDS["stop"])


def test_prompt_hashes():
    from fasteqa.perception.shared.prompt_sets import PromptSet

    hashes = PromptSet("default").hashes()
    assert set(hashes) == set(prompts.template_names())
    for name, h in hashes.items():
        assert re.fullmatch(r"[0-9a-f]{64}", h)
        assert h == hashlib.sha256(prompts.load(name).encode()).hexdigest()


def test_extract_json_object_repairs():
    good = {"a": [1, {"b": "}"}]}
    s = json.dumps(good)
    assert prompts.extract_json_object(s) == good
    assert prompts.extract_json_object(f"```json\n{s}\n```") == good
    assert prompts.extract_json_object(f"Sure! {s} Hope it helps {{x}}") == good
    assert prompts.extract_json_object("no json here") is None
    assert prompts.extract_json_object('{"a": 1') is None
    assert prompts.extract_json_object("[1, 2]") is None


def test_parsed_question_from_json_validates():
    vocab = ["bedroom", "living room"]
    pq = prompts.parsed_question_from_json(
        {"targets": ["Lamp", {"name": "bed", "room": "Bedroom"}], "rooms": [], "question_type": "weird"},
        vocab,
        "m",
    )
    assert pq.targets == (Target("lamp"), Target("bed", "bedroom"))
    assert pq.rooms == ("bedroom",) and pq.question_type == "other" and pq.source == "m"
    for bad in ({}, {"targets": []}, {"targets": [3]}, {"targets": ["x"], "rooms": "bedroom"}):
        with pytest.raises(ValueError):
            prompts.parsed_question_from_json(bad, vocab, "m")


def test_reply_readers():
    assert prompts.is_refusal("I'm sorry, but I can't help with that.")
    assert prompts.is_refusal("I can\u2019t assist with this.")
    assert not prompts.is_refusal("I can see a sofa. Answer: B")
    assert prompts.parse_stop("reasoning\nStop: yes") is True
    assert prompts.parse_stop("Stop: no.\n") is False
    assert prompts.parse_stop("stop the robot") is None
    assert prompts.parse_choice("(C)", MC.choices) == "C"
    assert prompts.parse_choice("b. two", MC.choices) == "B"
    assert prompts.parse_choice("three", MC.choices) == "C"
    assert prompts.parse_choice("E", MC.choices) is None
    assert prompts.parse_choice("a lamp", MC.choices) is None  # the article is not choice A
    assert prompts.parse_choice("a.", MC.choices) == "A"
    assert prompts.parse_answer("I count two.\nAnswer: B", MC) == "B"
    assert prompts.parse_answer("Answer: A\nwait\nAnswer: D", MC) == "D"
    assert prompts.parse_answer("I think so", MC) is None
    assert prompts.parse_answer("D", MC) == "D"
    open_q = Question("q", "s", "What is on the table?")
    assert prompts.parse_answer("Looking...\nAnswer: a red vase", open_q) == "a red vase"
    assert prompts.parse_score("close enough\nScore: 4") == 4
    assert prompts.parse_score("5") == 5
    assert prompts.parse_score("Score: 9") is None
    # a small model's reply (Qwen2.5-1.5B via llama.cpp) that puts the rating at the end of a line
    assert prompts.parse_score('not the reference answer. Therefore, the rating is 1. Score: 1') == 1
    assert prompts.parse_score("a score: 7 would be too high") is None
    assert prompts.vocabulary_mentions(
        "a kitchen, then the living room", ["living room", "kitchen", "den"]
    ) == [
        "kitchen",
        "living room",
    ]
