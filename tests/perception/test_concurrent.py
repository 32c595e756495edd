"""The per-step calls issued concurrently (perception.concurrent.sense_view) against a local
chat-completions server that answers after a fixed delay."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest

pytest.importorskip("openai")

from fake_openai_server import FakeChatServer, Reply  # noqa: E402

from fasteqa.errors import ConfigError, ModelResponseError  # noqa: E402
from fasteqa.perception.base import Perception  # noqa: E402
from fasteqa.perception.cache import ResponseCache  # noqa: E402
from fasteqa.perception.openai.backend import OpenAIBackend, OpenAIConfig  # noqa: E402
from fasteqa.perception.shared.concurrent import sense_view  # noqa: E402
from fasteqa.types import Observation, Pose  # noqa: E402

KEY_ENV = "FASTEQA_TEST_OPENAI_KEY"
DELAY_S = 0.3
VOCAB = ("kitchen", "bedroom", "living room")


class SlowScorer:
    """Target relevance that takes ``DELAY_S`` per call (a remote scorer), records its threads."""

    def __init__(self, max_concurrency: int = 4):
        self.max_concurrency = max_concurrency
        self.threads: list[str] = []

    def score(self, obs, targets):
        self.threads.append(threading.current_thread().name)
        time.sleep(DELAY_S)
        return [0.25 * (i + 1) for i in range(len(targets))]


class Local:
    """A local backend for the three roles (no max_concurrency): runs in the caller's thread."""

    def __init__(self):
        self.threads: list[str] = []

    def classify(self, obs, vocabulary):
        self.threads.append(threading.current_thread().name)
        return []

    def score(self, obs, targets):
        self.threads.append(threading.current_thread().name)
        return [0.0] * len(targets)

    def p_yes(self, obs, question):
        self.threads.append(threading.current_thread().name)
        return 0.5


def answer(body: dict) -> Reply:
    if body.get("response_format"):
        return Reply(json.dumps({"rooms": ["kitchen"]}), sleep_s=DELAY_S)
    return Reply("Yes", top_logprobs={"Yes": 0.8, "No": 0.2}, sleep_s=DELAY_S)


@pytest.fixture
def server():
    s = FakeChatServer(default=answer)
    yield s
    s.close()


@pytest.fixture(autouse=True)
def api_key(monkeypatch):
    monkeypatch.setenv(KEY_ENV, "sk-test-concurrent")


def obs() -> Observation:
    rgb = np.random.default_rng(0).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    return Observation(
        rgb=rgb, depth=np.ones((48, 64), np.float32), T_world_camera=np.eye(4), K=np.eye(3), pose=Pose(0, 0)
    )


def bundle(server, tmp_path, name: str, max_concurrency: int) -> tuple[Perception, ResponseCache]:
    cache = ResponseCache(tmp_path / name)
    cfg = OpenAIConfig(
        model="fake-vlm", base_url=server.url, api_key_env=KEY_ENV, max_concurrency=max_concurrency
    )
    oa, local = OpenAIBackend(cfg, cache=cache), Local()
    p = Perception(oa, oa, SlowScorer(max_concurrency), oa, local, local)
    return p, cache


def timed(p: Perception):
    t0 = time.perf_counter()
    out = sense_view(p, obs(), VOCAB, ["sofa", "lamp"], "Is the sofa red?")
    return out, time.perf_counter() - t0


@pytest.mark.slow
def test_concurrent_matches_sequential_and_waits_for_the_slowest_only(server, tmp_path):
    seq, seq_cache = bundle(server, tmp_path, "seq", max_concurrency=1)
    con, con_cache = bundle(server, tmp_path, "con", max_concurrency=4)
    seq_out, seq_s = timed(seq)
    con_out, con_s = timed(con)
    assert con_out == seq_out
    assert seq_s >= 3 * DELAY_S and con_s < 2 * DELAY_S
    seq_keys = sorted(p.name for p in (tmp_path / "seq").rglob("*.json"))
    con_keys = sorted(p.name for p in (tmp_path / "con").rglob("*.json"))
    assert seq_keys == con_keys and len(seq_keys) == 2  # the same requests, the same cache keys
    assert seq.room_classifier.usage.snapshot() == con.room_classifier.usage.snapshot()


def test_local_backends_stay_in_the_calling_thread():
    local = Local()
    p = Perception(local, local, local, local, local, local)
    rooms, clip, vqa = sense_view(p, obs(), VOCAB, ["sofa"], "q?")
    assert (rooms, clip, vqa) == ([], [0.0], 0.5)
    assert set(local.threads) == {threading.current_thread().name}


def test_first_error_in_sequential_order_is_raised(server, tmp_path):
    server.push(Reply(status=400, error_message="image too large"))
    p, _ = bundle(server, tmp_path, "err", max_concurrency=4)
    with pytest.raises(ModelResponseError) as e:
        sense_view(p, obs(), VOCAB, ["sofa"], "q?")
    assert e.value.kind == "http 400"


def test_max_concurrency_is_checked():
    with pytest.raises(ConfigError, match="max_concurrency"):
        OpenAIConfig(max_concurrency=0)
