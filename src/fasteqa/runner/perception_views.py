"""Labelled training and evaluation views for the learned perception network, rendered from
procedural houses: the agent's camera at random navigable poses and headings, furnished tier.

This is the one place where the simulator's label images become the network's labels, so it lives
with the runner (which may join simulator and perception); the network never sees the simulator.
Houses are rendered in worker processes (each creates its own EGL context), one house a task;
the same seeds give the same views. The houses are those of house generator version 1 unless
asked otherwise: the shipped model was trained and measured on them.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import ExitStack

import numpy as np

from fasteqa.config import CameraConfig
from fasteqa.errors import SceneError
from fasteqa.perception.learned.labels import (
    COLOR_CLASSES,
    FLOOR_COLOR_CLASSES,
    OBJECT_CLASSES,
    ROOM_CLASSES,
    STATE_CLASSES,
    WALL_COLOR_CLASSES,
    resize_rgb,
    sample_labels,
)
from fasteqa.perception.learned.views import LabelledViews
from fasteqa.types import Pose, SceneMetadata


def label_tables(metadata: SceneMetadata) -> dict[str, np.ndarray]:
    """Look-up tables from the simulator's ids to the network's labels: ``category``, ``color``
    and ``state`` indexed by object id; ``room``, ``wall`` and ``floor`` (the surface label of a
    wall or floor pixel in that room) indexed by room id + 1 (room -1 = outside)."""
    n_obj = max((o.id for o in metadata.objects), default=0) + 1
    n_room = max((r.id for r in metadata.rooms), default=-1) + 2
    cat = np.zeros(n_obj, np.uint8)
    col = np.zeros(n_obj, np.uint8)
    state = np.zeros(n_obj, np.uint8)
    for o in metadata.objects:
        if o.category in OBJECT_CLASSES:
            cat[o.id] = OBJECT_CLASSES.index(o.category) + 1
        if o.color in COLOR_CLASSES:
            col[o.id] = COLOR_CLASSES.index(o.color) + 1
        if o.state in STATE_CLASSES:
            state[o.id] = STATE_CLASSES.index(o.state) + 1
    room = np.zeros(n_room, np.uint8)
    wall = np.zeros(n_room, np.uint8)
    floor = np.zeros(n_room, np.uint8)
    for r in metadata.rooms:
        if r.type in ROOM_CLASSES:
            room[r.id + 1] = ROOM_CLASSES.index(r.type) + 1
        if r.wall_color in WALL_COLOR_CLASSES:
            wall[r.id + 1] = WALL_COLOR_CLASSES.index(r.wall_color) + 1
        if r.floor_color in FLOOR_COLOR_CLASSES:
            floor[r.id + 1] = len(WALL_COLOR_CLASSES) + FLOOR_COLOR_CLASSES.index(r.floor_color) + 1
    return {"category": cat, "color": col, "state": state, "room": room, "wall": wall, "floor": floor}


def render_house(
    seed: int,
    n_views: int,
    size: tuple[int, int],
    view_seed: int = 0,
    camera: CameraConfig | None = None,
    generator_version: int = 1,
) -> LabelledViews | None:
    """``n_views`` labelled views of house ``seed`` (None when the seed makes no valid house)."""
    from fasteqa.sim.procedural import HouseConfig, ProceduralSimulator

    try:
        sim = ProceduralSimulator(
            seed,
            assets="furnished",
            camera=camera or CameraConfig(),
            house=HouseConfig(generator_version=generator_version),
        )
    except SceneError:
        return None
    w, h = size
    out = {
        "rgb": np.zeros((n_views, h, w, 3), np.uint8),
        "depth": np.zeros((n_views, h, w), np.float16),
        **{k: np.zeros((n_views, h, w), np.uint8) for k in ("category", "room", "color", "state", "surface")},
        "instance": np.zeros((n_views, h, w), np.int32),
    }
    with sim:
        tables = label_tables(sim.metadata)
        categories = tuple(sim.metadata.categories)
        wall_id, floor_id = categories.index("wall"), categories.index("floor")
        rng = np.random.default_rng([int(view_seed), int(seed), 0x5EE])
        for i in range(n_views):
            x, y = sim.sample_navigable_point(rng)
            obs = sim.reset(Pose(float(x), float(y), float(rng.uniform(-np.pi, np.pi))))
            inst = sample_labels(obs.instance, size)
            inst = np.where((inst > 0) & (inst < len(tables["category"])), inst, 0)
            out["rgb"][i] = np.round(resize_rgb(obs.rgb, size) * 255.0).astype(np.uint8)
            out["depth"][i] = sample_labels(obs.depth, size)
            out["instance"][i] = inst
            for key in ("category", "color", "state"):
                out[key][i] = tables[key][inst]
            room = sample_labels(obs.room, size) + 1
            out["room"][i] = tables["room"][room]
            semantic = sample_labels(obs.semantic, size)
            out["surface"][i] = np.where(
                semantic == wall_id,
                tables["wall"][room],
                np.where(semantic == floor_id, tables["floor"][room], 0),
            )
    return LabelledViews(**out, house=np.full(n_views, seed, np.int64))


def render_views(
    seeds: Sequence[int],
    views_per_house: int,
    size: tuple[int, int],
    view_seed: int = 0,
    workers: int = 1,
    on_house: Callable[[int, int], None] | None = None,
    generator_version: int = 1,
) -> LabelledViews:
    """Render every house of ``seeds`` (skipping seeds that make no valid house) and concatenate,
    in seed order whatever the number of workers. ``on_house(seed, n_views)`` after each house."""
    n = len(seeds)
    args = ([views_per_house] * n, [size] * n, [view_seed] * n, [None] * n, [generator_version] * n)
    found: list[LabelledViews] = []
    with ExitStack() as stack:
        if workers <= 1:
            houses = map(render_house, seeds, *args)
        else:
            pool = stack.enter_context(ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")))
            houses = pool.map(render_house, seeds, *args)  # in seed order, as they finish
        for s, views in zip(seeds, houses, strict=True):
            if views is not None:
                found.append(views)
            if on_house:
                on_house(s, 0 if views is None else len(views))
    if not found:
        raise SceneError(f"none of the {len(seeds)} house seeds makes a valid house")
    return LabelledViews.concatenate(found)


def cached_views(
    path,
    seeds: Sequence[int],
    views_per_house: int,
    size: tuple[int, int],
    view_seed: int,
    workers: int,
    log: Callable[[str], None],
    generator_version: int = 1,
) -> LabelledViews:
    """The views of ``seeds``, rendered once and kept at ``path`` with a ``.json`` note of what
    was asked for (a resumed training run and a second evaluation reuse them; other houses,
    sizes, view counts or generator versions render again)."""
    import json
    from pathlib import Path

    path = Path(path)
    note = path.with_suffix(".json")
    asked = {"seeds": [int(s) for s in seeds], "views_per_house": int(views_per_house),
             "size": list(size), "view_seed": int(view_seed)}  # fmt: skip
    if generator_version != 1:  # notes written before versions existed are of version 1
        asked["generator"] = int(generator_version)
    if path.exists() and note.exists() and json.loads(note.read_text()) == asked:
        views = LabelledViews.load(path)
        log(f"using {len(views)} rendered views from {path}")
        return views
    done = [0]

    def on_house(seed: int, n: int) -> None:
        done[0] += 1
        log(f"rendered house {seed} ({done[0]}/{len(seeds)}){'' if n else ': no valid house, skipped'}")

    views = render_views(seeds, views_per_house, size, view_seed, workers, on_house, generator_version)
    views.save(path)
    note.write_text(json.dumps(asked) + "\n")
    return views


def train_perception(
    recipe, out_dir, log: Callable[[str], None], status: Callable[[str], None] | None = None
):
    """Render the recipe's training and validation houses (cached in ``out_dir``) and train."""
    from pathlib import Path

    from fasteqa.perception.learned.train import train

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    train_seeds = list(range(recipe.train_seed, recipe.train_seed + recipe.train_houses))
    val_seeds = list(range(recipe.val_seed, recipe.val_seed + recipe.val_houses))
    tv = cached_views(out / "train_views.npz", train_seeds, recipe.views_per_house, recipe.input_size,
                      recipe.view_seed, recipe.render_workers, log, recipe.house_generator)  # fmt: skip
    vv = cached_views(out / "val_views.npz", val_seeds, recipe.views_per_house, recipe.input_size,
                      recipe.view_seed, recipe.render_workers, log, recipe.house_generator)  # fmt: skip
    log(f"training on {len(tv)} views of {len(set(tv.house.tolist()))} houses, "
        f"validating on {len(vv)} views of {len(set(vv.house.tolist()))} houses")  # fmt: skip
    return train(recipe, tv, vv, out, log=log, status=status)


