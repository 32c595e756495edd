"""Command lines and checks shared by the fault tests."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "src"

# Small, fast episodes (as in test_cli.py).
CHEAP = ["--set", "camera.width=160", "--set", "camera.height=120", "--set", "agent.max_steps=3"]
CHEAP += ["--set", "agent.spin_views=2"]


def openai_args(url: str, timeout_s: float = 2.0, retries: int = 0) -> list[str]:
    """The issue's repro: parser and reasoner served by the openai backend at ``url``."""
    return [
        "--set", "perception.parser=openai",
        "--set", "perception.reasoner=openai",
        "--set", f"perception.openai.base_url={url}",
        "--set", "perception.openai.model=fault-model",
        "--set", f"perception.openai.timeout_s={timeout_s}",
        "--set", f"perception.openai.max_retries={retries}",
    ]  # fmt: skip


def rows_of(out: Path) -> list[dict]:
    path = out / "results.jsonl"
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def subprocess_env(**extra: str) -> dict[str, str]:
    path = [str(SRC), *(p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p)]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(os.path.abspath(p) for p in path)}
    env.update(OPENBLAS_NUM_THREADS="1", **extra)
    return env


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "fasteqa.cli", *args]


def one_line_error(err: str) -> str:
    """The one error line of a command's stderr (warnings logged before it may precede it)."""
    lines = [ln for ln in err.splitlines() if ln.startswith("fasteqa: error: ")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]
