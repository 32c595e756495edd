"""The names of a run directory's files and folders (docs/formats.md §2).

    <run>/
      config.json       the resolved config, version, git SHA, prompt hashes (the run's identity)
      results.jsonl     one row per finished episode, appended and flushed as each finishes
      summary.json      the metrics of the rows
      report.html       the run report (drawn by ``fasteqa.report``)
      run.log           the log of the commands that wrote the run (``fasteqa --log-level``)
      retried.jsonl     rows of failed episodes taken out of results.jsonl to be run again
      judge_cache.jsonl the judge's scores of the open answers (written by the runner's process
                        alone; ``fasteqa judge`` and ``fasteqa merge`` reuse it)
      .lock             the advisory lock of the command writing the run (holds its pid)
      episodes/<slug>-<hash>/t<trial>/   (``episode_dir_name``)
        episode.json    the step log, memory, answer, scene excerpt and the results row
        maps.npz        per step packed map layers: ``<layer>_<step>`` uint8 bits
        views/step_NNNN.jpg, memory/t<T>_sNNNN.jpg
        episode.html    the episode report, topdown/step_NNNN.png and animation.gif (drawn by
                        ``fasteqa.report``)
"""

from __future__ import annotations

import hashlib
import re

CONFIG_JSON = "config.json"
RESULTS_JSONL = "results.jsonl"
SUMMARY_JSON = "summary.json"
REPORT_HTML = "report.html"
RUN_LOG = "run.log"
RETRIED_JSONL = "retried.jsonl"
JUDGE_CACHE = "judge_cache.jsonl"
"""The run directory's cache of judgments (append-only JSONL, ``fasteqa.bench.judge.JudgeCache``)."""
LOCK_FILE = ".lock"
EPISODES_DIR = "episodes"
EPISODE_JSON = "episode.json"
MAPS_NPZ = "maps.npz"
EPISODE_HTML = "episode.html"

ROW_TIMING_FIELDS = ("step_time_s", "episode_time_s", "loop_time_s", "parse_time_s", "answer_time_s")
"""The fields of a results row that measure time: the only ones two runs of the same episodes
may disagree on (merge, shard and trajectory comparisons leave them out)."""

_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")
HASH_CHARS = 8


def episode_slug(question_id: str) -> str:
    """The folder of a question under episodes/: a readable slug of the id (at most 48 characters)
    and the first 8 hex digits of the id's sha256, so that ids the slug maps alike ("a/b" and
    "a_b", "." and "..") get folders of their own."""
    qid = str(question_id)
    slug = _UNSAFE.sub("_", qid).strip("._")[:48].strip("._") or "question"
    return f"{slug}-{hashlib.sha256(qid.encode('utf-8')).hexdigest()[:HASH_CHARS]}"


def episode_dir_name(question_id: str, trial: int) -> str:
    """An episode's folder relative to episodes/: ``<slug>-<hash>/t<trial>``."""
    return f"{episode_slug(question_id)}/t{int(trial)}"
