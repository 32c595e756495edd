"""Runs put together: merging shards, comparing runs, the paper's ablation suites and exports.

Everything here reads and writes run directories (``fasteqa.rundir``) and rebuilds their summary
and report through the same code as ``fasteqa eval`` (``fasteqa.runner.evaluation.finalize``,
``fasteqa.bench.metrics``, ``fasteqa.report``); the command line's handlers are in
``fasteqa.cli.tables``.

- ``runs``: one run directory read for a table (summary, config, label, preset, oracle roles);
- ``merge``: shards of one evaluation into one run directory (``fasteqa merge``);
- ``compare``: one table row per run, as Markdown, CSV or LaTeX (``fasteqa compare``);
- ``pages``: the HTML pages of compare and ablate, with inline SVG bar charts;
- ``suites``: the ablation suites (a registry: a new suite is one ``register_suite`` call);
- ``paper``: the paper's published numbers (``paper_numbers.json``);
- ``ablate``: every preset of a suite into ``DIR/<preset>/`` and the suite's table (``fasteqa ablate``);
- ``export``: a run's answers in other tools' formats (``fasteqa export``).
- ``rejudge``: a run's open answers scored again with another judge or prompt (``fasteqa judge``).
"""
