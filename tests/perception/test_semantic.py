"""Contract and behaviour tests of the semantic backend on a hand-built scene."""

from __future__ import annotations

import numpy as np
import pytest
from semantic_fixtures import H, W, memory, scene, spread, view

from fasteqa.errors import ConfigError
from fasteqa.perception.base import (
    QuestionParser,
    QuestionRelevance,
    Reasoner,
    RoomClassifier,
    RoomHeatmap,
    SceneAware,
    TargetRelevance,
)
from fasteqa.perception.config import NoiseConfig, SemanticConfig
from fasteqa.perception.semantic.backend import SemanticBackend
from fasteqa.types import ObjectInfo, Observation, Question


@pytest.fixture
def backend() -> SemanticBackend:
    b = SemanticBackend()
    b.bind_scene(scene())
    return b


def ask(backend, text, choices, views, *, meta=None):
    if meta is not None:
        backend.bind_scene(meta)
    q = Question("q", "test:1", text, tuple(choices) if choices else None)
    parsed = backend.parse(text, choices)
    mem = memory(*spread(list(views)))
    return backend.answer(q, parsed, mem), backend.should_stop(q, parsed, mem)


def test_implements_every_role(backend):
    for proto in (
        QuestionParser,
        RoomClassifier,
        TargetRelevance,
        QuestionRelevance,
        RoomHeatmap,
        Reasoner,
        SceneAware,
    ):
        assert isinstance(backend, proto)


def test_room_classifier_contract(backend):
    dets = backend.classify(view((1, 3)), backend.room_vocabulary)
    assert [d.room for d in dets] == ["bedroom", "kitchen"]
    assert all(0.0 <= d.confidence <= 1.0 for d in dets)
    assert dets[0].confidence >= dets[1].confidence
    # two bedrooms in view are one room type; a room below the minimum share is not reported
    assert [d.room for d in backend.classify(view((1, 2)), backend.room_vocabulary)] == ["bedroom"]
    b = SemanticBackend(SemanticConfig(min_room_fraction=0.5))
    b.bind_scene(scene())
    assert b.classify(view((1, 3)), b.room_vocabulary) == []
    assert backend.classify(view((1, 3)), ["kitchen"])[0].room == "kitchen"


