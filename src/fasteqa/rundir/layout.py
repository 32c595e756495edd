"""The names of a run directory's files and folders (docs/formats.md §2).

    <run>/
      config.json       the resolved config, version, git SHA, prompt hashes (the run's identity)
      results.jsonl     one row per finished episode, appended and flushed as each finishes
      summary.json      the metrics of the rows
      report.html       the run report (drawn by ``fasteqa.report``)
      run.log           the log of the commands that wrote the run (``fasteqa --log-level``)
      episodes/<question_id>[.t<trial>]/
        episode.json    the step log, memory, answer, scene excerpt and the results row
        maps.npz        per step packed map layers: ``<layer>_<step>`` uint8 bits
        views/step_NNNN.jpg, memory/t<T>_sNNNN.jpg
        episode.html    the episode report, topdown/step_NNNN.png and animation.gif (drawn by
                        ``fasteqa.report``)
"""

from __future__ import annotations

import re

CONFIG_JSON = "config.json"
RESULTS_JSONL = "results.jsonl"
SUMMARY_JSON = "summary.json"
REPORT_HTML = "report.html"
RUN_LOG = "run.log"
EPISODES_DIR = "episodes"
EPISODE_JSON = "episode.json"
MAPS_NPZ = "maps.npz"
EPISODE_HTML = "episode.html"

_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def episode_dir_name(question_id: str, trial: int) -> str:
    """A file-system-safe folder name under episodes/ (trial 0 keeps the bare question id)."""
    name = _UNSAFE.sub("_", str(question_id)).strip("._") or "question"
    return name if trial == 0 else f"{name}.t{trial}"
