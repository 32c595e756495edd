"""build_perception: default bundle, per-role backends, lazy model imports, config errors."""

from __future__ import annotations

import subprocess
import sys

import pytest
from semantic_fixtures import scene, view

from fasteqa.errors import ConfigError
from fasteqa.perception import build_perception
from fasteqa.perception.base import ROLES, Perception
from fasteqa.perception.config import NoiseConfig, PerceptionConfig, SemanticConfig
from fasteqa.perception.lexical.judge import LexicalJudge
from fasteqa.perception.lexical.parser import LexicalParser
from fasteqa.perception.semantic.backend import SemanticBackend


def test_default_bundle_is_semantic_and_works_end_to_end():
    p = build_perception()
    assert isinstance(p, Perception)
    assert isinstance(p.reasoner, SemanticBackend)
    assert all(
        getattr(p, r) is p.reasoner
        for r in ("room_classifier", "target_relevance", "question_relevance", "room_heatmap")
    )
    assert isinstance(p.parser, LexicalParser)
    assert isinstance(p.judge, LexicalJudge)
    p.bind_scene(scene())
    obs = view((4,), (7,))
    assert p.room_classifier.classify(obs, ["living room"])[0].room == "living room"
    assert p.target_relevance.score(obs, ["sofa"])[0] > 0.5
    assert p.judge.score("q", "red", "red") == 5
    assert p.usage() == {}


def test_sub_configs_reach_the_backend():
    cfg = PerceptionConfig(
        semantic=SemanticConfig(min_room_fraction=0.9),
        noise=NoiseConfig(miss_rate=1.0),
        room_vocabulary=("kitchen", "bedroom"),
    )
    p = build_perception(cfg)
    backend = p.reasoner
    assert backend.config.min_room_fraction == 0.9
    assert backend.noise_config.miss_rate == 1.0
    assert backend.room_vocabulary == ("kitchen", "bedroom")
    assert p.parser.parse("Where is the toilet?").rooms == ()


def test_lexical_backend_for_parser_and_judge():
    p = build_perception(PerceptionConfig(parser="lexical", judge="lexical"))
    assert isinstance(p.parser, LexicalParser) and isinstance(p.judge, LexicalJudge)


def test_mappings_are_accepted_for_sub_configs():
    cfg = PerceptionConfig(semantic={"min_distinct_views": 5}, noise={"seed": 7})
    assert cfg.semantic.min_distinct_views == 5 and cfg.noise.seed == 7
    with pytest.raises(ConfigError, match="perception.semantic"):
        PerceptionConfig(semantic={"no_such_field": 1})


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (
            {"reasoner": "gpt5"},
            r"unknown perception.reasoner backend 'gpt5'; valid: semantic, lexical, learned, openai, hf",
        ),
        (
            {"target_relevance": "openai"},
            r"cannot serve the target_relevance role; valid: semantic, learned, hf",
        ),
        ({"reasoner": "lexical"}, r"cannot serve the reasoner role"),
        ({"room_vocabulary": ()}, r"room_vocabulary"),
        ({"room_vocabulary": "kitchen"}, r"room_vocabulary"),
        ({"noise": 3}, r"perception.noise must be a NoiseConfig"),
    ],
)
def test_config_errors(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        PerceptionConfig(**kwargs)


def test_build_rejects_other_objects():
    with pytest.raises(ConfigError, match="PerceptionConfig"):
        build_perception({"parser": "semantic"})


def test_openai_backend_is_built_lazily_and_shared(tmp_path):
    openai_api = pytest.importorskip("fasteqa.perception.openai.backend")
    cfg = PerceptionConfig(
        parser="openai",
        reasoner="openai",
        judge="openai",
        cache_dir=str(tmp_path / "cache"),
        openai={"base_url": "http://127.0.0.1:9/v1", "model": "tiny"},
    )
    p = build_perception(cfg)
    assert isinstance(p.parser, openai_api.OpenAIBackend)
    assert p.parser is p.reasoner is p.judge
    assert p.parser.config.model == "tiny"
    assert isinstance(p.target_relevance, SemanticBackend)
    assert set(ROLES) == {
        "parser",
        "captioner",
        "room_classifier",
        "target_relevance",
        "question_relevance",
        "room_heatmap",
        "reasoner",
        "judge",
        "chooser",
        "detector",
    }
    # The on-demand roles follow the reasoner and the room classifier (base.FOLLOWS).
    assert p.chooser.backend is p.reasoner and p.detector is p.target_relevance


def test_importing_the_default_path_does_not_import_model_libraries():
    code = (
        "import sys; from fasteqa.perception import build_perception, PerceptionConfig; "
        "build_perception(PerceptionConfig()); "
        "bad = [m for m in ('openai', 'torch', 'transformers') if m in sys.modules]; "
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_round_trip_through_the_top_level_config():
    from fasteqa.config import FastEQAConfig

    cfg = FastEQAConfig()
    again = FastEQAConfig.from_dict(cfg.to_dict())
    assert again.perception == cfg.perception
    changed = cfg.with_overrides(
        {"perception.semantic.min_distinct_views": 6, "perception.reasoner": "semantic"}
    )
    assert changed.perception.semantic.min_distinct_views == 6
    with pytest.raises(ConfigError):
        cfg.with_overrides({"perception.reasoner": "nonsense"})


def test_hf_backend_needs_its_settings():
    hf = pytest.importorskip("fasteqa.perception.hf.backend")
    cfg = PerceptionConfig(target_relevance="hf")
    assert cfg.hf is None  # HFConfig has no usable defaults
    with pytest.raises(ConfigError, match="needs its settings"):
        build_perception(cfg)
    named = PerceptionConfig(target_relevance="hf", hf={"clip_model": "some/clip"})
    assert isinstance(named.hf, hf.HFConfig) and named.hf.clip_model == "some/clip"


def test_model_settings_use_the_perception_room_vocabulary():
    pytest.importorskip("fasteqa.perception.openai.backend")
    rooms = ("kitchen", "music room")
    cfg = PerceptionConfig(room_vocabulary=rooms, openai={"model": "tiny", "room_vocabulary": ["attic"]})
    assert cfg.openai.room_vocabulary == rooms
    assert PerceptionConfig(room_vocabulary=rooms).openai.room_vocabulary == rooms
    named = PerceptionConfig(room_vocabulary=rooms, hf={"clip_model": "some/clip"})
    assert named.hf.room_vocabulary == rooms
    from fasteqa.config import FastEQAConfig

    again = FastEQAConfig().with_overrides({"perception.room_vocabulary": list(rooms)})
    assert again.perception.openai.room_vocabulary == rooms
    den = again.with_overrides({"perception.room_vocabulary": ["den"]})
    assert den.perception.openai.room_vocabulary == ("den",)
