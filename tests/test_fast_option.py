"""``pytest --fast`` (``make test-fast``): the tests marked slow are deselected and torch, Ray
and Selenium cannot be imported, so their tests skip as on a machine without those extras."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _pytest(where: Path, *args: str) -> str:
    out = subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-rs", *args],
        cwd=where, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    return out.stdout + out.stderr


def test_fast_deselects_slow_tests_and_keeps_heavy_libraries_out(tmp_path: Path):
    shutil.copy(ROOT / "tests" / "conftest.py", tmp_path / "conftest.py")  # the suite's own
    probe = tmp_path / "test_probe.py"
    probe.write_text(
        "import pytest\n\n"
        "@pytest.mark.slow\ndef test_slow():\n    pass\n\n"
        "def test_torch():\n    pytest.importorskip('torch')\n\n"
        "def test_ray():\n    pytest.importorskip('ray')\n\n"
        "def test_selenium():\n    pytest.importorskip('selenium.webdriver')\n\n"
        "def test_plain():\n    import numpy, scipy.ndimage  # scipy looks for torch in sys.modules\n",
        encoding="utf-8",
    )
    fast = _pytest(tmp_path, "--fast", probe.name)
    full = _pytest(tmp_path, probe.name)
    assert "1 passed, 3 skipped, 1 deselected" in fast, fast
    for name in ("torch", "ray", "selenium"):
        assert f"No module named '{name}" in fast and "(kept out by --fast)" in fast
    assert "deselected" not in full and "kept out" not in full, full  # without: slow and heavy ones run
