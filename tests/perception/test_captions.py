"""Text-only endpoints (perception.openai.vision false) work from the views' captions: no image
is sent, the captions are in the prompt text, every view is captioned once; the config names
what is missing; the captioner is an oracle role on the semantic backend."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("openai")

from fake_openai_server import FakeChatServer, Reply  # noqa: E402

from fasteqa.cli import main  # noqa: E402
from fasteqa.cli.options import resolve_config  # noqa: E402
from fasteqa.cli.parser import build_parser  # noqa: E402
from fasteqa.config import FastEQAConfig  # noqa: E402
from fasteqa.errors import ConfigError  # noqa: E402
from fasteqa.perception.check import check_perception, synthetic_observations, synthetic_scene  # noqa: E402
from fasteqa.perception.factory import build_perception  # noqa: E402
from fasteqa.perception.semantic.backend import SemanticBackend  # noqa: E402

KEY_ENV = "FASTEQA_TEST_CAPTION_KEY"
KEY = "sk-caption-test-secret"
# One reply every text-only role can read: parser JSON (with rooms), stop and answer lines, a rating.
EVERY_ROLE = (
    '{"targets": [{"name": "sofa", "room": "living room"}], "rooms": ["living room"], '
    '"question_type": "location"}\nStop: yes\nAnswer: A\nScore: 4'
)
CHEAP = ["--set", "camera.width=160", "--set", "camera.height=120", "--set", "agent.max_steps=3"]
CHEAP += ["--set", "agent.spin_views=2"]


@pytest.fixture
def server():
    s = FakeChatServer(default=lambda body: Reply(EVERY_ROLE, top_logprobs={"Yes": 0.7, "No": 0.3}))
    s.served_model = "served-text-model"
    yield s
    s.close()


@pytest.fixture(autouse=True)
def key(monkeypatch):
    monkeypatch.setenv(KEY_ENV, KEY)


def resolve(*extra: str) -> FastEQAConfig:
    argv = ["eval", "--benchmark", "b", "--out", "o", *extra]
    return resolve_config(build_parser().parse_args(argv))


def text_only(url: str, *extra: str) -> list[str]:
    return [
        "--perception", "openai",
        "--set", "perception.openai.vision=false",
        "--set", "perception.captioner=semantic",
        "--set", f"perception.openai.base_url={url}",
        "--set", "perception.openai.model=text-model",
        "--set", f"perception.openai.api_key_env={KEY_ENV}",
        *extra,
    ]  # fmt: skip


def sent_images(server: FakeChatServer) -> list[dict]:
    return [
        part
        for r in server.requests
        for m in r.body.get("messages", [])
        if isinstance(m.get("content"), list)
        for part in m["content"]
        if part.get("type") == "image_url"
    ]


def prompt_texts(server: FakeChatServer) -> list[str]:
    out = []
    for r in server.requests:
        for m in r.body.get("messages", []):
            c = m.get("content")
            out.append(c if isinstance(c, str) else " ".join(p.get("text", "") for p in c))
    return out


# ----------------------------------------------------------------------------- configuration


def test_text_only_needs_a_captioner_and_says_how_to_get_one():
    with pytest.raises(ConfigError, match=r"assign a captioner: --set perception\.captioner=learned"):
        resolve("--perception", "openai", "--set", "perception.openai.vision=false")
    with pytest.raises(ConfigError, match="text-only endpoint .* cannot caption views"):
        resolve(
            "--set", "perception.openai.vision=false",
            "--set", "perception.reasoner=openai",
            "--set", "perception.captioner=openai",
        )  # fmt: skip
    valid = r"cannot serve the target_relevance role; valid: semantic, learned, hf"
    with pytest.raises(ConfigError, match=valid):
        resolve("--set", "perception.target_relevance=openai")  # vision true: no image similarity
    with pytest.raises(ConfigError, match="openai.vision must be true or false"):
        resolve("--set", "perception.openai.vision=maybe")


def test_text_only_setting_puts_every_role_on_the_model_but_the_captioner():
    cfg = resolve(*text_only("http://127.0.0.1:9/v1")).perception
    assert cfg.oracle_roles == ("captioner",)
    assert cfg.caption_roles == (  # the chooser follows the reasoner (base.FOLLOWS)
        "room_classifier", "target_relevance", "question_relevance", "room_heatmap", "reasoner", "chooser"
    )  # fmt: skip
    assert all(cfg.backend_of(r) == "openai" for r in cfg.caption_roles + ("parser", "judge"))
    # a vision endpoint for the captioner: nothing is served by ground truth
    roles = '{"captioner": {"vision": true, "model": "vision-model"}}'
    cfg = resolve(
        *text_only("http://127.0.0.1:9/v1"),
        "--set", "perception.captioner=openai",
        "--set", f"perception.openai.roles={roles}",
    ).perception  # fmt: skip
    assert cfg.oracle_roles == () and cfg.captioner == "openai"
    # with vision, the captioner is neither built nor reported
    plain = resolve("--set", "perception.captioner=semantic").perception
    assert plain.caption_roles == () and "captioner" not in plain.oracle_roles
    assert build_perception(plain).captioner is None


# ----------------------------------------------------------------------------- the caption path


def test_text_only_roles_conform_and_send_captions_instead_of_images(server):
    cfg = resolve(*text_only(server.url)).perception
    p = build_perception(cfg)
    assert isinstance(p.captioner, SemanticBackend)
    checked = check_perception(p.reasoner, observations=synthetic_observations(), metadata=synthetic_scene())
    assert "captioner" not in checked and "target_relevance" in checked and "reasoner" in checked
    assert server.requests and not sent_images(server)
    texts = prompt_texts(server)
    caption = p.captioner.caption(synthetic_observations()[0])
    assert "red sofa" in caption and "living room" in caption
    assert sum(caption in t for t in texts) >= 4  # rooms, relevance, p(yes), stop, answer
    heat = p.room_heatmap.heatmap(synthetic_observations()[0], "kitchen")
    assert heat.dtype.name == "float32" and heat.min() == heat.max() == 1.0  # no positions in text


def test_a_view_with_a_caption_is_not_captioned_again(server):
    from dataclasses import replace

    p = build_perception(resolve(*text_only(server.url)).perception)
    p.bind_scene(synthetic_scene())
    obs = replace(synthetic_observations()[0], caption="A green armchair beside a window.")
    described, made = p.described(obs)
    assert described is obs and not made
    p.question_relevance.p_yes(obs, "Is there an armchair?")
    assert "A green armchair beside a window." in prompt_texts(server)[-1]
    fresh, made = p.described(synthetic_observations()[0].downsampled(2))
    assert made and fresh.caption and fresh.downsampled(2).caption == fresh.caption


# ----------------------------------------------------------------------------- end to end


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    path = tmp_path_factory.mktemp("bench") / "b.jsonl"
    argv = ["bench", "generate", "--houses", "1", "--seed", "0", "--per-house", "2", "--out", str(path)]
    assert main([*argv, "--quiet"]) == 0
    return path


def test_eval_runs_text_only_with_the_captioner_as_the_only_oracle_role(server, bench, tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["eval", "--benchmark", str(bench), "--out", str(out), "--quiet", *CHEAP, *text_only(server.url)]
    assert main(argv) == 0
    assert "ORACLE RUN: ground truth served captioner" in capsys.readouterr().out
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    summary = json.loads((out / "summary.json").read_text())
    assert len(rows) == 2 and not any(r["error"] for r in rows) and summary["n_errors"] == 0
    assert all(r["oracle_roles"] == ["captioner"] for r in rows) and summary["oracle_roles"] == ["captioner"]
    assert summary["served_models"]["reasoner"] == ["served-text-model"]
    assert not sent_images(server)
    assert any("In view:" in t for t in prompt_texts(server))  # the semantic captions
    for f in out.rglob("*"):
        if f.is_file():
            assert KEY.encode() not in f.read_bytes(), f


def test_every_view_is_captioned_once_by_a_vision_captioner(server, bench, tmp_path):
    captioner = FakeChatServer(default=lambda body: Reply("A kitchen with a white stove."))
    try:
        roles = json.dumps({"captioner": {"vision": True, "base_url": captioner.url, "model": "vis"}})
        argv = ["eval", "--benchmark", str(bench), "--out", str(tmp_path / "run"), "--quiet", "--limit", "1"]
        argv += [*CHEAP, *text_only(server.url), "--set", "perception.captioner=openai"]
        assert main([*argv, "--set", f"perception.openai.roles={roles}"]) == 0
        row = json.loads((tmp_path / "run" / "results.jsonl").read_text().splitlines()[0])
        assert row["error"] is None and row["oracle_roles"] == []
        captions = [r for r in captioner.requests if isinstance(r.body["messages"][0]["content"], list)]
        # one caption (one image) per sensed view: as many as room classifications, no more
        assert len(captions) == len(sent_images(captioner)) == row["model_calls"]["room_classifier"] > 1
        assert row["model_calls"]["captioner"] == len(captions)
        assert row["served_models"]["captioner"] == ["vis"]
        assert not sent_images(server)
        memory_prompts = [t for t in prompt_texts(server) if "kept for" in t]  # stop and answer
        assert memory_prompts and all("A kitchen with a white stove." in t for t in memory_prompts)
    finally:
        captioner.close()


def test_blind_on_the_same_endpoint_lists_no_oracle_role(server, bench, tmp_path, capsys):
    """The blind control never senses a view: the captioner it never calls is no oracle role."""
    assert resolve(*text_only("http://x/v1")).oracle_roles == ("captioner",)
    assert resolve("--policy", "blind", *text_only("http://x/v1")).oracle_roles == ()
    oracle_blind = resolve("--preset", "blind", "--perception", "semantic").oracle_roles
    assert oracle_blind == ("parser", "reasoner", "judge")
    out = tmp_path / "blind"
    argv = ["eval", "--benchmark", str(bench), "--out", str(out), "--quiet", "--policy", "blind"]
    assert main([*argv, *CHEAP, *text_only(server.url)]) == 0
    assert "ORACLE RUN" not in capsys.readouterr().out
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert all(r["oracle_roles"] == [] and r["error"] is None and r["prediction"] for r in rows)
    assert json.loads((out / "summary.json").read_text())["oracle_roles"] == []
    assert json.loads((out / "config.json").read_text())["oracle_roles"] == []
