"""The object -> likely rooms table and the lexical parser's room guess."""

from __future__ import annotations

import pytest

from fasteqa.errors import DataFormatError
from fasteqa.perception import vocabulary as V
from fasteqa.perception.lexical.parser import LexicalParser
from fasteqa.perception.object_rooms import check_table, likely_rooms, object_rooms
from fasteqa.types import ROOM_TYPES

# Open questions in the style of embodied QA benchmarks, written for this test: none names a room.
VAGUE_QUESTIONS = [
    "Where did I put my reading glasses? I think they are next to the alarm clock.",
    "What is hanging above the couch?",
    "Is the stove turned off?",
    "What color is the bath towel?",
    "How many pillows are on the bed?",
    "Where can I find a clean mug?",
    "Is there a microwave?",
    "What is on top of the refrigerator?",
    "Where is the vacuum cleaner stored?",
    "What brand is the washing machine?",
    "Is the laptop open or closed?",
    "Where are my sneakers?",
    "What is next to the toilet?",
    "How many books are on the bookcase?",
    "Is the ceiling fan spinning?",
    "What material is the coffee table made of?",
    "Where did I leave the tv remote?",
    "What is printed on the poster?",
    "Is the blender plugged in?",
    "Where can I hang my coat?",
    "What color is the armchair?",
    "Is the shower curtain open?",
    "Where is the ironing board?",
    "What is on the nightstand?",
    "Where are the dumbbells?",
    "Is the car parked inside?",
    "Where can I get a glass of water?",
    "What kind of plant is by the fireplace?",
    "Is the front door locked?",
    "Where is the toothbrush?",
    "Is the door open?",  # found in any room: no guess
    "Where can I relax after work?",  # names no object: no guess
]


@pytest.fixture(scope="module")
def parser() -> LexicalParser:
    return LexicalParser()


def test_most_vague_questions_get_a_room(parser):
    with_room = [q for q in VAGUE_QUESTIONS if parser.parse(q).rooms]
    assert len(with_room) / len(VAGUE_QUESTIONS) >= 0.8
    assert "Is the door open?" not in with_room
    assert "Where can I relax after work?" not in with_room


@pytest.mark.parametrize(
    "question,rooms",
    [
        ("Where is the toothbrush?", ("bathroom",)),
        ("Where did I leave the tv remote?", ("living room",)),
        ("Where can I find a clean mug?", ("kitchen", "dining room")),
        ("Where is the lamp?", ("living room", "bedroom", "home office")),
        ("Where is the desk lamp?", ("home office",)),  # a synonym's entry overrides its category's
        ("Is the kitchen sink clean?", ("kitchen",)),  # a room word inside an object phrase
        ("Where is the sink?", ("bathroom", "kitchen")),
        ("Is the front door locked?", ("entryway",)),
        ("Is the door open?", ()),
        ("Where are the car keys?", ("entryway", "hallway", "kitchen")),
        ("Is the lamp next to the mug?", ("living room", "bedroom", "home office", "kitchen", "dining room")),
    ],
)
def test_guessed_rooms(parser, question, rooms):
    assert parser.parse(question).rooms == rooms


def test_guess_only_when_the_question_names_no_room(parser):
    assert parser.parse("Is the lamp in the kitchen on?").rooms == ("kitchen",)
    # an implied room (toilet -> bathroom) is not widened by the guess for the other target
    assert parser.parse("Is the lamp next to the toilet?").rooms == ("bathroom",)
    assert parser.parse("Where is the lamp?").targets[0].room is None  # R only, never a qualifier
    custom = LexicalParser(room_vocabulary=("bedroom", "music room"))
    assert custom.parse("Where is the lamp?").rooms == ("bedroom",)  # restricted to the vocabulary


def test_packaged_table_is_valid_and_agrees_with_implied_rooms():
    table = object_rooms()
    assert len(table) >= 100
    phrases = V.object_phrases()
    for phrase, rooms in table.items():
        assert phrase in phrases and 1 <= len(rooms) <= 3 and set(rooms) <= set(ROOM_TYPES)
    for category, room in V.IMPLIED_ROOMS.items():  # an implied room is the most likely one
        assert table[category][0] == room, category
    assert likely_rooms("couch", "sofa") == ("living room",)
    assert likely_rooms("banana split", None) == ()


@pytest.mark.parametrize(
    "data,match",
    [
        ([], "must be a JSON object"),
        ({"objects": {"hoverboard": ["garage"]}}, "'hoverboard' is not a phrase"),
        ({"objects": {"lamp": ["attic"]}}, "unknown room type 'attic'; valid: hallway"),
        ({"objects": {"lamp": []}}, "1 to 3 distinct"),
        ({"objects": {"lamp": ["bedroom", "bedroom"]}}, "1 to 3 distinct"),
        ({"objects": {"lamp": "bedroom"}}, "1 to 3 distinct"),
    ],
)
def test_bad_tables_are_refused(data, match):
    with pytest.raises(DataFormatError, match=match):
        check_table(data, "t.json")
