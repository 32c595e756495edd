"""The lexical parser on real-style questions, its vocabulary helpers, and the lexical judge."""

from __future__ import annotations

import ast
import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from fasteqa.errors import ConfigError
from fasteqa.perception.base import QuestionParser
from fasteqa.perception.lexical.judge import LexicalJudge
from fasteqa.perception.lexical.parser import LexicalParser, Lexicon, classify_question, numbers_in, states_in
from fasteqa.perception.vocabulary import plural
from fasteqa.types import Target

ROOT = Path(__file__).resolve().parents[2]
BENCH = ROOT / ".." / "shared" / "benchmarks"


@pytest.fixture(scope="module")
def parser() -> LexicalParser:
    return LexicalParser()


@pytest.mark.parametrize(
    "question,targets,rooms,qtype",
    [
        (
            "Is the bed in the master bedroom bigger than the bed in the guest bedroom?",
            [("bed", "master bedroom"), ("bed", "guest bedroom")],
            ["bedroom"],
            "comparison",
        ),
        (
            "Is the bed in the master bedroom larger than the one in the guest bedroom?",
            [("bed", "master bedroom"), ("bed", "guest bedroom")],
            ["bedroom"],
            "comparison",
        ),
        ("Where is the treadmill?", [("treadmill", None)], ["gym"], "location"),
        ("Is there a bathtub in the house?", [("bathtub", None)], ["bathroom"], "existence"),
        ("Is the lamp in the master bedroom on?", [("lamp", "master bedroom")], ["bedroom"], "state"),
        ("How many chairs are in the dining room?", [("chair", "dining room")], ["dining room"], "count"),
        (
            "What color is the sofa in the living room?",
            [("sofa", "living room")],
            ["living room"],
            "attribute",
        ),
        ("Is the living room TV on?", [("tv", "living room")], ["living room"], "state"),
        ("Where did I leave the couches?", [("couch", None)], ["living room"], "location"),
        ("Is the toilet lid closed?", [("toilet", None)], ["bathroom"], "state"),
        (
            "Are the sofa and the armchair in the living room the same color?",
            [("sofa", "living room"), ("armchair", "living room")],
            ["living room"],
            "comparison",
        ),
        (
            "How many bar stools are there at the kitchen counter?",
            [("bar stool", None), ("kitchen counter", None)],
            ["kitchen"],
            "count",
        ),
        ("What is next to the stove in the kitchen?", [("stove", "kitchen")], ["kitchen"], "identification"),
        ("Which of these is in the home office?", [("home office", None)], ["home office"], "identification"),
        (
            "I'm looking for the banjo that I usually keep around.",
            [("banjo", None)],
            ["living room", "bedroom"],  # no room named: where a guitar usually is
            "other",
        ),
        ("Where are my shelves?", [("shelf", None)], ["living room", "storage room"], "location"),
        ("What color are the walls of the kitchen?", [("wall", "kitchen")], ["kitchen"], "attribute"),
        ("Is the bathroom door fully closed?", [("door", "bathroom")], ["bathroom"], "state"),
        (
            "Was the lamp in the guest bedroom left on or off?",
            [("lamp", "guest bedroom")],
            ["bedroom"],
            "state",
        ),
        (
            "Is the washing machine in the laundry room running?",
            [("washing machine", "laundry room")],
            ["laundry room"],
            "state",
        ),
    ],
)
def test_parser_cases(parser, question, targets, rooms, qtype):
    parsed = parser.parse(question)
    assert [(t.name, t.room) for t in parsed.targets] == targets
    assert list(parsed.rooms) == rooms
    assert parsed.question_type == qtype
    assert parsed.source == "lexical"


@pytest.mark.parametrize(
    "question,choices,targets,rooms,qtype",
    [
        (
            "Which of these can be found in the kids bedroom?",
            ["lamp", "desk", "TV", "plant"],
            [
                ("lamp", "kids bedroom"),
                ("desk", "kids bedroom"),
                ("tv", "kids bedroom"),
                ("plant", "kids bedroom"),
            ],
            ["bedroom"],
            "identification",
        ),
        (
            "Which lamp is on?",
            ["the lamp in the living room", "the lamp in the master bedroom", "the lamp in the hallway"],
            [("lamp", "living room"), ("lamp", "master bedroom"), ("lamp", "hallway")],
            ["living room", "bedroom", "hallway"],
            "state",
        ),
        (
            "Which of these was left off, if any?",
            ["None of them", "the TV in the den", "the lamp in the guest bedroom", "the lamp in the kitchen"],
            [("tv", "den"), ("lamp", "guest bedroom"), ("lamp", "kitchen")],
            ["living room", "bedroom", "kitchen"],
            "state",
        ),
        (
            "Which painting is the tallest: the one in the master bedroom, the one in the hallway or "
            "the one in the kitchen?",
            [
                "the painting in the master bedroom",
                "They are about the same height",
                "the painting in the hallway",
                "the painting in the kitchen",
            ],
            [("painting", "master bedroom"), ("painting", "hallway"), ("painting", "kitchen")],
            ["bedroom", "hallway", "kitchen"],
            "comparison",
        ),
        (
            "In the living room, which of these matches the color of the sofa?",
            ["armchair", "TV", "rug", "bookshelf"],
            [
                ("sofa", "living room"),
                ("armchair", "living room"),
                ("tv", "living room"),
                ("rug", "living room"),
                ("bookshelf", "living room"),
            ],
            ["living room"],
            "comparison",
        ),
        (
            "Which object in the guest bedroom is pink?",
            ["wardrobe", "bed", "chair", "lamp"],
            [
                ("wardrobe", "guest bedroom"),
                ("bed", "guest bedroom"),
                ("chair", "guest bedroom"),
                ("lamp", "guest bedroom"),
            ],
            ["bedroom"],
            "identification",
        ),
        (  # not a "which" question: the anchor is what to look at, the options are not targets
            "What is next to the bed in the master bedroom?",
            ["sofa", "nightstand", "toilet", "stove"],
            [("bed", "master bedroom")],
            ["bedroom"],
            "identification",
        ),
        (
            "Is there a bathtub in the house?",
            [
                "Yes, in the bathroom",
                "Yes, in the guest bathroom",
                "Yes, in the laundry room",
                "No, there isn't one",
            ],
            [("bathtub", None)],
            ["bathroom"],
            "existence",
        ),
        (
            "Which room is the stove in?",
            ["kitchen", "living room", "garage", "bathroom"],
            [("stove", None)],
            ["kitchen"],
            "location",
        ),
    ],
)
def test_parser_option_questions(parser, question, choices, targets, rooms, qtype):
    """In "which" questions the objects the choices offer are the targets, qualified by their room
    or the question's room; rooms are those the targets are in (or imply)."""
    parsed = parser.parse(question, choices)
    assert [(t.name, t.room) for t in parsed.targets] == targets
    assert list(parsed.rooms) == rooms
    assert parsed.question_type == qtype
    offered = parser.option_targets(question, choices)
    assert len(offered) == len(choices)
    assert {(t.name, t.room) for t in offered if t is not None} <= set(targets)


