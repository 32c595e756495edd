"""Records an episode while it runs (an ``EpisodeObserver``) and writes its folder afterwards.

This is the episode half of the run-directory format: what is recorded and how it is stored.
Drawing the episode report from the folder is the caller's choice (``finish(row, draw=...)``;
``fasteqa.report.episode_page.draw_episode`` is the one the command line uses).

``on_step`` is on the agent's hot path, so it only keeps cheap things: a small JPEG of the view,
the 2D map layers packed to bits (``np.packbits``), the doorway and frontier markers and the step
record. Everything is written, and every picture drawn, in ``finish`` after the episode:

    episodes/<slug>-<hash>/t<trial>/   (``fasteqa.rundir.layout.episode_dir_name``)
      episode.json      the step log, memory, answer, scene excerpt and the results row
      maps.npz          per step packed map layers: ``<layer>_<step>`` uint8 bits (see ``unpack``)
      views/step_NNNN.jpg, memory/t<T>_sNNNN.jpg, topdown/step_NNNN.png
      episode.html, topdown/, animation.gif   the report, when ``finish`` is given a drawer

The folder is built under a temporary name and renamed at the end, so a run killed mid-write never
leaves a half-written episode behind the rerun's.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import os
import shutil
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from fasteqa.records import EpisodeResult, StepRecord
from fasteqa.registry import load_target
from fasteqa.rundir.files import json_default
from fasteqa.rundir.layout import EPISODE_JSON, MAPS_NPZ
from fasteqa.scrub import scrub
from fasteqa.types import Observation, Question, SceneMetadata

EpisodeDrawer = Callable[[Path], object]
"""Draws an episode's report into its folder (called with the folder, before it is renamed)."""

# Attribute names tried, in order, on the mapping package's objects (duck typing keeps the recorder
# independent of their exact layout).
_XY_NAMES = ("center_xy", "xy", "center", "centroid", "position", "point", "goal_xy", "goal")
_SCORE_NAMES = ("score", "priority", "value")
_SIZE_NAMES = ("size", "n_cells", "cluster_size", "count")
_ORIGIN_NAMES = ("origin_xy", "origin")
_CELL_NAMES = ("voxel_size_m", "cell_m", "resolution_m", "voxel_m", "voxel")


def _jpeg(rgb: np.ndarray, width: int, quality: int = 80) -> bytes:
    img = Image.fromarray(np.ascontiguousarray(rgb[..., :3]).astype(np.uint8, copy=False))
    if img.width > width:
        img = img.resize((width, max(1, round(img.height * width / img.width))), Image.BILINEAR)
    buf = io.BytesIO()
    img.save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


def _first_attr(obj: Any, names: Sequence[str]) -> Any:
    for n in names:
        if isinstance(obj, Mapping) and n in obj:
            return obj[n]
        if hasattr(obj, n):
            return getattr(obj, n)
    return None


def marker_dict(obj: Any) -> dict[str, Any] | None:
    """{x, y, score, size} of a doorway cluster or frontier (None when it has no position)."""
    xy = _first_attr(obj, _XY_NAMES)
    if xy is None:
        return None
    try:
        x, y = float(xy[0]), float(xy[1])
    except (TypeError, IndexError, ValueError):
        return None
    score, size = _first_attr(obj, _SCORE_NAMES), _first_attr(obj, _SIZE_NAMES)
    return {
        "x": round(x, 3),
        "y": round(y, 3),
        "score": None if score is None else round(float(score), 4),
        "size": None if size is None else float(size),
    }


def map_layers(maps: Any) -> tuple[dict[str, np.ndarray], tuple[float, float] | None, float | None]:
    """The (X, Y) boolean layers of a 2D map object, its origin (metres) and cell size (metres)."""
    if maps is None:
        return {}, None, None
    if dataclasses.is_dataclass(maps):
        items = {f.name: getattr(maps, f.name) for f in dataclasses.fields(maps)}
    elif isinstance(maps, Mapping):
        items = dict(maps)
    else:
        items = {k: v for k, v in vars(maps).items() if not k.startswith("_")}
    layers = {k: v for k, v in items.items() if isinstance(v, np.ndarray) and v.ndim == 2 and v.dtype == bool}
    origin = _first_attr(maps, _ORIGIN_NAMES)
    cell = _first_attr(maps, _CELL_NAMES)
    origin_xy = None if origin is None else (float(origin[0]), float(origin[1]))
    return layers, origin_xy, None if cell is None else float(cell)


def unpack(npz: Mapping[str, np.ndarray], layer: str, step: int, shape: Sequence[int]) -> np.ndarray:
    """The (X, Y) bool array of ``layer`` at ``step`` from maps.npz."""
    bits = npz[f"{layer}_{step:04d}"]
    n = int(shape[0]) * int(shape[1])
    return np.unpackbits(bits, count=n).astype(bool).reshape(int(shape[0]), int(shape[1]))


def scene_excerpt(metadata: SceneMetadata | None, question: Question | None) -> dict[str, Any]:
    """Rooms, bounds and the question's evidence objects, as JSON for the report."""
    if metadata is None:
        return {}
    evidence = []
    for oid in question.evidence if question is not None else ():
        try:
            o = metadata.object(oid)
        except KeyError:
            continue
        evidence.append(
            {
                "id": o.id,
                "category": o.category,
                "x": o.position[0],
                "y": o.position[1],
                "color": o.color,
                "state": o.state,
            }
        )
    b = np.asarray(metadata.bounds, dtype=float)
    return {
        "scene_id": metadata.scene_id,
        "bounds": b.tolist(),
        "rooms": [
            {"id": r.id, "name": r.name, "type": r.type, "polygon": [list(p) for p in r.polygon]}
            for r in metadata.rooms
        ],
        "evidence": evidence,
    }


