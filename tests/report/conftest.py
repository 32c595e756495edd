"""Fixtures of the report tests."""

from __future__ import annotations

from pathlib import Path

import pytest
from report_fixtures import make_run_dir


@pytest.fixture
def run_dir(tmp_path: Path) -> Path:
    """A run directory with three recorded episodes (one with a hostile model answer) and its report."""
    return make_run_dir(tmp_path)
