"""The chooser and detector of the semantic backend (an oracle rule from the labels) and of the
learned backend (the same rule over its perceived instances): hand-built views, then rendered
procedural house views."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from semantic_fixtures import H, W, scene, view

from fasteqa.errors import FastEQAError
from fasteqa.perception.base import ChoiceOption, Chooser, Detector
from fasteqa.perception.config import NoiseConfig
from fasteqa.perception.semantic.backend import SemanticBackend
from fasteqa.types import Pose


@pytest.fixture
def backend() -> SemanticBackend:
    b = SemanticBackend()
    b.bind_scene(scene())
    return b


def test_detector_reads_the_instance_image(backend):
    assert isinstance(backend, Detector) and isinstance(backend, Chooser)
    obs = view((4,), (7, 8, 9), object_px=6)
    obs.instance[obs.instance == 7] = 0
    obs.instance[30:46, 2:40] = 7  # the sofa is the largest
    found = backend.detect(obs)
    assert [d.instance for d in found] == [7, 8, 9] and [d.label for d in found] == ["sofa", "armchair", "tv"]
    for d in found:
        assert d.mask.shape == (H, W) and d.mask.dtype == bool and d.score == 1.0
        assert np.array_equal(d.mask, obs.instance == d.instance)
    assert [d.instance for d in backend.detect(obs, ["couch"])] == [7]  # a synonym of the category
    assert backend.detect(obs, ["bathtub"]) == []
    missed = SemanticBackend(noise=NoiseConfig(miss_rate=1.0))
    missed.bind_scene(scene())
    assert missed.detect(obs) == []  # what the noise hides is not detected


def test_chooser_picks_the_view_with_the_most_target_evidence(backend):
    options = [
        ChoiceOption("A", "kitchen", view=view((3,), (4, 5))),
        ChoiceOption("B", "living room", view=view((4,), (7,), object_px=12)),
        ChoiceOption("C", "living room, small sofa", view=view((4,), (7,), object_px=4)),
    ]
    got = backend.choose("Where is the sofa?", options, targets=["sofa"], want_answer=True)
    assert got.index == 1 and got.ranking == (1, 2, 0)
    assert sum(got.probabilities) == pytest.approx(1.0) and got.probabilities[1] > got.probabilities[2]
    assert got.answer.startswith("B:") and "sofa" in got.answer
    assert backend.choose("Where is the sofa?", options).index == 1  # the targets parsed from the prompt
    # A target that no option shows: the room that usually holds it decides (the stove's kitchen),
    # and where nothing shows either, the first option, with uniform probabilities.
    assert backend.choose("Where is the stove?", options, targets=["stove"]).index == 0
    none = backend.choose("Where is the bathtub?", options[1:], targets=["bathtub"], want_answer=True)
    assert none.index == 0 and none.probabilities == (0.5, 0.5) and "first" in none.answer


def test_a_view_option_is_chosen_for_what_it_shows_not_for_its_text(backend):
    """3D-Mem offers snapshots (their object classes as text) beside frontier glimpses: a snapshot
    that names the target's class but does not show it is no reason to stop exploring."""
    frontier = ChoiceOption("A", "frontier", view=view((3,), (4,)))
    snapshot = ChoiceOption("B", "sofa, tv", view=view((3,), (5,)))  # names the sofa, shows none
    assert backend.choose("Where is the sofa?", [frontier, snapshot], targets=["sofa"]).index == 0
    shown = ChoiceOption("C", "", view=view((4,), (7,), object_px=12))
    assert backend.choose("Where is the sofa?", [frontier, snapshot, shown], targets=["sofa"]).index == 2
    # Options that are only text are still told apart by it (the class prefilter).
    classes = [ChoiceOption("A", "tv"), ChoiceOption("B", "sofa")]
    assert backend.choose("Where is the sofa?", classes, targets=["sofa"]).ranking[0] == 1


