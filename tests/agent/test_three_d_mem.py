"""The 3D-Mem peer (--preset 3d-mem): the snapshot cover rule, the letter adapter, the prefilter's
subset, the Snapshot-or-Frontier choice path, the blind fallback and the model calls per step."""

import dataclasses
from collections import Counter

import numpy as np
import pytest
from agent_helpers import SMALL_CAMERA, question_about

from fasteqa.agent import build_agent, get_preset
from fasteqa.agent.peers.letters import letter_of
from fasteqa.agent.peers.mem_frontiers import split_by_bearing
from fasteqa.agent.peers.snapshots import Frame, Snapshot, check_partition, cluster, cover_frame, recluster
from fasteqa.agent.peers.three_d_mem import kept_indices
from fasteqa.perception.base import Choice
from fasteqa.perception.factory import build_perception
from fasteqa.sim.procedural import ProceduralSimulator

CONFIG = get_preset("3d-mem").with_overrides(SMALL_CAMERA)


@pytest.fixture(scope="module")
def sim(small_camera):
    s = ProceduralSimulator(3, assets="primitive", camera=small_camera)
    yield s
    s.close()


# ----------------------------------------------------------------------------- snapshots


def test_every_object_lands_in_exactly_one_snapshot_whose_frame_saw_it():
    rng = np.random.default_rng(0)
    for _ in range(30):
        n = int(rng.integers(1, 25))
        centres = {o: tuple(rng.uniform(0, 10, 2)) for o in range(n)}
        frames = []
        for f in range(int(rng.integers(1, 12))):
            seen = rng.choice(n, size=int(rng.integers(1, n + 1)), replace=False)
            frames.append(Frame(f, {int(o): float(rng.uniform(0.4, 1)) for o in seen}))
        for o in range(n):  # every object was seen somewhere
            if not any(o in f.objects for f in frames):
                frames.append(Frame(len(frames), {o: 0.5}))
        snaps = cluster(list(range(n)), centres, frames)
        check_partition(snaps, range(n), frames)
        # a step later: two objects were moved into a re-clustering, one new object appeared
        centres[n] = (5.0, 5.0)
        frames.append(Frame(len(frames), {n: 0.9, 0: 0.8}))
        again = recluster(snaps, {0, n}, centres, frames)
        check_partition(again, range(n + 1), frames)
        untouched = [s for s in snaps if not s.objects & {0}]
        assert all(any(s.frame == a.frame and s.objects <= a.objects for a in again) for s in untouched)


def test_a_cluster_one_frame_covers_stays_whole_and_an_uncovered_one_is_split():
    centres = {1: (0.0, 0.0), 2: (0.2, 0.0), 3: (9.0, 0.0), 4: (9.2, 0.0)}
    frames = [Frame(0, {1: 1.0, 2: 1.0}), Frame(1, {3: 1.0, 4: 1.0}), Frame(2, {1: 0.5, 2: 0.5, 3: 0.5})]
    snaps = cluster([1, 2, 3, 4], centres, frames)
    # no frame saw all four: 2-means splits them into the two far-apart pairs, each seen whole
    assert sorted(sorted(s.objects) for s in snaps) == [[1, 2], [3, 4]]
    assert {s.frame for s in snaps if s.objects == {1, 2}} == {2}  # it saw more objects than frame 0
    everything = [*frames, Frame(3, {1: 0.1, 2: 0.1, 3: 0.1, 4: 0.1})]
    assert [(s.frame, s.objects) for s in cluster([1, 2, 3, 4], centres, everything)] == [(3, {1, 2, 3, 4})]


