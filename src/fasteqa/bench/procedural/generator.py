"""The procedural benchmark generator (``fasteqa bench generate``, docs/formats.md §3).

For every house seed it builds the house (``ProceduralSimulator(seed, assets="primitive")``; only
metadata and navigation are used, nothing is rendered), proposes candidate questions of every
category (``fasteqa.bench.procedural.templates``) and picks ``per_house`` of them:

- categories are balanced over the whole benchmark (the least-asked category with candidates left
  goes next), and within a category the least-used answer goes first (as many "none of them"
  as any one lamp, colours and counts spread), so answer priors do not help a blind agent;
- ``open_fraction`` of all questions (15 %) are asked open, taken from the templates that have an
  open form (location, "is the TV on or off", "what is next to", count, colour): ``choices``
  null, ``answer`` the text;
- every multiple-choice question has four real options, exactly one true (no filler options);
- multiple-choice answer letters are assigned to the least-used letter (in the question's
  category, then overall) that its layout allows (numeric choices are consecutive and
  ascending), so every letter gets ~25 % overall and within each category;
- the initial pose is a navigable point outside the evidence rooms, at least ``min_start_m``
  (4 m) of ground-truth path away when one of ``n_start_samples`` samples is, else the farthest;
- ``gt_path_length_m`` follows ``fasteqa.bench.procedural.gt_paths``;
- ``generator`` is the house generator version (``HouseConfig.generator_version``, the newest by
  default); version 1 writes no key, so a file made before versions were recorded regenerates
  byte for byte.

The output is deterministic given (seeds, per_house, rng_seed, open_fraction, generator_version).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections import Counter, defaultdict
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from fasteqa.bench.procedural.gt_paths import NavField
from fasteqa.bench.procedural.question_facts import Draft, HouseFacts, Priors
from fasteqa.bench.procedural.templates import BUILDERS
from fasteqa.config import check_range
from fasteqa.errors import ConfigError, DataFormatError, FastEQAError
from fasteqa.sim.base import Simulator
from fasteqa.sim.procedural.config import GENERATOR_VERSIONS
from fasteqa.types import choice_letter

OPEN_KEY = "(open)"  # counts open questions next to the category counts


def _default_factory(seed: int, generator_version: int) -> Simulator:
    from fasteqa.sim.procedural import HouseConfig, ProceduralSimulator

    house = HouseConfig(generator_version=generator_version)
    return ProceduralSimulator(seed, assets="primitive", house=house)


def house_seeds(first: int, houses: int, min_rooms: int = 1, scan_limit: int | None = None) -> list[int]:
    """The first ``houses`` seeds from ``first`` on whose procedural house (default house
    configuration) has at least ``min_rooms`` rooms; ConfigError when ``scan_limit`` seeds
    (default 20 x houses + 100) hold too few. Only the floor plans are generated (the rooms are
    the plan's; furnishing and the navigation grid add none)."""
    if houses < 1:
        raise ConfigError(f"houses must be >= 1, got {houses}")
    if min_rooms <= 1:
        return list(range(first, first + houses))
    from fasteqa.sim.procedural.layout import generate_house

    limit = scan_limit if scan_limit is not None else 20 * houses + 100
    out = []
    for seed in range(first, first + limit):
        if len(generate_house(seed).rooms) >= min_rooms:
            out.append(seed)
            if len(out) == houses:
                return out
    from fasteqa.sim.procedural.config import HouseConfig

    cfg = HouseConfig()
    raise ConfigError(f"only {len(out)} of the {limit} houses from seed {first} have >= {min_rooms} "
                      f"rooms, {houses} asked for (houses have {cfg.min_rooms} to {cfg.max_rooms} rooms)")


class _LetterBalancer:
    """Gives each multiple-choice question the letter its layout allows that is least used in its
    category (then overall), so letters are balanced within every category too (a count of 0 is
    always "A" in ascending choices; the other counts make up for it)."""

    def __init__(self, rng: np.random.Generator):
        self.counts: Counter = Counter()
        self.by_category: Counter = Counter()
        self.rng = rng

    def choose(self, allowed: list[int], category: str = "") -> int:
        def use(p: int) -> tuple[int, int]:
            return self.by_category[category, p], self.counts[p]

        low = min(use(p) for p in allowed)
        best = [p for p in allowed if use(p) == low]
        p = best[int(self.rng.integers(len(best)))]
        self.counts[p] += 1
        self.by_category[category, p] += 1
        return p


def _choices(draft: Draft, balancer: _LetterBalancer, rng: np.random.Generator) -> tuple[list[str], str]:
    """(four choices, answer letter) for a multiple-choice draft."""
    if draft.layout == "numeric":
        n = int(draft.truth)
        p = balancer.choose([q for q in range(4) if n - q >= 0], draft.category)
        return [str(n - p + i) for i in range(4)], choice_letter(p)
    if draft.layout != "free" or len(set(draft.distractors) - {draft.truth}) < 3:
        raise FastEQAError(f"template draft {draft.key!r} does not have four distinct real options")
    p = balancer.choose(list(range(4)), draft.category)
    choices = [str(d) for d in rng.permutation(list(draft.distractors))[:3]]
    choices.insert(p, draft.truth)
    return choices, choice_letter(p)


def _start_pose(
    sim: Simulator, nav: NavField, draft: Draft, rng: np.random.Generator, min_start_m: float, n_samples: int
) -> tuple[tuple[float, float, float], float] | None:
    """((x, y, yaw), gt path length) or None when no sample outside the evidence rooms reaches it."""
    targets = nav.targets(draft.visit_objects, draft.visit_rooms)
    if len(targets) < len(draft.visit_objects) + len(draft.visit_rooms):
        return None  # some evidence cannot be seen from anywhere navigable
    meta = sim.metadata
    best = None
    for _ in range(n_samples):
        x, y = sim.sample_navigable_point(rng)
        room = meta.room_at(x, y)
        if room is not None and room.id in draft.avoid_rooms:
            continue
        length = nav.tour_length((x, y), targets)
        if not math.isfinite(length):
            continue
        if best is None or length > best[1]:
            best = ((x, y), length)
        if length >= min_start_m:
            best = ((x, y), length)
            break
    if best is None:
        return None
    yaw = float(rng.uniform(-math.pi, math.pi))
    return (float(best[0][0]), float(best[0][1]), yaw), float(best[1])


def _allowed(draft: Draft, open_ok: bool) -> bool:
    return open_ok or draft.layout != "open"


def _take(drafts: list[Draft], used_truths: Counter, rng: np.random.Generator, open_ok: bool) -> Draft:
    """Remove and return a draft whose answer has been used least in its category (open-only
    drafts only while open questions are below their share)."""
    allowed = [i for i, d in enumerate(drafts) if _allowed(d, open_ok)]
    low = min(used_truths[drafts[i].truth] for i in allowed)
    best = [i for i in allowed if used_truths[drafts[i].truth] == low]
    return drafts.pop(best[int(rng.integers(len(best)))])


def generate_benchmark(
    seeds: Iterable[int],
    per_house: int,
    rng_seed: int,
    *,
    open_fraction: float = 0.15,
    min_start_m: float = 4.0,
    n_start_samples: int = 48,
    generator_version: int = GENERATOR_VERSIONS[-1],
    sim_factory: Callable[[int], Simulator] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Benchmark rows (docs/formats.md §3) for the houses ``seeds``, ``per_house`` questions each (fewer
    when a house has fewer valid candidates), in the houses of ``generator_version``.
    ``sim_factory(seed)`` builds the simulator (default: ``ProceduralSimulator(seed,
    assets="primitive")`` with that version; a factory of its own must build that version's
    houses); ``progress(done, total)`` is called after every house."""
    seeds = [int(s) for s in seeds]
    if not isinstance(per_house, int) or per_house < 1:
        raise ConfigError(f"per_house must be an integer >= 1, got {per_house!r}")
    if generator_version not in GENERATOR_VERSIONS:
        raise ConfigError(f"generator_version must be one of {GENERATOR_VERSIONS}, got {generator_version!r}")
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"house seeds must be distinct, got {seeds!r}")
    check_range("open_fraction", open_fraction, 0.0, 1.0)
    check_range("min_start_m", min_start_m, 0.0, 1000.0)
    sims = [sim_factory(s) if sim_factory else _default_factory(s, generator_version) for s in seeds]
    try:
        priors = Priors()
        for sim in sims:
            priors.add(sim.metadata)
        rng = np.random.default_rng([rng_seed, 0xBE7C])
        balancer = _LetterBalancer(rng)
        asked: Counter = Counter()
        used_truths: dict[str, Counter] = defaultdict(Counter)
        rows: list[dict[str, Any]] = []
        for done, (seed, sim) in enumerate(zip(seeds, sims, strict=True), start=1):
            rows += _house_rows(
                seed,
                sim,
                priors,
                per_house,
                rng,
                balancer,
                asked,
                used_truths,
                open_fraction,
                min_start_m,
                n_start_samples,
            )
            if progress is not None:
                progress(done, len(seeds))
        if generator_version != 1:  # version 1 files have no key (absent means 1)
            for row in rows:
                row["generator"] = generator_version
        return rows
    finally:
        for sim in sims:
            sim.close()


def _house_rows(
    seed,
    sim,
    priors,
    per_house,
    rng,
    balancer,
    asked,
    used_truths,
    open_fraction,
    min_start_m,
    n_start_samples,
) -> list[dict[str, Any]]:
    house_rng = np.random.default_rng([rng.integers(2**31), seed])
    facts = HouseFacts(sim.metadata)
    pool = {cat: build(facts, priors, house_rng) for cat, build in BUILDERS.items()}
    nav = NavField(sim.metadata)
    rows: list[dict[str, Any]] = []
    seen_keys: set[str] = set()
    while len(rows) < per_house:
        n_next = sum(v for k, v in asked.items() if k != OPEN_KEY) + 1
        open_ok = asked[OPEN_KEY] < open_fraction * n_next
        live = [c for c, ds in pool.items() if any(_allowed(d, open_ok) for d in ds)]
        if not live:
            break
        low = min(asked[c] for c in live)
        cats = [c for c in live if asked[c] == low]
        cat = cats[int(house_rng.integers(len(cats)))]
        draft = _take(pool[cat], used_truths[cat], house_rng, open_ok)
        if draft.key in seen_keys:
            continue
        start = _start_pose(sim, nav, draft, house_rng, min_start_m, n_start_samples)
        if start is None:
            continue
        seen_keys.add(draft.key)
        asked[cat] += 1
        used_truths[cat][draft.truth] += 1
        (x, y, yaw), gt_m = start
        if draft.open_answer is not None and open_ok:
            asked[OPEN_KEY] += 1  # open questions are counted under their category and here
            question, choices, answer = draft.open_text or draft.text, None, draft.open_answer
        else:
            question = draft.text
            choices, answer = _choices(draft, balancer, house_rng)
        rows.append(
            {
                "question_id": f"procedural-{seed}-{len(rows):03d}",
                "scene_id": f"procedural:{seed}",
                "question": question,
                "choices": choices,
                "answer": answer,
                "category": draft.category,
                "targets": list(draft.targets),
                "rooms": list(draft.rooms),
                "init_pose": {"x": round(x, 4), "y": round(y, 4), "yaw": round(yaw, 5)},
                "gt_path_length_m": round(gt_m, 3),
                "evidence": [int(e) for e in draft.evidence],
                "template": draft.key.split(":")[0],
            }
        )
    return rows


def write_jsonl(rows: Iterable[dict[str, Any]], path: str | Path) -> Path:
    """Write rows as JSON lines, atomically (a temporary file renamed into place)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=p.name + ".", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            for row in rows:
                f.write(json.dumps(row, ensure_ascii=False) + "\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except BaseException as e:  # also Ctrl-C: never leave the temporary file behind
        Path(tmp).unlink(missing_ok=True)
        if isinstance(e, (OSError, TypeError, ValueError)):
            raise DataFormatError(f"cannot write benchmark: {e}", str(p)) from e
        raise
    return p
