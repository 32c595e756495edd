"""The run-directory format sits below the runner and the reports: neither imports the other."""

from __future__ import annotations

import subprocess
import sys

import pytest


def _imported(modules: str) -> set[str]:
    code = f"import sys, {modules}; print(' '.join(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return set(out.stdout.split())


@pytest.mark.slow
def test_runner_imports_no_report_and_reports_import_no_runner():
    runner = _imported("fasteqa.evaluate, fasteqa.runner.worker, fasteqa.rundir.recorder")
    assert not {m for m in runner if m.startswith("fasteqa.report")}
    report = _imported("fasteqa.report.run, fasteqa.report.episode_page")
    assert "fasteqa.rundir" in report
    assert not {m for m in report if m.startswith(("fasteqa.runner", "fasteqa.evaluate", "fasteqa.cli"))}