def test_the_cover_frame_prefers_a_snapshot_then_more_objects_then_confidence():
    frames = [Frame(0, {1: 0.9, 2: 0.9}), Frame(1, dict.fromkeys((1, 2, 3), 0.5))]
    frames.append(Frame(2, dict.fromkeys((1, 2, 3), 0.1)))
    assert cover_frame({1, 2}, frames).id == 1  # the most objects, then the larger confidence sum
    assert cover_frame({1, 2}, frames, used={0}).id == 0  # already a snapshot: kept
    assert cover_frame({4}, frames) is None
    with pytest.raises(ValueError, match="objects in no snapshot"):
        check_partition([Snapshot(0, {1})], [1, 2], frames)
    with pytest.raises(ValueError, match="object 1 is in the snapshots"):
        check_partition([Snapshot(0, {1}), Snapshot(1, {1, 2})], [1, 2], frames)


def test_a_wide_frontier_region_is_cut_into_arcs_of_at_most_150_degrees():
    angles = np.linspace(0, 5.5, 200)
    ring = np.rint(10 * np.stack([np.cos(angles), np.sin(angles)], axis=1)).astype(np.int64)
    parts = split_by_bearing(ring, (0, 0), 150.0)
    assert len(parts) == 3 and sum(len(p) for p in parts) == len(ring)


# ----------------------------------------------------------------------------- answers


@pytest.mark.parametrize(
    "text, letter",
    [
        ("B", "B"),
        ("C) a green chair", "C"),
        ("(b) blue", "B"),
        ("Answer: D", "D"),
        ("It is the blue one.", "B"),
        ("A red chair", None),  # "A" is an article here; two options are named
        ("the green chair", "C"),  # "chair" lies inside "green chair"
        ("purple", None),
        ("", None),
    ],
)
def test_the_letter_adapter_maps_free_text_to_an_option(text, letter):
    assert letter_of(text, ["red", "blue", "green chair", "chair"]) == letter


def test_the_prefilter_keeps_the_top_k_of_the_ranking_and_drops_zero_probability():
    assert kept_indices(Choice(2, ranking=(2, 0, 1, 3)), 2) == [2, 0]
    assert kept_indices(Choice(2, probabilities=(0.0, 0.0, 1.0, 0.0), ranking=(2, 0, 1, 3)), 10) == [2]
    assert kept_indices(Choice(0, probabilities=(0.25,) * 4, ranking=(0, 1, 2, 3)), 3) == [0, 1, 2]
    assert kept_indices(Choice(None), 10) == []


# ----------------------------------------------------------------------------- episodes


class Scripted:
    """A chooser that picks the first option whose label starts with the next scripted prefix."""

    def __init__(self, script, answer="B"):
        self.script, self.answer, self.asked = list(script), answer, []

    def choose(self, prompt, options, views=(), targets=(), want_answer=False):
        labels = [o.label for o in options]
        self.asked.append((labels, want_answer))
        if labels and not labels[0].startswith(("Frontier", "Snapshot")):  # the class prefilter
            return Choice(0, ranking=tuple(range(len(options))))
        want = self.script[0] if self.script else "Frontier"
        index = next((i for i, lab in enumerate(labels) if lab.startswith(want)), None)
        if index is None:  # not on offer yet: explore, and try again next step
            index = 0
        elif self.script:
            self.script.pop(0)
        return Choice(index, self.answer if want_answer else "explore", ranking=(index,))


def run(sim, chooser=None, **overrides):
    config = CONFIG.with_overrides(overrides)
    perception = build_perception(config.perception)
    if chooser is not None:
        perception = dataclasses.replace(perception, chooser=chooser)
    perception.bind_scene(sim.metadata)
    return build_agent(config, perception).run(sim, question_about(sim).task())


def test_a_chosen_snapshot_is_walked_to_and_its_answer_is_the_episodes(sim):
    chooser = Scripted(["Frontier", "Snapshot"], answer="C) the kitchen")
    result = run(sim, chooser)
    assert result.answer.answer == "C" and result.answer_source == "policy"
    assert result.stopped and result.stop_reason == "policy"
    assert result.steps[-1].step_type == "snapshot" and result.steps[-1].action == "stop"
    choices = [a for a in chooser.asked if a[0][0].startswith(("Frontier", "Snapshot"))]
    assert not chooser.script  # the snapshot was chosen ...
    after = [s for s in result.steps if s.step_type == "snapshot"]
    assert after and all("chooser" not in s.model_calls for s in after[1:])  # ... and no more queries
    assert choices[-1][1] is True  # the snapshot choice asks for the answer