def test_target_relevance_contract_and_normalisation(backend):
    obs = view((1,), (1, 3, 12))
    targets = ["bed in the master bedroom", "bed in the guest bedroom", "lamp", "couch", "toilet", "bathroom"]
    s = backend.score(obs, targets)
    assert s.shape == (len(targets),) and s.dtype == np.float64
    assert np.all((s >= 0) & (s <= 1))
    frac = 100 / (H * W)  # a 10x10 object in a 48x64 view
    cfg = SemanticConfig()  # the saturating normalisation, plus the room-in-view share
    s_obj = 1 - np.exp(-frac / cfg.object_saturation_fraction)
    s_room = cfg.room_in_view_weight * (1 - np.exp(-(H - H // 6) / H / cfg.room_saturation_fraction))
    assert s[0] == pytest.approx(s_obj + (1 - s_obj) * s_room)
    assert s[2] == pytest.approx(s_obj)  # a lamp implies no room
    assert s[1] == 0.0  # the bed in view is in the master bedroom
    assert s[3] == 0.0 and s[4] == 0.0 and s[5] == 0.0
    # synonyms, and the small room-in-view score of a target whose room is visible
    s2 = backend.score(view((4, 5), (7,)), ["couch", "toilet", "sofa in the kitchen"])
    assert s2[0] > 0.5
    assert 0.0 < s2[1] <= 0.2
    assert s2[2] == 0.0
    bigger = backend.score(view((1,), (1,), object_px=20), ["bed"])[0]
    assert bigger > s[0]


def test_question_relevance_needs_every_target(backend):
    q = "Is the bed in the master bedroom bigger than the bed in the guest bedroom?"
    both = backend.p_yes(view((1, 2), (1, 2)), q)
    one = backend.p_yes(view((1,), (1,)), q)
    assert 0.0 <= one < both <= 1.0
    assert both > 0.5
    assert one == 0.0
    assert backend.p_yes(view((3,)), "Where is the treadmill?") == 0.0


def test_room_heatmap_contract(backend):
    obs = view((1, 3), (1,))
    hm = backend.heatmap(obs, "kitchen")
    assert hm.shape == (H, W) and hm.dtype == np.float32
    assert hm.min() >= 0.0 and hm.max() <= 1.0
    assert np.all(hm[obs.room != 3] == 0.0)
    assert hm[H // 2, W - 8] == pytest.approx(1.0, abs=1e-3)
    assert backend.heatmap(obs, "master bedroom").max() > 0.9  # by name
    assert backend.heatmap(obs, "guest bedroom").max() == 0.0  # another room of the same type
    assert backend.heatmap(obs, "bathroom").max() == 0.0


@pytest.mark.parametrize(
    "text,choices,views,expected",
    [
        ("Is the lamp in the master bedroom on or off?", ["Off", "On"], [((1,), (1, 3))], "B"),
        ("Is the TV in the living room on?", ["Yes, it is on", "No, it is off"], [((4,), (9,))], "B"),
        (
            "Where is the lamp?",
            ["guest bedroom", "kitchen", "master bedroom", "bathroom"],
            [((1,), (3,))],
            "C",
        ),
        (
            "Which room is the stove in?",
            ["living room", "kitchen", "bathroom", "guest bedroom"],
            [((3,), (14,))],
            "B",
        ),
        (
            "What color is the sofa in the living room?",
            ["blue", "green", "red", "white"],
            [((4,), (7, 8))],
            "C",
        ),
        (
            "What color are the walls of the guest bedroom?",
            ["white", "blue", "green", "red"],
            [((2,), ())],
            "B",
        ),
        (
            "Is the bed in the master bedroom larger than the one in the guest bedroom?",
            ["No", "Yes"],
            [((1,), (1,)), ((2,), (2,))],
            "B",
        ),
        (
            "Is the bed in the guest bedroom bigger than the bed in the master bedroom?",
            ["No", "Yes"],
            [((1,), (1,)), ((2,), (2,))],
            "A",
        ),
        (
            "Are the sofa and the armchair in the living room the same color?",
            ["No", "Yes"],
            [((4,), (7, 8))],
            "B",
        ),
        (
            "What is next to the bed in the master bedroom?",
            ["sofa", "nightstand", "toilet", "stove"],
            [((1,), (1, 3, 12))],
            "B",
        ),
        ("Which of these is in the kitchen?", ["sofa", "bed", "toilet", "stove"], [((3,), (14,))], "D"),
        ("Is there a bathtub in the house?", ["Yes", "No"], [((1,), ()), ((5,), (10,)), ((4,), ())], "A"),
        ("Is there a bathtub in the house?", ["Yes", "No"], [((1,), ()), ((3,), ()), ((4,), ())], "B"),
        (
            "How many chairs are in the kitchen?",
            ["1", "2", "3", "4"],
            [((3,), (4, 5)), ((3,), (5, 6)), ((4,), ())],
            "C",
        ),
        ("How many chairs are in the kitchen?", ["one", "two", "three", "four"], [((3,), (4, 5))], "B"),
    ],
)
def test_reasoner_answers_from_memory(backend, text, choices, views, expected):
    answer, _ = ask(backend, text, choices, [view(r, o) for r, o in views])
    assert answer.answer == expected, answer.raw
    assert answer.reasoning.startswith("Checked")


@pytest.mark.parametrize(
    "text,views,expected",
    [
        ("Where is the bathtub?", [((5,), (10,))], "in the bathroom"),
        ("What color is the sofa?", [((4,), (7,))], "red"),
        ("How many chairs are in the kitchen?", [((3,), (4, 5, 6))], "3"),
        ("Is the lamp in the master bedroom on or off?", [((1,), (3,))], "on"),
        ("Is there a toilet in the house?", [((5,), (11,))], "yes"),
        ("What is next to the bed in the master bedroom?", [((1,), (1, 12))], "nightstand"),
        ("Where is the piano?", [((5,), (11,))], "unknown"),
    ],
)
def test_open_answers_are_phrases(backend, text, views, expected):
    answer, _ = ask(backend, text, None, [view(r, o) for r, o in views])
    assert answer.answer == expected


def test_memory_only_property(backend):
    """An object in the scene but never in a memory view must not change the answer."""
    views = [view((1,), (1,)), view((3,), (4,)), view((4,), (7,))]
    extra = ObjectInfo(99, "bathtub", 4, (6.5, 6.5, 0.3), (1.7, 0.8, 0.6), color="white")
    for text, choices in [
        ("Is there a bathtub in the house?", ["Yes", "No"]),
        ("Where is the bathtub?", ["bathroom", "living room", "kitchen", "garage"]),
        ("How many chairs are in the kitchen?", ["1", "2", "3", "4"]),
    ]:
        a1, s1 = ask(backend, text, choices, views, meta=scene())
        a2, s2 = ask(backend, text, choices, views, meta=scene((extra,)))
        assert (a1.answer, s1.stop) == (a2.answer, s2.stop), text
    # and once it is in memory it counts
    a3, _ = ask(
        backend,
        "Is there a bathtub in the house?",
        ["Yes", "No"],
        [*views, view((4,), (99,), metadata=scene((extra,)))],
        meta=scene((extra,)),
    )
    assert a3.answer == "A"


def test_unknown_gives_the_least_committal_choice(backend):
    a, s = ask(backend, "Where is the lamp?", ["kitchen", "bathroom", "master bedroom"], [view((3,))])
    assert a.answer == "A" and not s.stop
    a, _ = ask(backend, "What did I leave on the bed?", ["A phone", "Nothing", "A book"], [view((3,))])
    assert a.answer == "B"
    a, _ = ask(
        backend, "What color is the sofa?", ["(Do not choose this option)", "red", "blue"], [view((3,))]
    )
    assert a.answer == "B"


def test_stop_waits_for_distinct_views_on_count_and_existence(backend):
    text, choices = "How many chairs are in the kitchen?", ["1", "2", "3", "4"]
    _, stop = ask(backend, text, choices, [view((3,), (4, 5))])
    assert not stop.stop and "distinct views of the kitchen" in stop.reasoning
    _, stop = ask(backend, text, choices, [view((3,), (4, 5)), view((3,), (6,)), view((1,))])
    assert not stop.stop  # two views of the kitchen
    _, stop = ask(backend, text, choices, [view((3,), (4, 5)), view((3,), (6,)), view((3, 1))])
    assert stop.stop
    q = Question("q", "test:1", text, tuple(choices))
    same_pose = memory(view((3,), (4, 5)), view((3,), (4, 5)), view((3,), (4, 5)))
    assert not backend.should_stop(q, backend.parse(text, choices), same_pose).stop
    # a house-wide count never stops early; a room checked from several views answers "no"
    many = [view((3,), (4, 5, 6)), view((3,), (4,)), view((3,), (5,)), view((1,)), view((2,))]
    _, stop = ask(backend, "How many chairs are there in the house?", choices, many)
    assert not stop.stop and "house-wide" in stop.reasoning
    answer, stop = ask(backend, "Is there a bathtub in the kitchen?", ["Yes", "No"], many)
    assert stop.stop and answer.answer == "B"
    _, stop = ask(backend, "Is there a bathtub in the house?", ["Yes", "No"], many)
    assert not stop.stop  # not seen yet, and other rooms are left
    _, stop = ask(backend, "Where is the sofa?", ["living room", "kitchen"], [view((4,), (7,))])
    assert stop.stop
    _, stop = ask(backend, "Where is the sofa?", ["living room", "kitchen"], [view((3,))])
    assert not stop.stop


def test_current_view_counts_for_stopping(backend):
    text, choices = "Where is the sofa?", ["living room", "kitchen"]
    q = Question("q", "test:1", text, tuple(choices))
    parsed = backend.parse(text, choices)
    assert not backend.should_stop(q, parsed, memory(view((3,)))).stop
    assert backend.should_stop(q, parsed, memory(view((3,))), current=view((4,), (7,))).stop


def test_tiny_objects_do_not_count(backend):
    a, _ = ask(backend, "Where is the lamp?", ["kitchen", "master bedroom"], [view((1,), (3,), object_px=1)])
    assert a.answer == "A"  # 1 pixel of 3072 is below min_object_fraction: unknown -> first choice
    a, _ = ask(backend, "Where is the lamp?", ["kitchen", "master bedroom"], [view((1,), (3,), object_px=2)])
    assert a.answer == "B"  # 4 pixels are enough


def test_chain_of_thought_switch(backend):
    q = Question("q", "test:1", "Where is the lamp?", ("kitchen", "master bedroom"))
    mem = memory(view((1,), (3,)))
    with_cot = backend.answer(q, backend.parse(q.question, q.choices), mem, chain_of_thought=True)
    without = backend.answer(q, backend.parse(q.question, q.choices), mem, chain_of_thought=False)
    assert with_cot.answer == without.answer == "B"
    assert "lamp #3 in the master bedroom" in with_cot.reasoning
    assert without.reasoning == ""


def test_errors_without_scene_or_labels():
    b = SemanticBackend()
    with pytest.raises(ConfigError, match="bind_scene"):
        b.score(view((1,)), ["bed"])
    b.bind_scene(scene())
    o = view((1,))
    bare = Observation(o.rgb, o.depth, o.T_world_camera, o.K, o.pose)
    with pytest.raises(ConfigError, match="label images"):
        b.classify(bare, b.room_vocabulary)


def test_noise_is_deterministic_and_changes_perception():
    views = [view((3,), (4, 5, 6)), view((4,), (7, 8, 9, 13)), view((1,), (1, 3, 12))]
    texts = ["chair", "sofa", "armchair", "tv", "plant", "bed", "lamp", "nightstand"]

    def scores(noise):
        b = SemanticBackend(noise=noise)
        b.bind_scene(scene())
        return np.stack([b.score(v, texts) for v in views])

    clean = scores(NoiseConfig())
    a = scores(NoiseConfig(miss_rate=0.5, seed=3))
    assert np.array_equal(a, scores(NoiseConfig(miss_rate=0.5, seed=3)))  # same seed, same result
    assert not np.array_equal(a, clean)
    assert np.all(a <= clean + 1e-12)  # misses only remove evidence
    assert not np.array_equal(a, scores(NoiseConfig(miss_rate=0.5, seed=4)))
    assert np.all(scores(NoiseConfig(miss_rate=1.0)) <= 0.2)  # only the room-in-view share is left
    confused = scores(NoiseConfig(confusion_rate=1.0, seed=1))
    assert np.array_equal(confused, scores(NoiseConfig(confusion_rate=1.0, seed=1)))
    assert not np.array_equal(confused, clean)


def test_config_rejects_bad_values():
    with pytest.raises(ConfigError, match="min_room_fraction"):
        SemanticConfig(min_room_fraction=1.5)
    with pytest.raises(ConfigError, match="min_distinct_views"):
        SemanticConfig(min_distinct_views=0)
    with pytest.raises(ConfigError, match="miss_rate"):
        NoiseConfig(miss_rate=-0.1)
    with pytest.raises(ConfigError, match="seed"):
        NoiseConfig(seed=1.5)


def test_a_room_name_that_is_also_a_type_means_that_room():
    from dataclasses import replace

    from semantic_fixtures import OBJECTS, ROOMS

    from fasteqa.types import SceneMetadata

    rooms = tuple(replace(r, name="bedroom") if r.id == 2 else r for r in ROOMS)
    meta = SceneMetadata("test:2", scene().bounds, rooms, OBJECTS, scene().categories)
    b = SemanticBackend()
    b.bind_scene(meta)
    views = [view((1,), (1,), metadata=meta), view((2,), (2,), metadata=meta)]
    answer, _ = ask(b, "What color is the bed in the bedroom?", ["white", "blue"], views)
    assert answer.answer == "B"  # the room called "bedroom", not the master bedroom
    answer, _ = ask(b, "What color is the bed in the master bedroom?", ["white", "blue"], views)
    assert answer.answer == "A"
    assert b.heatmap(views[0], "bedroom").max() == 0.0