def test_chooser_points_and_positions_and_text(backend):
    shared = view((4,), (7,))  # the sofa is drawn at the left of the living-room band
    sofa_pixels = np.argwhere(shared.instance == 7)
    v, u = sofa_pixels.mean(axis=0)
    points = [ChoiceOption("A", pixel=(W - 2, H - 2)), ChoiceOption("B", pixel=(int(u), int(v)))]
    got = backend.choose("Which way to the sofa?", points, [shared], ["sofa"])
    assert got.index == 1 and got.probabilities[1] > got.probabilities[0] > 0  # the room counts a little
    places = [
        ChoiceOption("A", position=(1.0, 1.0, 0.0)),
        ChoiceOption("B", position=(6.0, 6.5, 0.0)),  # next to the sofa at (6, 7)
    ]
    assert backend.choose("Go to the sofa", places, [shared], ["sofa"]).index == 1
    assert backend.choose("Go to the sofa", places, [view((3,), (4,))], ["sofa"]).probabilities == (0.5, 0.5)
    classes = [ChoiceOption("A", "stove"), ChoiceOption("B", "living room"), ChoiceOption("C", "couch")]
    got = backend.choose("Which objects help to find the sofa?", classes, targets=["sofa"])
    assert got.ranking == (2, 1, 0) and got.index == 2  # the category, then its room, then the rest


def test_chooser_is_deterministic_and_takes_no_options(backend):
    options = [ChoiceOption(ch, view=view((4,), (7,))) for ch in "AB"]
    first = backend.choose("Where is the sofa?", options, targets=["sofa"])
    assert first.index == 0 and first == backend.choose("Where is the sofa?", options, targets=["sofa"])
    assert backend.choose("Where is the sofa?", [], targets=["sofa"]).index is None


# ----------------------------------------------------------------------------- rendered views


@pytest.fixture(scope="module")
def rendered():
    from fasteqa.sim.procedural import ProceduralSimulator

    try:
        sim = ProceduralSimulator(2, assets="primitive")
        views = [sim.reset()] + [sim.turn(math.pi / 3) for _ in range(5)]
    except FastEQAError as e:  # no OpenGL context on this machine
        pytest.skip(f"renderer unavailable: {e}")
    meta = sim.metadata
    sim.close()
    return meta, views


def _in_some(meta, views, backend):
    """A category with objects in some of the views but not all (and those views' indices)."""
    for cat in sorted({o.category for o in meta.objects}):
        shows = [k for k, obs in enumerate(views) if backend.detect(obs, [cat])]
        if 0 < len(shows) < len(views):
            return cat, shows
    pytest.skip("no category is in some views only; pick another house")


def test_semantic_on_rendered_views(rendered):
    meta, views = rendered
    backend = SemanticBackend()
    backend.bind_scene(meta)
    for obs in views:
        found = backend.detect(obs)
        assert [d.mask.sum() for d in found] == sorted((d.mask.sum() for d in found), reverse=True)
        for d in found:
            assert d.label == meta.object(d.instance).category
            assert np.array_equal(d.mask, obs.instance == d.instance)
    cat, shows = _in_some(meta, views, backend)
    options = [ChoiceOption(chr(65 + i), view=obs) for i, obs in enumerate(views)]
    got = backend.choose(f"Where is the {cat}?", options, targets=[cat])
    assert got.index in shows and got.ranking[0] == got.index


def test_learned_on_rendered_views(rendered):
    """The learned backend's detections are its fused instances: the same perceived object keeps
    its id across views, and its chooser picks a view where it perceived the target."""
    from fasteqa.perception.learned.backend import LearnedBackend
    from fasteqa.perception.learned.labels import OBJECT_CLASSES

    meta, views = rendered
    backend = LearnedBackend()
    backend.bind_scene(meta)
    still = views[0]
    # The same image at another pose key (10 cm further): a second sighting of what it shows.
    again = dataclasses.replace(still, pose=Pose(still.pose.x + 0.1, still.pose.y, still.pose.yaw_rad))
    for obs in views:
        backend.scene.facts(obs)
    backend.scene.facts(again)  # a second sighting confirms what the first view showed
    first, second = backend.detect(still), backend.detect(again)
    assert first and {d.instance for d in first} == {d.instance for d in second}
    for d in first:
        assert d.label in OBJECT_CLASSES and d.mask.shape == still.shape and d.mask.any()
        assert 0.0 < d.score <= 1.0
    label = first[0].label
    options = [ChoiceOption(chr(65 + i), view=obs) for i, obs in enumerate(views)]
    got = backend.choose(f"Where is the {label}?", options, targets=[label])
    assert backend.detect(views[got.index], [label])
