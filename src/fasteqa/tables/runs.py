"""One run directory read for a table: its summary.json, config.json, a label and its preset."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fasteqa import rundir
from fasteqa.errors import ConfigError

# What each headline metric is called in a table.
METRIC_NAMES = {"success_rate": "SR", "llm_match": "LLM-Match", "llm_score": "LLM score"}


@dataclass(frozen=True)
class RunInfo:
    """What a table shows of one run directory."""

    path: Path
    label: str
    """The run's name in tables (the folder's name unless given)."""
    preset: str
    """The preset whose configuration the run used (``preset_of``)."""
    benchmark: str
    """The benchmark spec of config.json, files shortened to their names."""
    summary: Mapping[str, Any]
    """summary.json (computed from results.jsonl, not written, when the file is missing)."""
    config: Mapping[str, Any]
    """config.json."""

    @property
    def metric(self) -> str:
        """The headline metric: summary ``trials.metric`` (success_rate, llm_match or llm_score)."""
        trials = self.summary.get("trials") or {}
        if trials.get("metric"):
            return str(trials["metric"])
        for name in METRIC_NAMES:
            if self.summary.get(name) is not None:
                return name
        return "success_rate"

    @property
    def score(self) -> float | None:
        """The headline metric's value as summary.json holds it."""
        value = self.summary.get(self.metric)
        return None if value is None else float(value)

    @property
    def std(self) -> float | None:
        """Its std over the trials (summary ``trials.std``)."""
        value = (self.summary.get("trials") or {}).get("std")
        return None if value is None else float(value)

    @property
    def n_trials(self) -> int:
        return int((self.summary.get("trials") or {}).get("n") or 0)

    @property
    def oracle_roles(self) -> list[str] | None:
        """Roles the ground truth served (None when the run did not record it)."""
        roles = self.summary.get("oracle_roles", self.config.get("oracle_roles"))
        return None if roles is None else [str(r) for r in roles]

    @property
    def is_oracle(self) -> bool:
        return bool(self.oracle_roles)


def check_run_dir(path: Path) -> None:
    """ConfigError unless ``path`` is a run directory (has config.json and results.jsonl)."""
    if not path.is_dir():
        raise ConfigError(f"{path} is not a run directory (no such folder)")
    for name in (rundir.CONFIG_JSON, rundir.RESULTS_JSONL):
        if not (path / name).exists():
            raise ConfigError(f"{path} is not a run directory (no {name})")


def load_run(path: str | Path, label: str | None = None) -> RunInfo:
    """Read a run directory for a table; ConfigError when it is not one."""
    path = Path(path)
    check_run_dir(path)
    config = rundir.read_json_object(path / rundir.CONFIG_JSON, "run config")
    summary_path = path / rundir.SUMMARY_JSON
    if summary_path.exists():
        summary = rundir.read_json_object(summary_path, "run summary")
    else:
        from fasteqa.bench.metrics import summarize_rows

        summary = summarize_rows(rundir.load_rows(path))
    return RunInfo(
        path=path,
        label=label or path.resolve().name,
        preset=preset_of(config.get("config") or {}),
        benchmark=benchmark_name(str(config.get("benchmark") or "?")),
        summary=summary,
        config=config,
    )


def benchmark_name(spec: str) -> str:
    """A benchmark spec with its files shortened to their names (``runs/b.jsonl`` -> ``b.jsonl``)."""
    kind, sep, rest = spec.partition(":")
    if sep and len(kind) > 1 and not kind.startswith(("/", ".")):
        if kind == "question":  # ``fasteqa run``: one question, its JSON after the colon
            return "question"
        return f"{kind}:" + ",".join(Path(f.strip()).name for f in rest.split(","))
    return Path(spec).name


def flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` -> ``{"a.b": 1}``."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, Mapping):
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _flat_config(config: Mapping[str, Any]) -> dict[str, Any]:
    return flatten(json.loads(json.dumps(config, default=rundir.json_default)))


def preset_of(config: Mapping[str, Any]) -> str:
    """The preset a resolved config is: its name when the config equals the preset's exactly;
    ``NAME+`` when it has every override of preset NAME that differs from the defaults, and more
    changes (the preset with the most such overrides wins); ``DEFAULT+`` (the first preset, the
    defaults) when it has none of them. Fields the config lacks (added to the project after the run)
    are left out of the comparison."""
    from fasteqa.agent.registry import PRESETS, get_preset

    flat = _flat_config(config)
    specs = PRESETS.specs()

    def known(c: Mapping[str, Any]) -> dict[str, Any]:  # a run made before a field existed lacks it
        return {k: v for k, v in c.items() if k in flat}

    default = known(_flat_config(get_preset(specs[0].name).to_dict()))
    best, best_n = f"{specs[0].name}+", 0
    for spec in specs:
        try:
            preset = known(_flat_config(get_preset(spec.name).to_dict()))
        except ConfigError:
            continue
        if preset == flat:
            return spec.name
        changed = {k: v for k, v in preset.items() if default.get(k) != v}
        if changed and all(flat.get(k) == v for k, v in changed.items()) and len(changed) > best_n:
            best, best_n = f"{spec.name}+", len(changed)
    return best
