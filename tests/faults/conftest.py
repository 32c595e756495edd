"""Fixtures of the fault suite: the fault-injecting server and a small procedural benchmark."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
TESTS = HERE.parent
for p in (HERE, TESTS):  # fault_server, and test_evaluate's runner test double
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

from fault_server import FaultServer  # noqa: E402


@pytest.fixture
def server():
    s = FaultServer("healthy")
    yield s
    s.close()


@pytest.fixture(scope="session")
def bench(tmp_path_factory) -> Path:
    """Four questions of procedural house 0."""
    from fasteqa.cli import main

    path = tmp_path_factory.mktemp("bench") / "b.jsonl"
    argv = ["bench", "generate", "--houses", "1", "--seed", "0", "--per-house", "4", "--out", str(path)]
    assert main([*argv, "--quiet"]) == 0
    return path
