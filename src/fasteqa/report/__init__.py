"""Top-down maps and the HTML reports of a run directory, drawn after the episodes from the files
of ``fasteqa.rundir`` (never on the agent's hot path).

The runner does not import this package: whoever starts a run names the drawers below in
``fasteqa.evaluate.EvalOptions`` (``episode_report=EPISODE_REPORT, run_report=RUN_REPORT``).
"""

EPISODE_REPORT = "fasteqa.report.episode_page:draw_episode"
"""Draws ``episode.html``, ``topdown/`` and ``animation.gif`` in a recorded episode folder."""
RUN_REPORT = "fasteqa.report.run:write_run_report"
"""Writes ``report.html`` of a run directory."""