def test_parser_protocol_and_choice_fallback(parser):
    assert isinstance(parser, QuestionParser)
    parsed = parser.parse(
        "Which one did I buy last week?", ["A red sofa", "Two lamps", "(Do not choose this option)"]
    )
    assert parsed.targets == (Target("sofa"), Target("lamp"))
    assert parser.parse("").targets == ()


def test_question_types_from_choices():
    assert (
        classify_question("I was reading a magazine and can't find it.", ["On the sofa", "In the hall"])
        == "location"
    )
    assert classify_question("The TV.", ["Yes", "No"]) == "existence"
    assert classify_question("What did I leave on the desk?") == "identification"


def test_custom_room_vocabulary():
    p = LexicalParser(room_vocabulary=("music room", "kitchen"))
    parsed = p.parse("Is the piano in the music room next to the kitchen?")
    assert parsed.targets == (Target("piano", "music room"),)
    assert parsed.rooms == ("music room", "kitchen")
    assert "bathroom" not in p.parse("Where is the toilet?").rooms  # not in the vocabulary
    with pytest.raises(ConfigError, match="room_vocabulary"):
        LexicalParser(room_vocabulary=())


def test_vocabulary_helpers():
    lex = Lexicon()
    assert [plural(w) for w in ("chair", "box", "shelf", "library", "day")] == [
        "chairs",
        "boxes",
        "shelves",
        "libraries",
        "days",
    ]
    assert lex.canonical_object("two couches") == "sofa"
    assert lex.canonical_object("refrigerator") == "fridge"
    assert lex.canonical_object("the bar stools") == "stool"
    assert lex.canonical_object("potted_plant") == "plant"
    assert lex.canonical_object("the weather") is None
    assert lex.room_type("master bedroom") == "bedroom"
    assert lex.room_type("the restroom") == "bathroom"
    assert lex.category_matches("table", "dining table")
    assert lex.category_matches("dining chair", "chair")
    assert not lex.category_matches("chair", "armchair")
    assert lex.colors("light grey and dark blue") == ["gray", "blue"]
    assert numbers_in("two or 3, none") == [2, 3, 0]
    assert states_in("No, it is switched off") == ["off"]


def test_lexical_judge():
    j = LexicalJudge()
    assert j.score("q", "red", "Red.") == 5
    assert j.score("q", "red", "blue") == 1
    assert j.score("q", "2", "two") == 5
    assert j.score("q", "3", "two") == 1
    assert j.score("q", "yes", "No") == 1
    assert j.score("q", "Yes, it is on", "yes") == 5
    assert j.score("q", "in the bathroom", "the restroom") == 5
    assert j.score("q", "the couch", "on the sofa") == 5
    assert j.score("q", "on the kitchen counter", "") == 1
    assert j.score("q", "bedroom", "kitchen") == 1
    partial = j.score("q", "on the table next to the fish tank by the window", "next to the window")
    assert 1 < partial < 5
    assert j.score("q", "gray", "blue", extra_answers=("light blue",)) == 5
    assert all(1 <= j.score("q", a, p) <= 5 for a, p in [("x", "y"), ("", "z"), ("a b", "a")])


@pytest.mark.skipif(not (BENCH / "hm-eqa" / "questions.csv").exists(), reason="no ../shared/benchmarks")
def test_real_hm_eqa_coverage(parser):
    with (BENCH / "hm-eqa" / "questions.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 500
    parsed = [parser.parse(r["question"], ast.literal_eval(r["choices"])) for r in rows]
    with_object = sum(any(parser.lexicon.canonical_object(t.name) for t in p.targets) for p in parsed)
    assert with_object / len(rows) >= 0.95
    assert sum(bool(p.rooms) for p in parsed) / len(rows) >= 0.6


@pytest.mark.skipif(not (BENCH / "open-eqa" / "open-eqa-v0.json").exists(), reason="no ../shared/benchmarks")
def test_real_open_eqa_coverage_and_tool(parser):
    items = json.loads((BENCH / "open-eqa" / "open-eqa-v0.json").read_text())
    parsed = [parser.parse(item["question"]) for item in items]
    assert sum(bool(p.targets) for p in parsed) / len(items) >= 0.95
    out = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "parser_coverage.py"), "--benchmarks", str(BENCH)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "hm-eqa: 500 questions" in out and "open-eqa: 1636 questions" in out
