"""Prompt sets (``perception.prompt_set``): selection, completeness, the comparison line, hashes."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from fasteqa.config import FastEQAConfig
from fasteqa.errors import ConfigError
from fasteqa.evaluate import run_config
from fasteqa.perception.config import PerceptionConfig
from fasteqa.perception.shared import prompts
from fasteqa.perception.shared.prompt_sets import PROMPT_SETS, PromptSet, is_multi_target_comparison
from fasteqa.records import MemoryItem
from fasteqa.types import QUESTION_TYPES, ROOM_TYPES, Observation, ParsedQuestion, Pose, Question, Target

COMPARE_Q = Question(
    "c", "procedural:0", "Is the bed in the master bedroom bigger than the bed in the guest bedroom?",
    choices=("yes", "no"),
)  # fmt: skip
COMPARE = ParsedQuestion(
    (Target("bed", "master bedroom"), Target("bed", "guest bedroom")), ("bedroom",), "comparison"
)
ONE_TARGET = ParsedQuestion((Target("bed"),), ("bedroom",), "comparison")
COUNT_Q = Question("n", "procedural:0", "How many chairs are in the kitchen?", choices=("1", "2", "3", "4"))
COUNT = ParsedQuestion((Target("chair", "kitchen"), Target("table", "kitchen")), ("kitchen",), "count")


def _memory(n: int) -> list[MemoryItem]:
    o = Observation(
        np.zeros((4, 4, 3), np.uint8), np.zeros((4, 4), np.float32), np.eye(4), np.eye(3), Pose(0, 0)
    )
    return [MemoryItem(0, 3 + i, o, 0.5, 0.5, 0.5) for i in range(n)]


def _fields(ps: PromptSet) -> dict[str, dict]:
    """The fields each backend passes to each template (the judge's from the judge role)."""
    return {
        "parse_question": prompts.parser_fields("Where is the mug?", None, ["kitchen", "bedroom"]),
        "json_retry": {},
        "classify_room": {"rooms": "kitchen, bedroom"},
        "room_presence": {"room": "kitchen"},
        "question_relevance": {"question": "Where is the mug?"},
        "stop": ps.reasoner_fields(COMPARE_Q, COMPARE, _memory(2), current=True),
        "answer": ps.reasoner_fields(COMPARE_Q, COMPARE, _memory(2)),
        "answer_no_cot": ps.reasoner_fields(COMPARE_Q, COMPARE, _memory(2)),
        "compare_targets": {"first": "bed", "others": "bed in the guest bedroom"},
        "judge": {"question": "q", "answer": "a", "extra_answers": "(none)", "prediction": "p"},
        **_text_fields(ps),
    }


def _text_fields(ps: PromptSet) -> dict[str, dict]:
    """The fields of the caption prompts (text-only endpoints), the bounded stop check, the
    follow-ups and the one-request-per-view prompt."""
    views = {"view_descriptions": "View 1, kept for 'bed' (step 3): a bedroom with a bed"}
    stop = {**ps.reasoner_fields(COMPARE_Q, COMPARE, _memory(2), current=True), **views}
    answer = {**ps.reasoner_fields(COMPARE_Q, COMPARE, _memory(2)), **views}
    caption = {"caption": "a bedroom with a bed"}
    return {
        "stop_text": stop,
        "stop_brief_text": {**stop, "max_words": 60},
        "stop_brief": {**ps.reasoner_fields(COMPARE_Q, COMPARE, _memory(2), current=True), "max_words": 60},
        "answer_text": answer,
        "answer_no_cot_text": answer,
        "classify_room_text": {"rooms": "kitchen, bedroom", **caption},
        "question_relevance_text": {"question": "Where is the mug?", **caption},
        "target_relevance_text": {"target": "mug", **caption},
        "stop_follow_up": {},
        "answer_follow_up": {"choices": "A. yes; B. no", "answer_format": "the letter (A, B)"},
        "answer_follow_up_open": {"question": "Where is the mug?"},
        "view_text": {
            "question": "Where is the mug?", "target_lines": "- target_1: mug", "target_keys": '"target_1"',
            "rooms": "kitchen, bedroom", **caption,
        },
    }


def test_static_first_puts_the_views_last():
    ps = PromptSet("static-first")
    for name in ("stop_text", "stop_brief_text", "answer_text", "answer_no_cot_text", "classify_room_text"):
        fields = _text_fields(ps)[name]
        text = ps.render(name, **fields)
        dynamic = "a bedroom with a bed"
        assert text.rstrip().endswith(dynamic), name
        if "question" in fields:
            assert text.index(COMPARE_Q.question) < text.index(dynamic), name


def test_unknown_prompt_set_is_refused_with_the_valid_ones():
    assert PROMPT_SETS == ("default", "reference", "static-first")
    valid = "default, reference, static-first"
    with pytest.raises(ConfigError, match=f"unknown perception.prompt_set 'paper'; valid: {valid}"):
        PerceptionConfig(prompt_set="paper")
    with pytest.raises(ConfigError, match="valid: default, reference"):
        PromptSet("Reference")
    assert PerceptionConfig(prompt_set="reference").prompt_set == "reference"
    assert PerceptionConfig().prompt_set == "default"


@pytest.mark.parametrize("name", PROMPT_SETS)
def test_every_template_of_every_set_renders_completely(name):
    ps = PromptSet(name)
    assert set(ps.own_templates()) <= set(prompts.template_names())  # a set only rewords
    fields = _fields(ps)
    for template in prompts.template_names():
        if template not in fields:  # templates added later must be given fields here
            continue
        text = ps.load(template)
        assert prompts.placeholders(text) <= set(fields[template]), (name, template)
        assert not prompts.placeholders(ps.render(template, **fields[template])), (name, template)
    with pytest.raises(ConfigError, match="unknown prompt template 'nope'"):
        ps.load("nope")


def test_reference_set_rewords_the_agent_prompts_and_shares_the_rest():
    ref, default = PromptSet("reference"), PromptSet("default")
    reworded = {"parse_question", "classify_room", "room_presence", "question_relevance", "stop"}
    reworded |= {"answer", "answer_no_cot", "compare_targets"}
    assert set(ref.own_templates()) == reworded
    for t in reworded:
        assert ref.load(t) != default.load(t), t
    for t in ("judge", "json_retry"):
        assert ref.load(t) == default.load(t)


def test_reference_parser_prompt_has_five_examples_and_guesses_rooms():
    text = PromptSet("reference").render(
        "parse_question", **_fields(PromptSet("reference"))["parse_question"]
    )
    examples = [json.loads(ln) for ln in text.splitlines() if ln.startswith("{")]
    assert len(examples) == 5
    kinds = set()
    for ex in examples:
        parsed = prompts.parsed_question_from_json(ex, ROOM_TYPES, source="x")
        assert parsed.question_type in QUESTION_TYPES and parsed.rooms  # every example names rooms
        assert set(ex["rooms"]) <= set(ROOM_TYPES)
        kinds.add(parsed.question_type)
    assert {"count", "state", "location", "attribute", "comparison"} <= kinds
    comparison = next(e for e in examples if e["question_type"] == "comparison")
    assert len(comparison["targets"]) == 2 and comparison["targets"][0]["room"]
    guessed = [e for e in examples if all(t["room"] is None for t in e["targets"])]
    assert guessed, "an example guesses rooms for a question that names none"
    assert "Answer choices: none (open question)" in text and "A. one; B. two" in text  # both kinds
    assert "guess" in text and "rather than an empty list" in text
    assert "guess" in prompts.load("parse_question")  # the default set asks for the guess too


@pytest.mark.parametrize("name", PROMPT_SETS)
def test_comparison_line_only_for_multi_target_comparisons(name):
    ps = PromptSet(name)
    line = ps.render("compare_targets", first="bed in the master bedroom", others="bed in the guest bedroom")
    line = line.strip()
    for template in ("answer", "answer_no_cot"):
        text = ps.render(template, **ps.reasoner_fields(COMPARE_Q, COMPARE, _memory(2)))
        assert line in text and "bed in the master bedroom" in line and "guest bedroom" in line
        assert f"Answer choices: A. yes; B. no\n{line}\n" in text  # on a line of its own
        for q, parsed in ((COMPARE_Q, ONE_TARGET), (COUNT_Q, COUNT)):
            plain = ps.render(template, **ps.reasoner_fields(q, parsed, _memory(2)))
            assert line.split(":")[0] not in plain
    stop = ps.render("stop", **ps.reasoner_fields(COMPARE_Q, COMPARE, _memory(2), current=True))
    assert line not in stop  # the answer prompt only
    assert is_multi_target_comparison(COMPARE) and not is_multi_target_comparison(ONE_TARGET)
    assert not is_multi_target_comparison(COUNT)


def test_default_answer_prompt_unchanged_for_other_questions():
    fields = prompts.reasoner_fields(COUNT_Q, COUNT, _memory(1))
    assert PromptSet().render("answer", **fields) == prompts.render("answer", **fields)
    assert "Answer choices: A. 1; B. 2; C. 3; D. 4\n\nReason step by step" in prompts.render(
        "answer", **fields
    )


def test_run_config_records_the_hashes_of_the_selected_set():
    ref, default = PromptSet("reference").hashes(), PromptSet("default").hashes()
    assert set(ref) == set(prompts.template_names())
    assert ref["judge"] == default["judge"]
    assert ref["parse_question"] != default["parse_question"]
    assert ref["stop"] == hashlib.sha256(PromptSet("reference").load("stop").encode()).hexdigest()
    for name, expected in (("default", default), ("reference", ref)):
        config = FastEQAConfig.from_dict({"perception": {"prompt_set": name}})
        cfg = run_config("bench.jsonl", config, questions=[COUNT_Q])
        assert cfg["prompt_hashes"] == expected
        assert cfg["config"]["perception"]["prompt_set"] == name


def test_hf_backend_uses_the_configured_set():
    import pickle

    from fasteqa.perception.hf.backend import HFBackend, HFConfig

    config = PerceptionConfig(prompt_set="reference")
    backend = HFBackend.from_config(config, settings=HFConfig(vlm_model="tiny-vlm"))
    assert backend.prompts == PromptSet("reference")
    assert pickle.loads(pickle.dumps(backend)).prompts.name == "reference"
    assert HFBackend(HFConfig(vlm_model="tiny-vlm")).prompts.name == "default"
