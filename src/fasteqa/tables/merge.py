"""Shards of one evaluation (``fasteqa eval --shard I/N`` into one folder each) merged into one run
directory: rows de-duplicated by (question_id, trial), episode folders linked or copied, and
summary.json and report.html rebuilt by the same code as ``fasteqa eval``.

Shards merge only when they ran the same evaluation: the same benchmark content, resolved config,
simulator, prompts and oracle roles. What legitimately differs between shards (which questions
each ran, when, from which checkout, the benchmark's path on each machine) is kept per shard in
the merged config.json's ``merged_from``.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fasteqa import rundir
from fasteqa.errors import ConfigError
from fasteqa.tables.runs import check_run_dir

# config.json keys that must be equal for shards to merge (besides the benchmark's content).
CHECKED_KEYS = ("config", "simulator", "prompt_hashes", "oracle_roles")
# Provenance that may differ; recorded per shard in ``merged_from``.
PROVENANCE_KEYS = ("benchmark_path", "hm3d_root", "fasteqa_version", "git_sha", "created_utc")


@dataclass(frozen=True)
class MergeOutcome:
    out_dir: Path
    n_rows: int
    """Rows in the merged results.jsonl."""
    rows_per_shard: dict[str, int]
    """Rows each shard contributed (after de-duplication)."""
    n_duplicates: int
    """Rows dropped because another shard (or the same one) had that (question_id, trial)."""
    n_conflicts: int
    """Of those, finished rows whose content differed from the kept one (the first is kept)."""
    summary: dict[str, Any]
    warnings: list[str] = field(default_factory=list)


def _difference(a: Any, b: Any, key: str) -> tuple[str, Any, Any] | None:
    """(dotted key, value in a, value in b) of the first difference, None when equal."""
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        for k in sorted(set(a) | set(b), key=str):
            d = _difference(a.get(k), b.get(k), f"{key}.{k}")
            if d:
                return d
        return None
    return None if a == b else (key, a, b)


def shard_difference(a: Mapping[str, Any], b: Mapping[str, Any]) -> tuple[str, Any, Any] | None:
    """The first field in which two shards' config.json differ where they must agree."""
    sha_a, sha_b = a.get("benchmark_sha256"), b.get("benchmark_sha256")
    if sha_a and sha_b:
        if sha_a != sha_b:
            return ("benchmark_sha256", sha_a[:12], sha_b[:12])
    elif a.get("benchmark") != b.get("benchmark"):
        return ("benchmark", a.get("benchmark"), b.get("benchmark"))
    for key in CHECKED_KEYS:
        va = a.get(key, rundir.IDENTITY_DEFAULTS.get(key))
        vb = b.get(key, rundir.IDENTITY_DEFAULTS.get(key))
        d = _difference(va, vb, key)
        if d:
            return d
    return None


def _check_inputs(shards: Sequence[Path], out: Path) -> list[dict[str, Any]]:
    if not shards:
        raise ConfigError("merge needs at least one shard directory")
    seen: dict[Path, Path] = {}
    for s in shards:
        check_run_dir(s)
        if s.resolve() in seen:
            raise ConfigError(f"shard {s} is given twice")
        seen[s.resolve()] = s
    if out.resolve() in seen:
        raise ConfigError(f"--out {out} is one of the shards; merge into a new folder")
    configs = [rundir.read_config(s) or {} for s in shards]
    for s, cfg in zip(shards[1:], configs[1:], strict=True):
        d = shard_difference(configs[0], cfg)
        if d:
            key, va, vb = d
            raise ConfigError(
                f"{s} cannot be merged with {shards[0]}: they differ in {key} ({vb!r} vs {va!r})"
            )
    return configs


def _prepare_out(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} is a file, not a folder")
    if out.exists() and any(out.iterdir()):
        if not (out / rundir.CONFIG_JSON).exists():
            raise ConfigError(f"--out {out} is a folder that is not empty and holds no run")
        if not force:
            raise ConfigError(f"--out {out} already holds a run; choose another --out or pass --force")
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)


