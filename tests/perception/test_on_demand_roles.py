"""The on-demand roles (chooser, detector): which backend serves them, that configs and run
directories from before they existed keep their identity, and when a run lists them as oracle
roles."""

from __future__ import annotations

import json

import pytest

from fasteqa import rundir
from fasteqa.cli.options import perception_overrides
from fasteqa.config import FastEQAConfig
from fasteqa.errors import ConfigError
from fasteqa.evaluate import complete_config
from fasteqa.perception.base import FOLLOWS, ON_DEMAND_ROLES, ROLES
from fasteqa.perception.config import PerceptionConfig
from fasteqa.perception.factory import build_perception
from fasteqa.perception.semantic.backend import SemanticBackend

LEARNED = {r: "learned" for r in ROLES if r not in ("captioner", *ON_DEMAND_ROLES)}


def test_left_at_none_they_follow_the_reasoner_and_the_room_classifier():
    assert ON_DEMAND_ROLES == ("chooser", "detector") == ROLES[-2:]
    assert FOLLOWS == {"chooser": "reasoner", "detector": "room_classifier"}
    cfg = PerceptionConfig()
    assert cfg.chooser is None and cfg.detector is None
    assert cfg.backend_of("chooser") == cfg.backend_of("detector") == "semantic"
    p = build_perception(cfg)
    assert isinstance(p.chooser, SemanticBackend) and p.chooser is p.detector is p.reasoner
    learned = PerceptionConfig(**LEARNED)
    assert (learned.backend_of("chooser"), learned.backend_of("detector")) == ("learned", "learned")
    # The openai backend detects nothing: its room classifier leaves the detector unserved.
    chat = PerceptionConfig(
        reasoner="openai", room_classifier="openai", openai={"base_url": "http://127.0.0.1:9/v1"}
    )
    assert (chat.backend_of("chooser"), chat.backend_of("detector")) == ("openai", None)
    assert "detector" not in chat.active_roles
    bundle = build_perception(chat)
    assert bundle.detector is None
    with pytest.raises(
        ConfigError, match="needs the detector role.*perception.detector to one of semantic, learned"
    ):
        bundle.require("detector")
    # Named, a role is served by that backend whatever the reasoner's.
    mixed = PerceptionConfig(
        reasoner="openai", detector="semantic", openai={"base_url": "http://127.0.0.1:9/v1"}
    )
    assert mixed.backend_of("detector") == "semantic" and mixed.backend_of("chooser") == "openai"
    with pytest.raises(ConfigError, match="cannot serve the detector role; valid: semantic, learned"):
        PerceptionConfig(detector="openai")


def test_perception_flag_leaves_them_following():
    over = perception_overrides("learned")
    assert "perception.chooser" not in over and "perception.detector" not in over
    assert "perception.detector" not in perception_overrides("hf", frozenset({"judge"}))  # hf detects nothing


def test_configs_and_run_directories_from_before_keep_their_identity():
    new = {"benchmark": "b", "simulator": "procedural", "config": FastEQAConfig().to_dict()}
    assert new["config"]["perception"]["chooser"] is None and new["config"]["perception"]["detector"] is None
    old = json.loads(json.dumps(new))
    del old["config"]["perception"]["chooser"], old["config"]["perception"]["detector"]
    assert rundir.resume_difference(old, new, complete_config)[0] is None
    over = FastEQAConfig().with_overrides(perception_overrides("learned"))
    old_learned = {**new, "config": json.loads(json.dumps(over.to_dict()))}
    del old_learned["config"]["perception"]["chooser"], old_learned["config"]["perception"]["detector"]
    assert (
        rundir.resume_difference(old_learned, {**new, "config": over.to_dict()}, complete_config)[0] is None
    )


def test_oracle_roles_list_them_only_for_a_policy_that_calls_them():
    from fasteqa.agent.registry import POLICIES, register_policy

    cfg = PerceptionConfig()
    assert not set(ON_DEMAND_ROLES) & set(cfg.oracle_roles)
    assert cfg.oracle_roles_for(("detector",)) == (*cfg.oracle_roles, "detector")
    assert FastEQAConfig().oracle_roles == cfg.oracle_roles
    register_policy("test-chooser", "fasteqa.agent.policy:build_fbe", calls=("chooser",))
    try:
        run = FastEQAConfig(policy="test-chooser")
        assert run.oracle_roles == (*cfg.oracle_roles, "chooser")
        learned = FastEQAConfig(policy="test-chooser", perception=PerceptionConfig(**LEARNED))
        assert learned.oracle_roles == ()
    finally:
        POLICIES.unregister("test-chooser")
    with pytest.raises(ConfigError, match="calls must name on-demand roles"):
        register_policy("test-bad", "fasteqa.agent.policy:build_fbe", calls=("reasoner",))


def test_oracle_roles_are_those_the_run_configuration_calls():
    """A policy whose roles depend on its config (``PolicySpec.roles``) lists exactly those:
    explore-eqa's chooser only with prompt points, its per-view roles from ``view_roles``;
    fine-eqa neither target relevance nor the captioner, the room heatmap only when it finds the
    point in the region with it."""
    from fasteqa.agent.registry import get_preset

    ee = get_preset("explore-eqa")
    assert ee.oracle_roles == ("parser", "question_relevance", "reasoner", "judge", "chooser")
    projection = ee.with_overrides({"agent.explore_eqa.values": "projection"})
    assert "chooser" not in projection.oracle_roles and "question_relevance" in projection.oracle_roles
    fe = get_preset("fine-eqa")
    assert fe.oracle_roles == (
        "parser", "room_classifier", "question_relevance", "room_heatmap", "reasoner", "judge", "chooser"
    )
    by_letter = fe.with_overrides({"agent.fine_eqa.region_point": "chooser"})
    assert "room_heatmap" not in by_letter.oracle_roles and "chooser" in by_letter.oracle_roles
    learned = ee.with_overrides({"perception.question_relevance": "learned"})
    assert "question_relevance" not in learned.oracle_roles
