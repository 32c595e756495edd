"""Command-line arguments -> configuration: presets, --config, flags and --set overrides.

Used by the command handlers (``fasteqa.cli.commands``, ``fasteqa.cli.tools``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from fasteqa.errors import ConfigError


def echo(text: str = "") -> None:
    """A line of results on stdout (flushed: progress and logs share the terminal on stderr)."""
    sys.stdout.write(text + "\n")
    sys.stdout.flush()


def parse_value(text: str) -> Any:
    """A --set value: JSON when it parses (5, 0.7, true, null, [..]), else the string itself."""
    try:
        return json.loads(text)
    except ValueError:
        return text


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``["agent.memory.k=5"]`` -> ``{"agent.memory.k": 5}``; ConfigError naming a bad item."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set needs KEY=VALUE, got {item!r}")
        out[key.strip()] = parse_value(value.strip())
    return out


def _deep_merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in extra.items():
        out[k] = _deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def resolve_config(args: argparse.Namespace) -> Any:
    """The FastEQAConfig of a command: preset, then --config, then the flags, then --set."""
    from fasteqa.agent.registry import get_preset
    from fasteqa.config import FastEQAConfig

    config = get_preset(args.preset)
    explicit: set[str] = set()  # perception roles the user assigned by name (--config, --set)
    if getattr(args, "config", None):
        path = Path(args.config)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except ValueError as e:
            raise ConfigError(f"{path}: not valid JSON ({e})") from e
        if isinstance(data, dict) and isinstance(data.get("config"), dict) and "benchmark" in data:
            data = data["config"]  # a run directory's config.json
        if not isinstance(data, dict):
            raise ConfigError(f"{path}: expected a JSON object")
        config = FastEQAConfig.from_dict(_deep_merge(config.to_dict(), data))
        if isinstance(data.get("perception"), dict):
            explicit |= set(data["perception"])
    flags: dict[str, Any] = {}
    if getattr(args, "policy", None):
        flags["policy"] = args.policy
    if getattr(args, "seed", None) is not None and hasattr(args, "preset"):
        flags["seed"] = args.seed
    overrides = parse_overrides(getattr(args, "overrides", []))
    explicit |= {k.split(".", 1)[1] for k in overrides if k.startswith("perception.")}
    if getattr(args, "perception", None):
        settings = backend_settings(config, args.perception, overrides)
        flags.update(perception_overrides(args.perception, explicit, settings))
    flags.update(overrides)
    return config.with_overrides(flags) if flags else config


def backend_settings(config: Any, backend: str, overrides: dict[str, Any]) -> Any:
    """The settings of perception backend ``backend`` once the --set overrides of its own section
    (``perception.<backend>...``) apply; None when it has none (or the name is unknown)."""
    from fasteqa.perception.registry import BACKENDS

    if backend not in BACKENDS.names():
        return None
    own = {k: v for k, v in overrides.items() if k.split(".")[:2] == ["perception", backend]}
    return (config.with_overrides(own) if own else config).perception.settings(backend)


def perception_overrides(
    backend: str, explicit: set[str] | frozenset[str] = frozenset(), settings: Any = None
) -> dict[str, str]:
    """``perception.<role>`` = ``backend`` for every role it can serve (``--perception``; like every
    flag it overrides --config and is overridden by --set). A role the backend cannot serve (with
    ``settings``, its settings object: ``servable_roles``) must be assigned explicitly
    (``explicit``: roles named by --config or --set), so that no role silently stays on the
    ground-truth backend; ConfigError naming it otherwise."""
    from fasteqa.cli.choices import perception_backends
    from fasteqa.config import check_choice
    from fasteqa.perception.base import ON_DEMAND_ROLES, ROLES

    backends = perception_backends()
    check_choice("perception backend", backend, tuple(backends))
    servable = getattr(settings, "servable_roles", None)
    if callable(servable):
        backends = dict(backends, **{backend: tuple(servable(backends[backend]))})
    # The captioner is optional (only text-only endpoints need one; PerceptionConfig says so); the
    # on-demand roles (chooser, detector) are not set: they follow the reasoner and the room
    # classifier (base.FOLLOWS), so that a config without them keeps its identity.
    optional = ("captioner", *ON_DEMAND_ROLES)
    missing = [r for r in ROLES if r not in backends[backend] and r not in explicit and r not in optional]
    if missing:
        can = {r: [b for b, roles in backends.items() if r in roles] for r in missing}
        options = "; ".join(f"{r}: {', '.join(can[r])}" for r in missing)
        example = f"--set perception.{missing[0]}={can[missing[0]][-1]}"
        raise ConfigError(
            f"--perception {backend} cannot serve the role(s) {', '.join(missing)}: assign each "
            f"explicitly, e.g. {example} (backends that can: {options})"
        )
    return {f"perception.{role}": backend for role in backends[backend] if role not in ON_DEMAND_ROLES}


def progress_for(args: argparse.Namespace, total: int, label: str, **kw: Any):
    from fasteqa.progress import Progress

    return Progress(total, label=label, quiet=bool(getattr(args, "quiet", False)), **kw)


def timestamp() -> str:
    return time.strftime("%Y%m%d-%H%M%S")


def oracle_label(oracle_roles: Any) -> str:
    """How a summary line says whether ground truth served any role."""
    if oracle_roles is None:
        return "(oracle roles not recorded)"
    if not oracle_roles:
        return "no oracle role"
    return f"ORACLE RUN: ground truth served {', '.join(oracle_roles)}"


def summary_line(summary: dict[str, Any]) -> str:
    """The one-line summary of a run. The open-answer metric is named by its judge
    (``summary["judge"]["label"]``): "lexical match" unless a model judged ("LLM-Match")."""

    def pct(key: str) -> str:
        v = summary.get(key)
        return "-" if v is None else f"{v:.1f}"

    label = (summary.get("judge") or {}).get("label") or "judge score"
    scores = "".join(f"{label} {pct(k)}  " for k in ("llm_match", "llm_score") if summary.get(k) is not None)
    return (
        f"episodes {summary.get('n_episodes')}  errors {summary.get('n_errors')}  "
        f"success rate {pct('success_rate')}  {scores}"
        f"E_path {pct('e_path')}  {oracle_label(summary.get('oracle_roles'))}"
    )


def score_text(row: dict[str, Any]) -> str:
    """How an open row was scored: "lexical match 5/5", "LLM judge 3/5" or "not scored"."""
    judge = row.get("judge") or {}
    if row.get("llm_score") is None:
        return "not scored"
    who = {"lexical": "lexical match", "model": "LLM judge"}.get(judge.get("kind"), "judge score")
    failed = f" (judge failed: {judge.get('error')})" if judge.get("source") == "failed" else ""
    return f"{who} {row['llm_score']}/5{failed}"