def _pick_rows(shards: Sequence[Path]) -> tuple[list[tuple[Path, dict]], dict[str, int], int, int]:
    """The kept (shard, row) pairs: per (question_id, trial) the first finished row, else the first."""
    kept: dict[tuple[str, int], tuple[Path, dict]] = {}
    per_shard = {str(s): 0 for s in shards}
    dups = conflicts = 0
    for s in shards:
        for row in rundir.read_results(s / rundir.RESULTS_JSONL):
            key = rundir.row_key(row)
            if key not in kept:
                kept[key] = (s, row)
                per_shard[str(s)] += 1
                continue
            dups += 1
            old_shard, old = kept[key]
            if old.get("error") and not row.get("error"):
                kept[key] = (s, row)  # a finished row beats a failed one
                per_shard[str(old_shard)] -= 1
                per_shard[str(s)] += 1
            elif not old.get("error") and not row.get("error") and _stable(old) != _stable(row):
                conflicts += 1
    pairs = sorted(kept.values(), key=lambda p: (int(p[1].get("trial", 0)), str(p[1]["question_id"])))
    return pairs, per_shard, dups, conflicts


def _stable(row: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in row.items() if k not in rundir.ROW_TIMING_FIELDS}


def _link_or_copy(src: str, dst: str) -> None:
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def _copy_episodes(pairs: Sequence[tuple[Path, dict]], out: Path) -> int:
    """Hard-link (or copy) each kept row's episode folder; returns how many were missing."""
    missing = 0
    for shard, row in pairs:
        rel = row.get("episode_dir")
        if not rel:
            continue
        src, dst = shard / rel, out / rel
        if not src.is_dir():
            missing += 1
            continue
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copytree(src, dst, copy_function=_link_or_copy, dirs_exist_ok=True)
    return missing


def _merge_judge_caches(shards: Sequence[Path], out: Path) -> None:
    lines: dict[str, None] = {}
    for s in shards:
        path = s / rundir.JUDGE_CACHE
        if path.exists():
            for line in path.read_text(encoding="utf-8").splitlines(keepends=True):
                if line.endswith("\n") and line.strip():  # a torn last line is left out
                    lines.setdefault(line)
    if lines:
        (out / rundir.JUDGE_CACHE).write_text("".join(lines), encoding="utf-8")


def merge_runs(
    shards: Sequence[str | Path],
    out_dir: str | Path,
    force: bool = False,
    episodes: bool = True,
    write_report: Callable[..., object] | None = None,
) -> MergeOutcome:
    """Merge the run directories ``shards`` into ``out_dir`` (see the module docstring).

    ``episodes``: link or copy the episode folders (False: rows only, episode links left out of the
    report). ``write_report``: draws report.html (``fasteqa.report.run.write_run_report``).
    ConfigError when a folder is not a run, the shards ran different evaluations (naming the
    first differing field) or ``out_dir`` holds a run (unless ``force``).
    """
    from fasteqa.runner.evaluation import finalize

    paths = [Path(s) for s in shards]
    out = Path(out_dir)
    configs = _check_inputs(paths, out)
    with contextlib.ExitStack() as locks:
        for s in paths:  # no eval may append to a shard while it is read
            locks.enter_context(rundir.RunLock(s))
        _prepare_out(out, force)
        locks.enter_context(rundir.RunLock(out))
        pairs, per_shard, dups, conflicts = _pick_rows(paths)
        merged_config = {
            **configs[0],
            "created_utc": rundir.utc_now(),
            "merged_from": [
                {"dir": str(s), "rows": per_shard[str(s)], **{k: c.get(k) for k in PROVENANCE_KEYS}}
                for s, c in zip(paths, configs, strict=True)
            ],
        }
        rundir.write_json_atomic(out / rundir.CONFIG_JSON, merged_config)
        rows = [row if episodes else {**row, "episode_dir": None} for _, row in pairs]
        rundir.rewrite_results(out / rundir.RESULTS_JSONL, rows)
        missing = _copy_episodes(pairs, out) if episodes else 0
        _merge_judge_caches(paths, out)
        _, summary = finalize(out, write_report=write_report)
    warnings = _warnings(configs, paths, missing, conflicts)
    return MergeOutcome(out, len(rows), per_shard, dups, conflicts, summary, warnings)


def _warnings(
    configs: Sequence[Mapping[str, Any]], paths: Sequence[Path], missing: int, conflicts: int
) -> list[str]:
    out = []
    for key in ("fasteqa_version", "git_sha"):
        values = {str(c.get(key)) for c in configs}
        if len(values) > 1:
            out.append(f"the shards ran different {key} values ({', '.join(sorted(values))})")
    if missing:
        out.append(f"{missing} episode folders named by rows were not found in their shard")
    if conflicts:
        out.append(
            f"{conflicts} episodes were finished in two shards with different results; the first was kept"
        )
    return out
