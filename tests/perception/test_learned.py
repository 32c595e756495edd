"""The learned perception backend: training (a tiny recipe, for real), the shipped model, the
metrics on hand-made cases, the fusion of segments into objects, and the backend's contract."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fasteqa.errors import ConfigError
from fasteqa.perception.learned.labels import (
    COLOR_CLASSES,
    OBJECT_CLASSES,
    ROOM_CLASSES,
    SURFACE_CLASSES,
    network_input,
    resize_rgb,
    sample_labels,
)
from fasteqa.perception.learned.metrics import ViewPrediction, evaluate_predictions
from fasteqa.perception.learned.views import LabelledViews
from fasteqa.types import Observation, Pose


def _views(category: np.ndarray, room: np.ndarray, color: np.ndarray, instance: np.ndarray) -> LabelledViews:
    n, h, w = category.shape
    return LabelledViews(
        rgb=np.zeros((n, h, w, 3), np.uint8), depth=np.ones((n, h, w), np.float16),
        category=category.astype(np.uint8), room=room.astype(np.uint8), color=color.astype(np.uint8),
        state=np.zeros((n, h, w), np.uint8), surface=np.zeros((n, h, w), np.uint8),
        instance=instance.astype(np.int32), house=np.zeros(n, np.int64),
    )  # fmt: skip


def _one_hot(labels: np.ndarray, n: int) -> np.ndarray:
    return np.eye(n, dtype=np.float32)[labels].transpose(2, 0, 1)


def _prediction(category, room, color, dominant, present) -> ViewPrediction:
    n_cat, n_room = len(OBJECT_CLASSES) + 1, len(ROOM_CLASSES) + 1
    pres = np.zeros(n_cat - 1, np.float32)
    pres[[c - 1 for c in present]] = 1.0
    dom = np.zeros(n_room - 1, np.float32)
    dom[dominant - 1] = 1.0
    state = np.zeros((3, *category.shape), np.float32)
    state[0] = 1.0
    surface = np.zeros((len(SURFACE_CLASSES) + 1, *category.shape), np.float32)
    surface[0] = 1.0
    return ViewPrediction(
        _one_hot(category, n_cat),
        _one_hot(room, n_room),
        _one_hot(color, len(COLOR_CLASSES) + 1),
        state,
        surface,
        dom,
        pres,
    )


def test_metrics_on_a_hand_computed_case():
    # One 8x8 view (the network's output is half size, 4x4): a bed (label 1) in the left half,
    # red (colour 1), the room a kitchen (room label 5) everywhere.
    cat = np.zeros((1, 8, 8), int)
    cat[0, :, :4] = 1
    inst = np.where(cat > 0, 7, 0)
    color = np.where(cat > 0, 1, 0)
    room = np.full((1, 8, 8), 5)
    views = _views(cat, room, color, inst)
    perfect = _prediction(cat[0, ::2, ::2], room[0, ::2, ::2], color[0, ::2, ::2], 5, [1])
    m = evaluate_predictions(views, [perfect])
    assert m["miou"] == 1.0 and m["room_top1"] == 1.0 and m["presence_f1"] == 1.0
    assert m["color_accuracy"] == 1.0 and m["color_objects"] == 1
    # Predict the bed over three quarters of the view, in blue, in a bedroom, and a sofa too:
    # IoU(bed) = 32/48, IoU(background) = 16/32; room wrong; the sofa's presence head fires but
    # no pixel is predicted as sofa, so only the bed is reported (right).
    wrong_cat = np.zeros((4, 4), int)
    wrong_cat[:, :3] = 1
    wrong = _prediction(wrong_cat, room[0, ::2, ::2], np.full((4, 4), 2), 6, [1, 2])
    m = evaluate_predictions(views, [wrong])
    assert m["iou"][0] == pytest.approx(0.5, abs=1e-4) and m["iou"][1] == pytest.approx(2 / 3, abs=1e-4)
    assert m["miou"] == pytest.approx((0.5 + 2 / 3) / 2)
    assert m["room_top1"] == 0.0 and m["color_accuracy"] == 0.0
    assert m["presence_precision"] == 1.0 and m["presence_recall"] == 1.0
    # Nothing predicted: the bed is missed.
    empty = _prediction(np.zeros((4, 4), int), room[0, ::2, ::2], np.zeros((4, 4), int), 5, [])
    m = evaluate_predictions(views, [empty])
    assert m["presence_recall"] == 0.0 and m["presence_f1"] == 0.0 and m["color_accuracy"] == 0.0


def test_the_agent_frame_and_a_training_view_give_the_same_input():
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 4.0, (480, 640)).astype(np.float32)
    x = network_input(rgb, depth, (160, 120))
    assert x.shape == (4, 120, 160) and x.dtype == np.float32
    np.testing.assert_allclose(x[0, 0, 0], rgb[:4, :4, 0].mean() / 255.0, rtol=1e-5)
    assert x[3, 0, 0] == pytest.approx(depth[2, 2] / 5.0)
    stored = np.round(resize_rgb(rgb, (160, 120)) * 255).astype(np.uint8)
    views = _views(*(np.zeros((1, 120, 160), int) for _ in range(4)))
    views.rgb[0], views.depth[0] = stored, sample_labels(depth, (160, 120))
    np.testing.assert_allclose(views.inputs()[0], x, atol=1 / 255 + 2e-3)


# ----------------------------------------------------------------------------- training


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory):
    pytest.importorskip("torch")
    from fasteqa.perception.learned.recipe import get_recipe
    from fasteqa.runner.perception_views import train_perception

    out = tmp_path_factory.mktemp("tiny")
    lines: list[str] = []
    card = train_perception(get_recipe("tiny"), out, lines.append)
    return out, card, lines


def test_a_tiny_training_run_writes_a_model_and_its_card(tiny_model):
    import hashlib

    out, card, lines = tiny_model
    assert (out / "model.onnx").exists() and (out / "checkpoint.pt").exists()
    saved = json.loads((out / "model.json").read_text())
    assert saved["sha256"] == hashlib.sha256((out / "model.onnx").read_bytes()).hexdigest()
    assert saved["classes"]["category"] == ["background", *OBJECT_CLASSES]
    assert saved["houses"]["train"] == [20000, 20003] and saved["houses"]["validation"] == [21000, 21001]
    assert len(saved["history"]) == 2 and saved["input"]["size"] == [160, 120]
    for key in ("room_top1", "presence_f1", "color_accuracy", "state_accuracy", "miou"):
        assert 0.0 <= saved["validation"][key] <= 1.0
    assert any(line.startswith("epoch 2/2") for line in lines)


def test_training_resumes_from_its_checkpoint_and_is_deterministic(tiny_model, tmp_path):
    from fasteqa.perception.learned.recipe import get_recipe
    from fasteqa.runner.perception_views import train_perception

    out, card, _ = tiny_model
    lines: list[str] = []
    again = train_perception(get_recipe("tiny"), out, lines.append)
    assert any("resuming from epoch 2 of 2" in line for line in lines)
    assert not any(line.startswith("epoch") for line in lines)  # nothing trained again
    assert again["validation"] == card["validation"]
    # A fresh run with the same recipe (views reused) gives the same weights.
    import shutil

    for name in ("train_views.npz", "val_views.npz"):
        shutil.copy(out / name, tmp_path / name)
    fresh = train_perception(get_recipe("tiny"), tmp_path, lambda s: None)
    assert fresh["sha256"] == card["sha256"]


def test_a_checkpoint_of_another_recipe_is_refused(tiny_model, tmp_path):
    import dataclasses
    import shutil

    from fasteqa.perception.learned.recipe import get_recipe
    from fasteqa.runner.perception_views import train_perception

    out, _, _ = tiny_model
    for name in ("train_views.npz", "val_views.npz", "checkpoint.pt"):
        shutil.copy(out / name, tmp_path / name)
    other = dataclasses.replace(get_recipe("tiny"), lr=0.1)
    with pytest.raises(ConfigError, match="another recipe"):
        train_perception(other, tmp_path, lambda s: None)


def test_a_model_whose_file_differs_from_its_card_is_refused(tiny_model, tmp_path):
    import shutil

    from fasteqa.perception.learned.inference import LearnedModel

    out, _, _ = tiny_model
    shutil.copy(out / "model.json", tmp_path / "model.json")
    (tmp_path / "model.onnx").write_bytes((out / "model.onnx").read_bytes()[:-10])
    with pytest.raises(ConfigError, match="sha256"):
        LearnedModel(tmp_path)
    with pytest.raises(ConfigError, match="not found"):
        LearnedModel(tmp_path / "missing.onnx")


# ----------------------------------------------------------------------------- fusion


class _FakeModel:
    """Predicts a 'bed' over the lower middle of every view, in a bedroom, red."""

    size = (16, 12)
    classes = {
        "category": ("background", *OBJECT_CLASSES), "room": ("none", *ROOM_CLASSES),
        "color": ("none", *COLOR_CLASSES), "state": ("none", "on", "off"),
        "surface": ("none", *SURFACE_CLASSES),
    }  # fmt: skip

    def predict(self, rgb, depth):
        h, w = 6, 8
        cat = np.zeros((h, w), int)
        cat[3:, 2:6] = OBJECT_CLASSES.index("bed") + 1
        room = np.full((h, w), ROOM_CLASSES.index("bedroom") + 1)
        color = np.where(cat > 0, COLOR_CLASSES.index("red") + 1, 0)
        return _prediction(
            cat, room, color, ROOM_CLASSES.index("bedroom") + 1, [OBJECT_CLASSES.index("bed") + 1]
        )


def _obs(x: float, y: float, yaw: float) -> Observation:
    from fasteqa.config import CameraConfig
    from fasteqa.sim.procedural.simulator import camera_pose

    camera = CameraConfig(width=16, height=12, hfov_deg=90.0, tilt_deg=-30.0)
    return Observation(
        rgb=np.zeros((12, 16, 3), np.uint8), depth=np.full((12, 16), 2.0, np.float32),
        T_world_camera=camera_pose(Pose(x, y, yaw), camera), K=camera.intrinsics.K, pose=Pose(x, y, yaw),
    )  # fmt: skip


def test_segments_of_one_object_seen_twice_fuse_and_a_far_one_does_not():
    from fasteqa.perception.learned.backend import LearnedConfig
    from fasteqa.perception.learned.scene import PerceivedScene
    from fasteqa.perception.lexical.parser import LexicalParser

    scene = PerceivedScene(_FakeModel(), LexicalParser(), LearnedConfig(), "test:0")
    a = scene.facts(_obs(0.0, 0.0, 0.0))
    assert a.objects == {}  # seen once: not counted yet (min_object_views 2)
    b = scene.facts(_obs(0.1, 0.0, 0.0))  # 10 cm further: the same bed, now confirmed
    assert len(scene.objects) == 1 and set(a.objects) == set(b.objects) == {1}
    bed = scene.objects[next(iter(a.objects))]
    assert bed.category == "bed" and bed.color == "red" and bed.state is None
    assert scene.rooms[bed.room_id].type == "bedroom"
    assert 1.0 < bed.position[0] < 3.0  # in front of the camera, along +x
    behind = scene.facts(_obs(0.0, 0.0, math.pi))  # turned around: a bed 3 m behind, another one
    assert len(scene.objects) == 2 and behind.objects == {}
    assert scene.facts(_obs(0.0, 0.0, 0.0)) is a  # a view seen before is not perceived again


def test_the_label_spaces_are_the_procedural_catalogue_and_palettes():
    from fasteqa.perception.learned.labels import FLOOR_COLOR_CLASSES, WALL_COLOR_CLASSES
    from fasteqa.sim.procedural import palette
    from fasteqa.sim.procedural.scene import OBJECT_CATEGORIES

    assert OBJECT_CLASSES == OBJECT_CATEGORIES
    assert WALL_COLOR_CLASSES == palette.WALL_COLORS and FLOOR_COLOR_CLASSES == palette.FLOOR_COLORS
    assert set(COLOR_CLASSES) == set(palette.OBJECT_COLORS)


def test_rendered_labels_follow_the_scene_tables():
    from fasteqa.runner.perception_views import render_house
    from fasteqa.sim.procedural import ProceduralSimulator

    views = render_house(5, 3, (160, 120))
    meta = ProceduralSimulator(5).metadata
    objects = {o.id: o for o in meta.objects}
    for i in range(len(views)):
        for oid in np.unique(views.instance[i]).tolist():
            if oid == 0:
                continue
            mask = views.instance[i] == oid
            assert set(np.unique(views.category[i][mask])) == {
                OBJECT_CLASSES.index(objects[oid].category) + 1
            }
    assert (views.surface > 0).mean() > 0.2  # walls and floors fill much of every view
    assert (views.room > 0).mean() > 0.5


def test_the_box_average_equals_a_float_mean():
    rng = np.random.default_rng(3)
    size = (160, 120)
    for shape in ((480, 640, 3), (240, 320, 3), (120, 160, 3)):
        rgb = rng.integers(0, 256, shape, dtype=np.uint8)
        fy, fx = shape[0] // size[1], shape[1] // size[0]
        mean = rgb.reshape(size[1], fy, size[0], fx, 3).mean(axis=(1, 3), dtype=np.float32) / np.float32(255)
        assert np.array_equal(resize_rgb(rgb, size), mean)


def test_learned_settings_refuse_bad_counts():
    from fasteqa.perception.learned.backend import LearnedConfig

    for bad in ({"threads": 0}, {"threads": True}, {"min_object_views": 0}, {"min_object_views": 1.5}):
        with pytest.raises(ConfigError, match="must be an int >= 1"):
            LearnedConfig(**bad)


def test_training_renders_the_houses_of_generator_version_1():
    # The shipped model was trained on houses of generator version 1: retraining renders those
    # whatever the default generator, and the model card's recipe is written as before.
    from fasteqa.perception.learned.recipe import RECIPES
    from fasteqa.runner.perception_views import render_house

    assert {r.house_generator for r in RECIPES.values()} == {1}
    assert "house_generator" not in RECIPES["default"].to_json()
    seed = 8  # a house that version 2 furnishes differently
    default, v1, v2 = (
        render_house(seed, 2, (80, 60), **kw)
        for kw in ({}, {"generator_version": 1}, {"generator_version": 2})
    )
    assert np.array_equal(default.rgb, v1.rgb) and np.array_equal(default.instance, v1.instance)
    assert not np.array_equal(default.instance, v2.instance)
