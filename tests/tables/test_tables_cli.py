"""The table commands' help (with examples) and their one-line errors."""

from __future__ import annotations

import pytest

from fasteqa.cli import main


@pytest.mark.parametrize("command", ["merge", "compare", "ablate", "export"])
def test_help_has_examples(command, capsys):
    with pytest.raises(SystemExit) as e:
        main([command, "--help"])
    assert e.value.code == 0
    assert f"fasteqa {command}" in capsys.readouterr().out.split("examples:")[1]


def test_unknown_suite_and_format_are_one_line_errors(tmp_path, capsys):
    bench = tmp_path / "b.jsonl"
    bench.write_text("")
    assert main(["ablate", "--benchmark", str(bench), "--out", str(tmp_path / "a"), "--suite", "nope"]) == 2
    err = capsys.readouterr().err
    suites = "table3, k, lambda, deviations, methods, peers, budget, all"
    assert err == f"fasteqa: error: unknown suite 'nope'; valid: {suites}\n"
    with pytest.raises(SystemExit):
        main(["compare", str(tmp_path), "--format", "pdf"])
    assert "invalid choice: 'pdf'" in capsys.readouterr().err
