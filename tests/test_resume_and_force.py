"""Resuming a run whose config.json predates a config field (issue 25, item 6c) and ``--force``
with the same configuration (item 6d), through the runner's test double (test_evaluate.py)."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pytest

from fasteqa import rundir
from fasteqa.cli.logs import run_log
from fasteqa.config import FastEQAConfig
from fasteqa.errors import ConfigError
from fasteqa.evaluate import EvalOptions, complete_config, plan_evaluation, run_evaluation
from fasteqa.types import Question
from test_evaluate import CHEAP, FAKE, make_questions


def _drop(run: Path, *paths: str) -> None:
    """Take config fields out of a run's config.json, as if an older fasteqa had written it."""
    cfg_path = run / rundir.CONFIG_JSON
    saved = json.loads(cfg_path.read_text())
    for path in paths:
        node = saved["config"]
        *parents, last = path.split(".")
        for p in parents:
            node = node[p]
        del node[last]
    cfg_path.write_text(json.dumps(saved))


def test_a_config_json_without_a_field_at_its_default_resumes_and_run_log_says_so(tmp_path: Path):
    qs = make_questions(4)
    run = tmp_path / "run"
    run_evaluation("b", run, CHEAP, EvalOptions(components=FAKE, limit=2), questions=qs)
    _drop(run, "seed")  # FastEQAConfig's default seed is 0, CHEAP's too
    assert plan_evaluation("b", run, CHEAP, EvalOptions(), questions=qs).conflict is None
    with run_log(run, "eval (test)"):
        again = run_evaluation("b", run, CHEAP, EvalOptions(components=FAKE), questions=qs)
    assert (again.n_run, again.n_skipped) == (2, 2)
    log = (run / rundir.RUN_LOG).read_text()
    assert "before the config field(s) config.seed existed" in log and "resumes" in log
    assert json.loads((run / rundir.CONFIG_JSON).read_text())["config"]["seed"] == 0  # upgraded


def test_a_missing_field_that_is_not_at_its_default_is_refused_and_named(tmp_path: Path):
    qs = make_questions(2)
    run = tmp_path / "run"
    run_evaluation("b", run, CHEAP, EvalOptions(components=FAKE), questions=qs)
    _drop(run, "policy")  # the default policy is fast-eqa, CHEAP runs "blind"
    refused = r"config\.policy: not in the saved config\.json .*resumes only at 'fast-eqa' .*; now 'blind'"
    with pytest.raises(ConfigError, match=refused):
        run_evaluation("b", run, CHEAP, EvalOptions(components=FAKE), questions=qs)
    assert "config.policy" in plan_evaluation("b", run, CHEAP, EvalOptions(), questions=qs).conflict


def test_resume_difference_with_the_real_config():
    new = {"benchmark": "b", "simulator": "procedural", "config": FastEQAConfig().to_dict()}
    old = json.loads(json.dumps(new))
    del old["config"]["perception"]["cache_dir"], old["config"]["mapping"]  # a field, a section
    assert rundir.identity_difference(old, new) is not None
    diff, added = rundir.resume_difference(old, new, complete_config)
    assert diff is None and added == ["config.mapping", "config.perception.cache_dir"]
    changed = {**new, "config": FastEQAConfig().with_overrides({"perception.cache_dir": "/c"}).to_dict()}
    diff, _ = rundir.resume_difference(old, changed, complete_config)
    assert diff.startswith("config.perception.cache_dir: not in the saved config.json")
    # A field present in both still counts: a missing one does not hide it.
    seeded = {**new, "config": FastEQAConfig(seed=3).to_dict()}
    assert rundir.resume_difference(old, seeded, complete_config)[0] == "config.seed: saved 0, now 3"
    # A field the saved run has and the package no longer knows is a difference, as before.
    gone = json.loads(json.dumps(new))
    gone["config"]["retired_field"] = 1
    assert "retired_field only in the saved run" in rundir.resume_difference(gone, new, complete_config)[0]