class EpisodeRecorder:
    """An ``EpisodeObserver`` that writes the episode folder in ``finish(row)``."""

    def __init__(
        self,
        episode_dir: Path,
        metadata: SceneMetadata | None = None,
        question: Question | None = None,
        view_width_px: int = 256,
    ):
        self.episode_dir = Path(episode_dir)
        self.scene = scene_excerpt(metadata, question)
        self.question = question
        self.view_width_px = view_width_px
        self.steps: list[dict[str, Any]] = []
        self.views: list[bytes] = []
        self.maps: dict[str, np.ndarray] = {}
        self.memory: list[dict[str, Any]] = []
        self.memory_jpegs: dict[str, bytes] = {}
        self.result: dict[str, Any] = {}

    # ------------------------------------------------------------------ hot path
    def on_step(
        self,
        record: StepRecord,
        obs: Observation,
        maps: Any,
        doorways: Sequence[Any],
        frontiers: Sequence[Any],
    ) -> None:
        i = len(self.steps)
        self.views.append(_jpeg(obs.rgb, self.view_width_px))
        layers, origin, cell = map_layers(maps)
        map_info = None
        if layers:
            shape = next(iter(layers.values())).shape
            for name, arr in layers.items():
                if arr.shape == shape:
                    self.maps[f"{name}_{i:04d}"] = np.packbits(arr, axis=None)
            map_info = {
                "shape": list(shape),
                "layers": sorted(k for k, a in layers.items() if a.shape == shape),
                "origin": list(origin) if origin else [0.0, 0.0],
                "cell_m": cell or 0.1,
            }
        self.steps.append(
            {
                **_record_dict(record),
                "view": f"views/step_{i:04d}.jpg",
                "view_pose": [round(obs.pose.x, 3), round(obs.pose.y, 3), round(obs.pose.yaw_rad, 4)],
                "hfov_deg": round(math.degrees(obs.hfov_rad), 2),
                "map": map_info,
                "doorways": [m for m in (marker_dict(d) for d in doorways) if m],
                "frontiers": [m for m in (marker_dict(f) for f in frontiers) if m],
            }
        )

    def on_end(self, result: EpisodeResult) -> None:
        for item in result.memory:
            name = f"memory/t{item.target_index}_s{item.step:04d}.jpg"
            self.memory_jpegs[name] = _jpeg(item.observation.rgb, self.view_width_px)
            self.memory.append(
                {
                    "target_index": item.target_index,
                    "step": item.step,
                    "image": name,
                    "score": round(item.score, 4),
                    "clip_score": round(item.clip_score, 4),
                    "vqa_score": round(item.vqa_score, 4),
                }
            )
        self.result = {
            "answer": result.answer.answer,
            "reasoning": result.answer.reasoning,
            "raw": result.answer.raw,
            "targets": [t.text for t in result.parsed.targets],
            "rooms": list(result.parsed.rooms),
            "question_type": result.parsed.question_type,
            "parser": result.parsed.source,
            "stopped": result.stopped,
            "stop_reason": result.stop_reason,
            "max_steps": result.max_steps,
        }

    # ------------------------------------------------------------------ after the episode
    def finish(self, row: Mapping[str, Any] | None = None, draw: EpisodeDrawer | str | None = None) -> Path:
        """Write the episode folder (atomically replacing an older one); return its path.

        ``draw``: an ``EpisodeDrawer`` or its ``"module:function"`` name, called on the complete
        folder before it takes its final name (None: the folder holds the recorded data only).
        """
        final = self.episode_dir
        tmp = final.with_name(f".{final.name}.tmp-{os.getpid()}")
        if tmp.exists():
            shutil.rmtree(tmp)
        (tmp / "views").mkdir(parents=True)
        (tmp / "memory").mkdir()
        for i, data in enumerate(self.views):
            (tmp / f"views/step_{i:04d}.jpg").write_bytes(data)
        for name, data in self.memory_jpegs.items():
            (tmp / name).write_bytes(data)
        if self.maps:
            np.savez_compressed(tmp / MAPS_NPZ, **self.maps)
        q = self.question
        doc = {
            "question": None
            if q is None
            else {
                "question_id": q.question_id,
                "question": q.question,
                "choices": list(q.choices or []),
                "answer": q.answer,
                "category": q.category,
                "scene_id": q.scene_id,
                "evidence": list(q.evidence),
            },
            "scene": self.scene,
            "steps": self.steps,
            "memory": self.memory,
            "result": self.result,
            "row": dict(row) if row is not None else None,
        }
        (tmp / EPISODE_JSON).write_text(
            scrub(json.dumps(doc, indent=1, default=json_default)), encoding="utf-8"
        )
        if draw is not None:
            drawer = load_target(draw) if isinstance(draw, str) else draw
            drawer(tmp)
        if final.exists():
            shutil.rmtree(final)
        final.parent.mkdir(parents=True, exist_ok=True)
        os.replace(tmp, final)
        return final


def _record_dict(record: StepRecord) -> dict[str, Any]:
    return {
        "step": record.step,
        "pose": [round(record.pose.x, 3), round(record.pose.y, 3), round(record.pose.yaw_rad, 4)],
        "action": record.action,
        "step_type": record.step_type,
        "rooms_seen": list(record.rooms_seen),
        "target_scores": list(record.target_scores),
        "vqa_score": record.vqa_score,
        "memory": [list(m) for m in record.memory],
        "timings_s": dict(record.timings_s),
        "model_calls": dict(record.model_calls),
        "model_images": dict(record.model_images),
        "visible_objects": list(record.visible_objects),
        "goal": list(record.goal) if record.goal is not None else None,
        "note": record.note,
        "counted": record.counts_toward_budget,
    }