def test_no_snapshot_chosen_means_a_blind_answer_that_says_so(sim):
    result = run(sim, Scripted([]), **{"agent.max_steps": 3})
    assert result.answer_source == "blind" and result.stop_reason == "budget"
    assert result.answer.answer in "ABCD" and sum(s.counts_toward_budget for s in result.steps) == 3
    assert sum(Counter(s.model_calls)["answer"] for s in result.steps) == 1


def test_model_calls_per_step_match_the_original(sim):
    """3D-Mem's code: the detector on the 3 views of each step (7 on the first), then 2 chooser
    calls (prefilter, choice) while it explores, none once a snapshot is chosen; no per-view role
    of FAST-EQA is called."""
    result = run(sim, Scripted(["Frontier", "Frontier", "Frontier"]), **{"agent.max_steps": 4})
    steps = [s for s in result.steps if s.counts_toward_budget]
    assert [s.model_calls.get("detector") for s in steps] == [7, 3, 3, 3]
    assert all(s.model_calls.get("chooser") == 2 for s in steps[1:])
    assert steps[0].model_calls.get("chooser") in (1, 2)  # no prefilter while no object is known
    roles = set().union(*(s.model_calls for s in result.steps))
    assert roles <= {"parser", "detector", "chooser", "answer"}
    assert result.views == 7 + 3 * 3 and result.glimpses >= 1


def test_the_oracle_episode_runs_and_answers(sim):
    result = run(sim)
    assert result.answer.answer in "ABCD" and result.answer_source in ("policy", "blind")
    assert result.views >= 7 and len(result.memory) == 0


def test_the_preset_runs_end_to_end_and_its_rows_say_what_a_step_was(tmp_path):
    from fasteqa.bench.procedural.generator import generate_benchmark, write_jsonl
    from fasteqa.cli import main
    from fasteqa.rundir import read_results

    bench = tmp_path / "b.jsonl"
    write_jsonl(generate_benchmark([3], per_house=2, rng_seed=0), bench)
    out = tmp_path / "run"
    cheap = ["--set", "camera.width=160", "--set", "camera.height=120", "--set", "agent.max_steps=3"]
    argv = ["eval", "--benchmark", str(bench), "--out", str(out), "--preset", "3d-mem", "--quiet", *cheap]
    assert main(argv) == 0
    rows = read_results(out / "results.jsonl")
    assert [r["error"] for r in rows] == [None, None]
    for r in rows:
        assert r["views"] >= 7 and r["glimpses"] >= 0 and r["answer_source"] in ("policy", "blind")
        assert r["steps"] <= 3 and r["model_calls"]["detector"] >= 7
        assert {"chooser", "detector"} <= set(r["oracle_roles"])  # the semantic backend reads the labels
        assert not {"room_classifier", "target_relevance", "question_relevance"} & set(r["oracle_roles"])


def test_the_summary_puts_methods_with_different_steps_on_one_scale():
    from fasteqa.bench.metrics import summarize

    base = {"choices": ["a", "b"], "correct": True, "budget_area_m2": 100.0, "trial": 0}
    rows = [
        {**base, "steps": 10, "views": 30, "path_length_m": 8.0},  # 3d-mem like: 3 views, 0.8 m a step
        {**base, "steps": 10, "views": 10, "path_length_m": 24.0},  # fast-eqa like: 1 view, 2.4 m a step
    ]
    s = summarize(rows, "procedural")
    assert s["normalized_steps"] == pytest.approx(10 / 30)  # sqrt(100 * 9) = 30
    assert s["normalized_views"] == pytest.approx(20 / 30)
    assert s["mean_path_length_m"] == pytest.approx(16.0)
    old = summarize([{k: v for k, v in rows[0].items() if k != "views"}], "procedural")
    assert old["normalized_views"] is None  # rows written before views were recorded