def test_force_with_the_same_configuration_starts_over_and_says_what_it_moved(tmp_path: Path, caplog):
    qs = make_questions(3)
    run = tmp_path / "run"
    run_evaluation("b", run, CHEAP, EvalOptions(components=FAKE), questions=qs)
    assert (run / rundir.EPISODES_DIR).is_dir()
    with caplog.at_level("WARNING", logger="fasteqa"):
        forced = run_evaluation("b", run, CHEAP, EvalOptions(components=FAKE, force=True), questions=qs)
    assert (forced.n_run, forced.n_skipped) == (3, 0)
    (old_results,) = run.glob("results.*.jsonl")
    (old_episodes,) = run.glob("episodes.*")
    assert len(rundir.read_results(old_results)) == 3 and old_episodes.is_dir()
    said = " ".join(r.getMessage() for r in caplog.records)
    assert "starting over (--force)" in said
    assert f"results.jsonl -> {old_results.name}" in said and f"episodes -> {old_episodes.name}" in said
    rows = rundir.read_results(run / rundir.RESULTS_JSONL)
    assert Counter(r["question_id"] for r in rows) == Counter({q.question_id: 1 for q in qs})
    # A second --force within the same second does not overwrite the first one's files.
    run_evaluation("b", run, CHEAP, EvalOptions(components=FAKE, force=True, record=False), questions=qs)
    assert len(list(run.glob("results.*.jsonl"))) == 2


def test_a_field_whose_absence_meant_another_value_is_refused_at_the_new_default():
    # mapping.lintel_min_solid was 0.2, hard-coded, before it became a field with the default 0.1:
    # a run started then did 0.2, so it resumes at 0.2 only.
    new = {"benchmark": "b", "simulator": "procedural", "config": FastEQAConfig().to_dict()}
    old = json.loads(json.dumps(new))
    del old["config"]["mapping"]["lintel_min_solid"]
    diff, added = rundir.resume_difference(old, new, complete_config)
    assert added == ["config.mapping.lintel_min_solid"]
    assert diff == (
        "config.mapping.lintel_min_solid: not in the saved config.json (written before the field "
        "existed), so it resumes only at 0.2 (what that run did); now 0.1; "
        "--set mapping.lintel_min_solid=0.2 resumes it"
    )
    at_old = {**new, "config": FastEQAConfig().with_overrides({"mapping.lintel_min_solid": 0.2}).to_dict()}
    assert rundir.resume_difference(old, at_old, complete_config)[0] is None


def test_a_backend_setting_the_run_never_used_does_not_block_its_resume():
    # perception.openai.readable_decisions did not exist before (its absence means False, the
    # default is now True): a run whose roles were all served by semantic never read it.
    new = {"benchmark": "b", "simulator": "procedural", "config": FastEQAConfig().to_dict()}
    old = json.loads(json.dumps(new))
    del old["config"]["perception"]["openai"]["readable_decisions"]
    assert rundir.resume_difference(old, new, complete_config) == (
        None, ["config.perception.openai.readable_decisions"]
    )
    # A run whose reasoner was the openai backend did: it resumes only at what it did then.
    chat = FastEQAConfig().with_overrides({"perception.reasoner": "openai"}).to_dict()
    new, old = {**new, "config": chat}, json.loads(json.dumps({**new, "config": chat}))
    del old["config"]["perception"]["openai"]["readable_decisions"]
    diff, _ = rundir.resume_difference(old, new, complete_config)
    assert diff.startswith("config.perception.openai.readable_decisions: not in the saved config.json")
    assert "--set perception.openai.readable_decisions=false resumes it" in diff


def test_a_run_made_before_house_generator_versions_resumes_on_its_benchmark_file():
    # Questions of a file without ``generator`` keys are of version 1: the run's houses (and its
    # config.json) are those of version 1 whatever the configuration, as before versions existed.
    from fasteqa.runner.simulators import with_house_generator

    old_file = [Question("q0", "procedural:3", "Where?", generator=1)]
    config = with_house_generator(FastEQAConfig(), old_file)
    assert config.house.generator_version == 1
    new = {"benchmark": "b", "simulator": "procedural", "config": config.to_dict()}
    old = json.loads(json.dumps(new))
    del old["config"]["house"]["generator_version"], old["config"]["house"]["min_clear_width_m"]
    assert rundir.resume_difference(old, new, complete_config)[0] is None
    # A run of questions without a version (fasteqa run) made its houses with version 1 too: at
    # today's default (2) it is refused, with the field named.
    today = {**new, "config": FastEQAConfig().to_dict()}
    diff, _ = rundir.resume_difference(old, today, complete_config)
    assert diff.startswith("config.house.generator_version: not in the saved config.json")
    unversioned = [Question("q", "procedural:3", "Where?")]
    assert with_house_generator(FastEQAConfig(), unversioned).house.generator_version == 2
    with pytest.raises(ConfigError, match="mixes questions of house generator versions"):
        with_house_generator(FastEQAConfig(), [*old_file, Question("q1", "procedural:4", "?", generator=2)])
