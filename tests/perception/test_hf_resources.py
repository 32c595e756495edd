"""How many hf model copies a run loads, and the GPUs Ray tasks ask for (no model is loaded)."""

from __future__ import annotations

import sys
import types

from fasteqa.config import FastEQAConfig
from fasteqa.evaluate import EvalOptions, hf_resources
from fasteqa.runner.executors import RayExecutor, make_executor

HF = {"clip_model": "google/siglip-base-patch16-224"}


def cfg(device: str) -> FastEQAConfig:
    return FastEQAConfig().with_overrides(
        {
            "perception.target_relevance": "hf",
            "perception.room_heatmap": "hf",
            "perception.hf": {**HF, "device": device},
        }
    )


def test_workers_say_how_many_copies_load():
    gpus, line = hf_resources(cfg("cpu"), EvalOptions(workers=3))
    assert gpus == 0.0
    assert "--workers 3 loads 3 copies, one per worker" in line and HF["clip_model"] in line
    assert "target_relevance, room_heatmap" in line and "on CPU" in line
    assert "1 copy" in hf_resources(cfg("cpu"), EvalOptions(workers=1))[1]
    assert hf_resources(FastEQAConfig(), EvalOptions(workers=4)) == (0.0, None)  # no hf role


def test_ray_tasks_ask_for_a_gpu_when_hf_runs_on_cuda():
    gpus, line = hf_resources(cfg("cuda"), EvalOptions(executor="ray"))
    assert gpus == 1.0 and "num_gpus=1" in line
    assert hf_resources(cfg("cpu"), EvalOptions(executor="ray"))[0] == 0.0
    ex = make_executor("ray", num_gpus=gpus)
    assert isinstance(ex, RayExecutor) and ex.num_gpus == 1.0


def test_ray_remote_gets_num_gpus(monkeypatch):
    seen = {}

    class Ref:
        def __init__(self, row):
            self.row = row

    def remote(**kw):
        seen.update(kw)

        def wrap(fn):
            return types.SimpleNamespace(remote=lambda f, task: Ref(f(task, None)))

        return wrap

    fake = types.SimpleNamespace(
        is_initialized=lambda: True,
        remote=remote,
        cluster_resources=lambda: {"CPU": 2},
        wait=lambda refs, num_returns: (refs[:1], refs[1:]),
        get=lambda ref: ref.row,
        exceptions=types.SimpleNamespace(RayError=RuntimeError),
    )
    monkeypatch.setitem(sys.modules, "ray", fake)
    rows = []
    RayExecutor(num_gpus=1.0).run([1, 2], lambda t, s: {"t": t}, lambda t, r: rows.append(r), None)
    assert seen == {"num_cpus": 1.0, "num_gpus": 1.0, "max_retries": 1} and len(rows) == 2
    seen.clear()
    RayExecutor().run([1], lambda t, s: {"t": t}, lambda t, r: None, None)
    assert "num_gpus" not in seen
