"""The openai chooser against a local chat-completions server (no network)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

openai = pytest.importorskip("openai")

from fake_openai_server import FakeChatServer, Reply  # noqa: E402

from fasteqa.errors import ModelResponseError  # noqa: E402
from fasteqa.perception.base import ChoiceOption, Chooser, Perception  # noqa: E402
from fasteqa.perception.check import check_perception  # noqa: E402
from fasteqa.perception.config import PerceptionConfig  # noqa: E402
from fasteqa.perception.factory import build_perception  # noqa: E402
from fasteqa.perception.openai.backend import OpenAIBackend, OpenAIConfig  # noqa: E402
from fasteqa.perception.openai.chooser import OpenAIChooser  # noqa: E402
from fasteqa.types import Observation, Pose  # noqa: E402

KEY_ENV = "FASTEQA_TEST_OPENAI_KEY"


@pytest.fixture
def server():
    s = FakeChatServer()
    yield s
    s.close()


@pytest.fixture(autouse=True)
def api_key(monkeypatch):
    monkeypatch.setenv(KEY_ENV, "sk-test-chooser")


def chooser(server, **kw) -> OpenAIChooser:
    cfg = dict(model="fake-vlm", base_url=server.url, api_key_env=KEY_ENV, timeout_s=2.0, max_retries=0)
    cfg.update(kw)
    return OpenAIBackend(OpenAIConfig(**cfg)).for_role("chooser")


def obs(seed: int, caption: str | None = None) -> Observation:
    rgb = np.random.default_rng(seed).integers(0, 255, (24, 32, 3), dtype=np.uint8)
    return Observation(
        rgb=rgb, depth=np.ones((24, 32), np.float32), T_world_camera=np.eye(4), K=np.eye(3),
        pose=Pose(0, 0), caption=caption,
    )  # fmt: skip


def images(recorded) -> list[str]:
    content = recorded.body["messages"][-1]["content"]
    return (
        [p["image_url"]["url"] for p in content if p["type"] == "image_url"]
        if isinstance(content, list)
        else []
    )


def prompt_text(recorded) -> str:
    content = recorded.body["messages"][-1]["content"]
    return content if isinstance(content, str) else content[0]["text"]


SNAPSHOTS = [ChoiceOption("A", "Snapshot 0", view=obs(1)), ChoiceOption("B", "Snapshot 1", view=obs(2))]


def test_vision_choice_sends_the_images_a_label_enum_and_reads_probabilities(server):
    server.push(Reply(json.dumps({"label": "B"}), top_logprobs={"B": 0.7, "A": 0.2, "C": 0.1}))
    c = chooser(server)
    got = c.choose("Where is the sofa?", [*SNAPSHOTS, ChoiceOption("C", "Frontier 0", view=obs(3))], [obs(0)])
    assert got.index == 1 and got.ranking == (1, 0, 2)
    assert got.probabilities == pytest.approx((0.2, 0.7, 0.1))
    body = server.requests[0].body
    schema = body["response_format"]["json_schema"]["schema"]
    assert schema["properties"]["label"]["enum"] == ["A", "B", "C"] and schema["required"] == ["label"]
    assert body["logprobs"] is True
    assert len(images(server.requests[0])) == 4  # the shared view, then the three option views
    text = prompt_text(server.requests[0])
    assert "Where is the sofa?" in text and "B. Snapshot 1; shown in image 3" in text
    assert c.usage.snapshot()["chooser"]["calls"] == 1


def test_answer_asked_for_and_no_logprobs(server):
    server.push(Reply(json.dumps({"label": "A", "answer": "It is red."}), send_logprobs=False))
    got = chooser(server).choose("What color is the sofa?", SNAPSHOTS, want_answer=True)
    assert got.index == 0 and got.answer == "It is red."
    assert got.probabilities == () and got.ranking == (0,)
    schema = server.requests[0].body["response_format"]["json_schema"]["schema"]
    assert schema["required"] == ["label", "answer"]


def test_points_on_the_shared_view_and_a_text_reply(server):
    server.reject_response_format = True  # the server takes no response_format: plain text
    server.push(Reply("I would go to point C."), Reply("Option B, clearly."))
    c = chooser(server)
    points = [ChoiceOption(ch, pixel=(5 + 10 * k, 20)) for k, ch in enumerate("ABC")]
    assert c.choose("Which point leads to the kitchen?", points, [obs(0)]).index == 2
    assert "the point labelled A in image 1" in prompt_text(server.requests[-1])
    assert c.choose("Which point leads to the kitchen?", points, [obs(0)]).index == 1


def test_unreadable_and_refused_replies(server):
    server.push(Reply("The pictures are too dark."), Reply("I'm sorry, but I can't help with that."))
    c = chooser(server)
    got = c.choose("Where is the sofa?", SNAPSHOTS)
    assert got.index is None and got.answer == "The pictures are too dark."
    assert c.usage.fallbacks["chooser"]["unread_choice"] == 1
    with pytest.raises(ModelResponseError, match="chooser"):
        c.choose("Where is the sofa?", SNAPSHOTS)


def test_a_text_only_endpoint_reads_captions_and_sends_no_image(server):
    server.push(Reply(json.dumps({"label": "A"})))
    c = chooser(server, vision=False)
    options = [ChoiceOption("A", view=obs(1, "a red sofa")), ChoiceOption("B", view=obs(2, "a bathtub"))]
    assert c.choose("Where is the sofa?", options, [obs(0, "a hallway")]).index == 0
    text = prompt_text(server.requests[0])
    assert images(server.requests[0]) == []
    assert "Image 1 is the robot's current view" in text and "a hallway" in text
    assert "Image 2 is the view of option A: a red sofa" in text


def test_the_factory_gives_the_reasoners_endpoint_a_chooser_counted_once(server):
    cfg = PerceptionConfig(
        reasoner="openai", openai={"base_url": server.url, "model": "fake-vlm", "api_key_env": KEY_ENV}
    )
    p = build_perception(cfg)
    assert isinstance(p, Perception) and isinstance(p.chooser, Chooser) and p.chooser.backend is p.reasoner
    server.push(Reply(json.dumps({"label": "A"})))
    p.chooser.choose("Where is the sofa?", SNAPSHOTS)
    assert p.usage()["chooser"]["calls"] == 1  # the chooser shares the backend's counter
    assert cfg.oracle_roles_for(("chooser",)) == cfg.oracle_roles  # a model serves it


def test_the_chooser_conforms(server):
    server.default = lambda body: Reply(
        json.dumps({"label": "A", "answer": "x"}), top_logprobs={"A": 0.9, "B": 0.1}
    )
    backend = OpenAIBackend(OpenAIConfig(model="fake-vlm", base_url=server.url, api_key_env=KEY_ENV))
    assert check_perception(backend, ["chooser"]) == ("chooser",)


def test_label_probabilities_are_read_at_the_label_token_of_a_json_reply():
    from fasteqa.perception.shared.choices import label_probabilities, make_choice, read_label

    # {"label": "B"} as a tokenizer splits it: the label is the fifth token.
    tokens = (
        (('{"', -0.01),),
        (("label", -0.01),),
        (('":', -0.01),),
        ((' "', -0.01),),
        (("B", math.log(0.6)), ("A", math.log(0.3)), ("C", math.log(0.05)), ("b", math.log(0.05))),
    )
    probs = label_probabilities(tokens, ["A", "B", "C"])
    assert probs == pytest.approx((0.3 / 0.95, 0.6 / 0.95, 0.05 / 0.95))
    assert label_probabilities(None, ["A", "B"]) is None and label_probabilities(tokens[:4], ["A"]) is None
    assert read_label({"label": "Option C"}, "", ["A", "B", "C"]) == "C"
    assert read_label(None, "I pick (B), then A.", ["A", "B", "C"]) == "B"
    assert read_label(None, "Neither.", ["A", "B"]) is None
    # A reply that names no label but has probabilities: the most probable option.
    assert make_choice(["A", "B", "C"], None, probs).index == 1
    assert make_choice(["A", "B", "C"], "C", probs).ranking == (2, 1, 0)


def test_option_labels_must_be_distinct():
    from fasteqa.errors import ConfigError
    from fasteqa.perception.shared.choices import labels_of

    assert labels_of([ChoiceOption("A"), ChoiceOption("B")]) == ["A", "B"]
    with pytest.raises(ConfigError, match="option labels must be distinct"):
        labels_of([ChoiceOption("A"), ChoiceOption("A")])
