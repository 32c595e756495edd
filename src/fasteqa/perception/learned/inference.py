"""Running the learned network: the exported ONNX graph through onnxruntime, no torch.

``LearnedModel(path)`` loads ``model.onnx`` and its card (``model.json`` beside it), checks the
card's sha256, and predicts ``metrics.ViewPrediction``s from observations or labelled views.
``default_model_path()`` is the checkpoint that ships with the package.
"""

from __future__ import annotations

import hashlib
import json
from importlib import resources
from pathlib import Path

import numpy as np

from fasteqa.errors import BackendNotInstalled, ConfigError
from fasteqa.perception.learned.labels import network_input
from fasteqa.perception.learned.metrics import ViewPrediction, decode
from fasteqa.perception.learned.network_outputs import OUTPUTS
from fasteqa.perception.learned.views import LabelledViews


def default_model_path() -> Path:
    """The shipped default model (``perception/learned/data/default.onnx``)."""
    return Path(str(resources.files("fasteqa.perception.learned") / "data" / "default.onnx"))


def resolve_model_path(model: str | Path | None) -> Path:
    """``None`` or ``"default"``: the shipped model; a directory: its ``model.onnx``; else the file."""
    if model is None or str(model) == "default":
        return default_model_path()
    path = Path(model)
    if path.is_dir():
        path = path / "model.onnx"
    if not path.exists():
        raise ConfigError(
            f"learned perception model {str(model)!r} not found (expected an .onnx file "
            "with its .json card beside it, or a training output directory)"
        )
    return path


def read_card(onnx_path: Path) -> dict:
    card_path = onnx_path.with_suffix(".json")
    try:
        card = json.loads(card_path.read_text())
    except FileNotFoundError as e:
        raise ConfigError(f"{onnx_path}: model card {card_path.name} is missing") from e
    except json.JSONDecodeError as e:
        raise ConfigError(f"{card_path}: not valid JSON ({e})") from e
    for key in ("classes", "input", "sha256"):
        if key not in card:
            raise ConfigError(f"{card_path}: model card lacks {key!r}")
    return card


class LearnedModel:
    """One loaded network. ``threads`` fixes onnxruntime's intra-op threads (1 is the safe choice
    on a shared machine; see the README)."""

    def __init__(self, path: str | Path | None = None, card: dict | None = None, threads: int = 1):
        try:
            import onnxruntime as ort
        except ModuleNotFoundError as e:
            raise BackendNotInstalled(
                "onnxruntime (the learned backend runs its network with it)", "learned"
            ) from e
        self.path = resolve_model_path(path)
        self.card = card if card is not None else read_card(self.path)
        data = self.path.read_bytes()
        if hashlib.sha256(data).hexdigest() != self.card["sha256"]:
            raise ConfigError(f"{self.path}: sha256 differs from its model card (a partial copy?)")
        options = ort.SessionOptions()
        options.intra_op_num_threads = int(threads)
        options.inter_op_num_threads = 1
        self._session = ort.InferenceSession(data, options, providers=["CPUExecutionProvider"])
        self.size = tuple(self.card["input"]["size"])
        self.use_depth = len(self.card["input"]["channels"]) == 4
        self.classes = {k: tuple(v) for k, v in self.card["classes"].items()}
        t = self.card.get("thresholds", {})
        self.presence_rule = {
            "presence_threshold": float(t.get("presence", 0.5)),
            "presence_min_pixels": float(t.get("presence_min_pixels", 0.002)),
            "room_from": str(t.get("room_from", "head")),
        }

    def run(self, x: np.ndarray) -> tuple[np.ndarray, ...]:
        """Raw logits for a batch of inputs (B, C, h, w) float32."""
        if not self.use_depth:
            x = x[:, :3]
        outs = self._session.run(list(OUTPUTS), {"view": np.ascontiguousarray(x, dtype=np.float32)})
        return tuple(outs)

    def predict(self, rgb: np.ndarray, depth: np.ndarray) -> ViewPrediction:
        """One camera frame (any size; the agent's 640x480 is box-averaged to the input size)."""
        return decode(self.run(network_input(rgb, depth, self.size)[None]))[0]

    def predict_views(self, views: LabelledViews, batch: int = 32) -> list[ViewPrediction]:
        preds: list[ViewPrediction] = []
        for s in range(0, len(views), batch):
            preds.extend(decode(self.run(views.inputs(slice(s, s + batch)))))
        return preds
