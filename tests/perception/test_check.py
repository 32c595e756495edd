"""check_perception against the built-in backends, a broken backend and a registered toy backend.

The openai and hf backends are checked in test_openai.py and test_hf.py (next to their servers and
tiny models)."""

from __future__ import annotations

import numpy as np
import pytest
from semantic_fixtures import scene, view

from fasteqa.errors import ConfigError, FastEQAError
from fasteqa.perception import config as perception_config
from fasteqa.perception.base import ROLES
from fasteqa.perception.check import PerceptionContractError, check_perception, claimed_roles
from fasteqa.perception.config import PerceptionConfig
from fasteqa.perception.factory import build_perception
from fasteqa.perception.lexical.parser import LexicalParser
from fasteqa.perception.registry import BACKENDS, backends_for_role, register_backend
from fasteqa.perception.semantic.backend import SemanticBackend
from fasteqa.types import ParsedQuestion, Target


def test_semantic_backend_conforms_on_the_synthetic_scene():
    assert check_perception(SemanticBackend()) == ROLES


def test_semantic_backend_conforms_on_a_hand_built_scene():
    observations = [view((4,), (7,)), view((1, 3), (1, 3)), view((5,), (10, 11))]
    assert check_perception(SemanticBackend(), observations=observations, metadata=scene()) == ROLES


def test_semantic_backend_conforms_on_a_procedural_house():
    from fasteqa.sim.procedural import ProceduralSimulator

    sim = ProceduralSimulator(0, assets="primitive")
    first = sim.reset()
    observations = [first.downsampled(4), sim.observe()]
    check_perception(SemanticBackend(), observations=observations, metadata=sim.metadata)


def test_lexical_backend_conforms():
    assert check_perception(LexicalParser()) == ("parser", "judge")


def test_every_role_of_the_default_bundle_conforms():
    p = build_perception()
    p.bind_scene(scene())
    observations = [view((4,), (7,)), view((1,), (1, 3))]
    assert p.captioner is None  # built only when a role reads captions
    for role in ROLES:
        obj = p.room_classifier if role == "captioner" else getattr(p, role)
        check_perception(obj, [role], observations=observations)


class _BrokenHeatmap(SemanticBackend):
    def heatmap(self, obs, room):
        return np.full(obs.shape, 2.0, np.float32)  # not in [0, 1]


def test_a_broken_backend_fails_naming_the_role():
    with pytest.raises(PerceptionContractError, match=r"room_heatmap: heatmap .*\[0, 1\]") as info:
        check_perception(_BrokenHeatmap())
    assert isinstance(info.value, FastEQAError)
    assert claimed_roles(_BrokenHeatmap()) == ROLES  # a subclass claims its registered base's roles


def test_a_parser_without_targets_fails():
    class Empty:
        def parse(self, question, choices=None):
            return ParsedQuestion((), (), "other")

    with pytest.raises(PerceptionContractError, match="parser: parse must name at least one Target"):
        check_perception(Empty(), ["parser"])
    with pytest.raises(PerceptionContractError, match="not a registered perception backend"):
        check_perception(Empty())


class ToyRelevance:
    """A backend defined outside the package: target relevance from mean brightness, no settings."""

    built_with: dict = {}

    @classmethod
    def from_config(cls, config, *, settings, cache, fallback_parser):
        cls.built_with = {"settings": settings, "cache": cache, "vocabulary": config.room_vocabulary}
        return cls()

    def score(self, obs, targets):
        return np.full(len(targets), float(obs.rgb.mean()) / 255.0)


class ToyParser:
    @classmethod
    def from_config(cls, config, *, settings, cache, fallback_parser):
        return cls()

    def parse(self, question, choices=None):
        return ParsedQuestion((Target("sofa"),), (), "other", source="toy")


@pytest.fixture
def toy():
    register_backend("toy", f"{__name__}:ToyRelevance", ("target_relevance",), help="test toy")
    register_backend("toy-parser", f"{__name__}:ToyParser", ("parser",))
    yield
    BACKENDS.unregister("toy")
    BACKENDS.unregister("toy-parser")


def test_a_registered_toy_backend_is_selectable_built_and_checked(toy, tmp_path):
    assert "toy" in backends_for_role("target_relevance") and "toy" not in backends_for_role("parser")
    assert perception_config.BACKEND_ROLES["toy"] == ("target_relevance",)  # derived on each read
    cfg = PerceptionConfig(target_relevance="toy", parser="toy-parser", cache_dir=str(tmp_path / "c"))
    p = build_perception(cfg)
    assert isinstance(p.target_relevance, ToyRelevance) and isinstance(p.parser, ToyParser)
    assert isinstance(p.reasoner, SemanticBackend)
    assert ToyRelevance.built_with == {"settings": None, "cache": None, "vocabulary": cfg.room_vocabulary}
    assert not (tmp_path / "c").exists()  # only model backends get a response cache
    assert check_perception(p.target_relevance) == ("target_relevance",)
    assert p.parser.parse("Where is it?").source == "toy"
    valid = "cannot serve the reasoner role; valid: semantic, learned, openai, hf"
    with pytest.raises(ConfigError, match=valid):
        PerceptionConfig(reasoner="toy")


def test_registering_rejects_unknown_roles():
    with pytest.raises(ConfigError, match="unknown roles"):
        register_backend("bad", f"{__name__}:ToyRelevance", ("captioning",))
    assert "bad" not in BACKENDS


def test_registry_matches_the_documented_roles():
    assert {
        "semantic": ROLES,
        "lexical": ("parser", "judge"),
        "learned": ROLES,  # parser and judge: the lexical ones
        # target_relevance and room_heatmap only from captions (vision false); no detector
        "openai": tuple(r for r in ROLES if r != "detector"),
        "hf": (
            "parser",
            "captioner",
            "room_classifier",
            "target_relevance",
            "question_relevance",
            "room_heatmap",
            "reasoner",
            "chooser",
        ),
    } == perception_config.BACKEND_ROLES
