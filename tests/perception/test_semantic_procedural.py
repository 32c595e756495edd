"""The semantic reasoner on generated procedural benchmark questions, and on rendered views.

Memories are synthetic label views built from the house metadata (no rendering): with the
evidence (a view of every evidence object and of every room the question names) the reasoner
must answer >= 95 % right; with views of unrelated rooms only it must not beat chance by much.
"""

from __future__ import annotations

import numpy as np
import pytest
from semantic_fixtures import memory, spread, view

from fasteqa.errors import FastEQAError
from fasteqa.perception import LexicalJudge, SemanticBackend
from fasteqa.types import Question, SceneMetadata

generator = pytest.importorskip("fasteqa.bench.procedural.generator")
N_HOUSES, PER_HOUSE = 8, 12


@pytest.fixture(scope="module")
def benchmark():
    from fasteqa.sim.procedural import ProceduralSimulator

    rows = generator.generate_benchmark(range(N_HOUSES), PER_HOUSE, rng_seed=5)
    metas = {}
    for seed in range(N_HOUSES):
        sim = ProceduralSimulator(seed, assets="primitive")
        metas[f"procedural:{seed}"] = sim.metadata
        sim.close()
    return rows, metas


def _room_view(meta: SceneMetadata, room_id: int):
    objects = tuple(o.id for o in meta.objects if o.room_id == room_id)[:6]
    return view((room_id,), objects, metadata=meta)


def _question_rooms(meta: SceneMetadata, row: dict) -> list[int]:
    names = set(row["rooms"])
    return [r.id for r in meta.rooms if r.name in names]


def _with_evidence(meta: SceneMetadata, row: dict):
    by_id = {o.id: o for o in meta.objects}
    views = [view((by_id[e].room_id,), (e,), metadata=meta) for e in row["evidence"]]
    views += [_room_view(meta, rid) for rid in _question_rooms(meta, row)]
    return spread(views)


def _without_evidence(meta: SceneMetadata, row: dict):
    by_id = {o.id: o for o in meta.objects}
    avoid = set(_question_rooms(meta, row)) | {by_id[e].room_id for e in row["evidence"]}
    views = [_room_view(meta, r.id) for r in meta.rooms if r.id not in avoid]
    return spread(views[:4])


def _run(rows, metas, build_views):
    backend, judge = SemanticBackend(), LexicalJudge()
    outcomes = []
    for row in rows:
        meta = metas[row["scene_id"]]
        backend.bind_scene(meta)
        choices = tuple(row["choices"]) if row["choices"] else None
        q = Question(
            row["question_id"], row["scene_id"], row["question"], choices, row["answer"], row["category"]
        )
        parsed = backend.parse(q.question, q.choices)
        result = backend.answer(q, parsed, memory(*build_views(meta, row)))
        if choices:
            real = [c for c in choices if "do not choose" not in c.lower()]
            outcomes.append((row, result.answer == row["answer"], 1.0 / len(real)))
        else:
            outcomes.append((row, judge.score(q.question, row["answer"], result.answer) >= 4, None))
    return outcomes


def test_answers_from_memory_with_evidence(benchmark):
    rows, metas = benchmark
    outcomes = _run(rows, metas, _with_evidence)
    wrong = [(r["category"], r["question"], r["choices"], r["answer"]) for r, ok, _ in outcomes if not ok]
    accuracy = 1 - len(wrong) / len(outcomes)
    assert len({r["category"] for r in rows}) >= 6
    assert accuracy >= 0.95, wrong
    # every template, the four-option forms of existence, state and comparison included
    by_template: dict[str, list[bool]] = {}
    for r, ok, _ in outcomes:
        by_template.setdefault(r["template"], []).append(ok)
    assert {"exr", "st", "same", "idc", "ct"} <= set(by_template), sorted(by_template)
    for tpl, oks in by_template.items():
        assert len(oks) < 4 or np.mean(oks) >= 0.85, (tpl, oks)


def test_without_evidence_is_near_chance(benchmark):
    rows, metas = benchmark
    outcomes = [
        (r, ok, chance) for r, ok, chance in _run(rows, metas, _without_evidence) if chance is not None
    ]
    accuracy = np.mean([ok for _, ok, _ in outcomes])
    chance = np.mean([c for _, _, c in outcomes])
    assert chance == 0.25  # four real options everywhere
    assert accuracy <= chance + 0.15, (accuracy, chance)


def test_rendered_views_and_memory_only():
    """On real rendered frames: contracts hold, and an object never in view is never claimed."""
    from fasteqa.sim.procedural import ProceduralSimulator

    try:
        sim = ProceduralSimulator(0, assets="primitive")
        views = [sim.reset()] + [sim.turn(np.pi / 2) for _ in range(3)]
    except FastEQAError as e:  # no OpenGL context on this machine
        pytest.skip(f"renderer unavailable: {e}")
    meta = sim.metadata
    sim.close()
    backend = SemanticBackend()
    backend.bind_scene(meta)
    seen = set()
    for obs in views:
        assert {d.room for d in backend.classify(obs, backend.room_vocabulary)} <= {
            r.type for r in meta.rooms
        }
        ids, counts = np.unique(obs.instance, return_counts=True)
        visible = {
            int(i) for i, c in zip(ids, counts, strict=True) if i > 0 and c / obs.instance.size >= 0.002
        }
        seen |= visible
        cats = sorted({meta.object(i).category for i in visible})
        if cats:
            assert backend.score(obs, cats).min() > 0.0
        hm = backend.heatmap(obs, meta.rooms[0].name)
        assert hm.shape == obs.shape and 0.0 <= hm.min() <= hm.max() <= 1.0
    seen_cats = {meta.object(i).category for i in seen}
    unseen = sorted({o.category for o in meta.objects} - seen_cats)
    assert unseen, "every category is in view; pick another house"
    for cat in unseen[:3]:
        q = Question("q", meta.scene_id, f"Is there a {cat} in the house?", ("Yes", "No"))
        result = backend.answer(
            q, backend.parse(q.question, q.choices), memory(*[v.downsampled(4) for v in views])
        )
        assert result.answer == "B", result.raw
    for cat in sorted(seen_cats)[:3]:
        q = Question("q", meta.scene_id, f"Is there a {cat} in the house?", ("Yes", "No"))
        result = backend.answer(q, backend.parse(q.question, q.choices), memory(*views))
        assert result.answer == "A", result.raw
