"""The run-directory format (docs/formats.md §2), below both the runner that writes runs and the reports
that draw them: file names (``layout``), config.json / results.jsonl / summary.json reading and
writing (``files``) and the recorded episode folders (``recorder``).

Nothing here imports the runner, the reports, the simulator or the agent.
"""

from fasteqa.rundir.files import (
    IDENTITY_DEFAULTS,
    IDENTITY_KEYS,
    ResultsWriter,
    dedupe,
    dumps_row,
    first_difference,
    git_sha,
    identity_difference,
    json_default,
    prepare,
    read_config,
    read_results,
    row_key,
    utc_now,
    write_json_atomic,
)
from fasteqa.rundir.layout import (
    CONFIG_JSON,
    EPISODE_HTML,
    EPISODE_JSON,
    EPISODES_DIR,
    MAPS_NPZ,
    REPORT_HTML,
    RESULTS_JSONL,
    RUN_LOG,
    SUMMARY_JSON,
    episode_dir_name,
)

__all__ = [
    "CONFIG_JSON",
    "EPISODES_DIR",
    "EPISODE_HTML",
    "EPISODE_JSON",
    "IDENTITY_DEFAULTS",
    "IDENTITY_KEYS",
    "MAPS_NPZ",
    "REPORT_HTML",
    "RESULTS_JSONL",
    "RUN_LOG",
    "SUMMARY_JSON",
    "ResultsWriter",
    "dedupe",
    "dumps_row",
    "episode_dir_name",
    "first_difference",
    "git_sha",
    "identity_difference",
    "json_default",
    "prepare",
    "read_config",
    "read_results",
    "row_key",
    "utc_now",
    "write_json_atomic",
]
