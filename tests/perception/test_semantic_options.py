"""The semantic reasoner on questions whose choices offer objects to look at ("Which lamp is
on?", "Which of these is in the kitchen?", "Which is the biggest: ...?"), and on room choices."""

from __future__ import annotations

import pytest
from semantic_fixtures import memory, scene, spread, view

from fasteqa.perception.semantic.backend import SemanticBackend
from fasteqa.types import Question


@pytest.fixture
def backend() -> SemanticBackend:
    b = SemanticBackend()
    b.bind_scene(scene())
    return b


def ask(backend, text, choices, views):
    q = Question("q", "test:1", text, tuple(choices))
    parsed = backend.parse(text, choices)
    mem = memory(*spread(list(views)))
    return backend.answer(q, parsed, mem), backend.should_stop(q, parsed, mem)


SWITCHED = ["the TV in the living room", "the lamp in the master bedroom", "None of them"]


@pytest.mark.parametrize(
    "text,choices,views,expected,stops",
    [
        # existence: which of the offered objects is in the room; where in the house, or none
        (
            "Which of these can be found in the kitchen?",
            ["sofa", "bed", "toilet", "stove"],
            [((3,), (14,))],
            "D",
            True,
        ),
        (
            "Which of these is in the living room?",
            ["stove", "plant", "bed", "toilet"],
            [((4,), (7, 13))],
            "B",
            True,
        ),
        (
            "Is there a bathtub in the house?",
            [
                "Yes, in the kitchen",
                "Yes, in the bathroom",
                "Yes, in the master bedroom",
                "No, there isn't one",
            ],
            [((1,), ()), ((5,), (10,)), ((4,), ())],
            "B",
            True,
        ),
        (
            "Is there a bathtub in the house?",
            [
                "Yes, in the kitchen",
                "Yes, in the bathroom",
                "Yes, in the master bedroom",
                "No, there isn't one",
            ],
            [((1,), ()), ((3,), ()), ((4,), ())],
            "D",
            False,  # not seen, but other rooms are left
        ),
        # state: the offered object in the asked state, or none of them once all were seen
        ("Which of these is switched on?", SWITCHED, [((4,), (9,)), ((1,), (3,))], "B", True),
        ("Which of these is switched off?", SWITCHED, [((4,), (9,)), ((1,), (3,))], "A", True),
        ("Which of these was left on, if any?", SWITCHED, [((4,), (9,))], "C", False),
        (
            "Which lamp is off, if any?",
            ["the lamp in the master bedroom", "None of them"],
            [((1,), (3,))],
            "B",
            True,
        ),
        # comparison: superlatives over the offered objects, colour matches with an anchor
        (
            "Which is the biggest: the bed in the guest bedroom or the bed in the master bedroom?",
            ["the bed in the guest bedroom", "the bed in the master bedroom", "They are about the same size"],
            [((1,), (1,)), ((2,), (2,))],
            "B",
            True,
        ),
        (
            "Which bed is the smallest: the one in the master bedroom or the one in the guest bedroom?",
            ["They are about the same size", "the bed in the master bedroom", "the bed in the guest bedroom"],
            [((1,), (1,)), ((2,), (2,))],
            "C",
            True,
        ),
        (
            "Which is the tallest: the chair in the kitchen or the sofa in the living room?",
            ["the sofa in the living room", "the chair in the kitchen", "They are about the same height"],
            [((3,), (4,)), ((4,), (7,))],
            "C",  # 0.9 m and 0.8 m
            True,
        ),
        (
            "Which of these in the living room has the same color as the sofa?",
            ["TV", "plant", "armchair"],
            [((4,), (7, 8, 9, 13))],
            "C",
            True,
        ),
        (
            "In the living room, which of these has a different color from the armchair?",
            ["sofa", "TV"],
            [((4,), (7, 8, 9))],
            "B",
            True,
        ),
        # identification by colour, with the options as targets or the room as the target
        (
            "Which object in the living room is black?",
            ["sofa", "armchair", "TV", "plant"],
            [((4,), (7, 8, 9, 13))],
            "C",
            True,
        ),
        (
            "What is the black object in the living room?",
            ["sofa", "armchair", "TV", "plant"],
            [((4,), (7, 8, 9, 13))],
            "C",
            True,
        ),
        # a count of zero once the room was checked from several views
        (
            "How many toilets are in the kitchen?",
            ["0", "1", "2", "3"],
            [((3,), (4,)), ((3,), (5,)), ((3,), (14,))],
            "A",
            True,
        ),
    ],
)
def test_reasoner_on_option_questions(backend, text, choices, views, expected, stops):
    answer, stop = ask(backend, text, choices, [view(r, o) for r, o in views])
    assert answer.answer == expected, answer.raw
    assert stop.stop == stops, stop.reasoning


def test_option_questions_need_the_options_in_memory(backend):
    """Without a view of the offered objects the answer is the least-committal default, and the
    agent does not stop."""
    for text, choices in [
        ("Which of these is switched on?", ["the TV in the living room", "the lamp in the master bedroom"]),
        (
            "Which is the biggest: the bed in the guest bedroom or the bed in the master bedroom?",
            ["the bed in the guest bedroom", "the bed in the master bedroom"],
        ),
        ("Which of these can be found in the kitchen?", ["sofa", "bed", "toilet", "stove"]),
    ]:
        answer, stop = ask(backend, text, choices, [view((5,), (10, 11))])
        assert answer.answer == "A" and not stop.stop, text


def test_room_choices_match_the_exact_room():
    """With rooms called "bedroom" and "master bedroom", "Yes, in the master bedroom" is not where
    an object of the room called "bedroom" is."""
    from dataclasses import replace

    from semantic_fixtures import OBJECTS, ROOMS

    from fasteqa.types import SceneMetadata

    rooms = tuple(replace(r, name="bedroom") if r.id == 2 else r for r in ROOMS)
    meta = SceneMetadata("test:2", scene().bounds, rooms, OBJECTS, scene().categories)
    b = SemanticBackend()
    b.bind_scene(meta)
    choices = [
        "Yes, in the master bedroom",
        "Yes, in the bedroom",
        "Yes, in the kitchen",
        "No, there isn't one",
    ]
    views = [view((2,), (2,), metadata=meta), view((3,), (), metadata=meta), view((4,), (), metadata=meta)]
    answer, _ = ask(b, "Is there a bed in the house?", choices, views)
    assert answer.answer == "B", answer.raw