def evaluate_perception(
    model_path,
    seeds: Sequence[int],
    views_per_house: int,
    view_seed: int,
    workers: int,
    log: Callable[[str], None],
    sheet=None,
    threads: int = 1,
    generator_version: int = 1,
) -> dict:
    """Metrics of a learned model on the views of held-out houses ``seeds`` of house generator
    ``generator_version`` (see ``perception.learned.metrics``), plus ``ms_per_view``: the median
    time of one view through the network (batch 1, ``threads`` threads), preprocessing from the
    agent's frame size excluded."""
    import time

    from fasteqa.perception.learned.inference import LearnedModel
    from fasteqa.perception.learned.metrics import evaluate_predictions
    from fasteqa.perception.learned.sheet import write_contact_sheet

    model = LearnedModel(model_path, threads=threads)
    views = render_views(seeds, views_per_house, model.size, view_seed, workers,
                         lambda s, n: log(f"rendered house {s}"), generator_version)  # fmt: skip
    predictions = model.predict_views(views)
    times = []
    x = views.inputs(slice(0, 64))
    for i in range(len(x)):
        t0 = time.perf_counter()
        model.run(x[i : i + 1])
        times.append(1000.0 * (time.perf_counter() - t0))
    metrics = evaluate_predictions(views, predictions, **model.presence_rule)
    metrics.update(
        ms_per_view=float(np.median(times)), threads=threads, model=str(model.path),
        houses=len(set(views.house.tolist())), house_seeds=[int(min(seeds)), int(max(seeds))],
        classes=model.classes["category"],
    )  # fmt: skip
    if sheet is not None:
        write_contact_sheet(sheet, views, predictions, model.classes)
        metrics["contact_sheet"] = str(sheet)
    return metrics
