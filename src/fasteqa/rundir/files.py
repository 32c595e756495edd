"""Reading and writing a run directory's files (names in ``fasteqa.rundir.layout``).

``results.jsonl`` is the only record of finished episodes. It is appended one line per episode and
flushed to disk (``os.fsync``) before the next one is written, so a run killed at any moment loses
at most the episodes that were still running. A line cut short by a kill during the write is
dropped (and the file truncated to its last complete line) when the run is resumed.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import errno
import hashlib
import json
import logging
import os
import re
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Collection, Iterable, Mapping
from pathlib import Path
from typing import Any, TextIO

from fasteqa.errors import ConfigError, DataFormatError
from fasteqa.rundir.layout import CONFIG_JSON, EPISODES_DIR, LOCK_FILE, RESULTS_JSONL, RETRIED_JSONL
from fasteqa.scrub import scrub

# config.json keys that must match for a rerun to resume the same run.
IDENTITY_KEYS = ("benchmark", "config", "simulator")
# What a config.json written before a key existed means by its absence.
IDENTITY_DEFAULTS = {"simulator": "procedural"}

log = logging.getLogger(__name__)

ConfigCompleter = Callable[[Mapping[str, Any]], Mapping[str, Any]]
"""The saved resolved config (config.json's ``config``) with every field it lacks at today's
default (the runner passes ``FastEQAConfig.from_dict(...).to_dict()``); raises on a field that no
longer exists."""


def identity_difference(saved: Mapping[str, Any], run_config: Mapping[str, Any]) -> str | None:
    """The first difference between a saved config.json and a new run's config in the keys that
    make a run's identity (``IDENTITY_KEYS``), None when the new run may resume the saved one.

    The benchmark is compared by content (``benchmark_sha256``) when both configs record it, so
    the same file named by another path resumes and another file of the same name does not; a
    config.json written before the hash existed is compared by the benchmark spec."""
    keys = list(IDENTITY_KEYS)
    old_sha, new_sha = saved.get("benchmark_sha256"), run_config.get("benchmark_sha256")
    if old_sha and new_sha:
        if old_sha != new_sha:
            return (
                f"benchmark content: saved sha256 {old_sha[:12]} "
                f"({saved.get('benchmark_path') or saved.get('benchmark')}), now sha256 {new_sha[:12]} "
                f"({run_config.get('benchmark_path') or run_config.get('benchmark')})"
            )
        keys.remove("benchmark")
    return first_difference(
        {k: saved.get(k, IDENTITY_DEFAULTS.get(k)) for k in keys},
        {k: _jsonable(run_config.get(k, IDENTITY_DEFAULTS.get(k))) for k in keys},
    )


def resume_difference(
    saved: Mapping[str, Any], run_config: Mapping[str, Any], complete: ConfigCompleter | None = None
) -> tuple[str | None, list[str]]:
    """(difference, fields added): whether a new run may resume the saved one, like
    ``identity_difference``, except that a config.json written before some config fields existed
    (a run started with an older fasteqa) resumes when each field it lacks is at its default now
    (``complete`` says what a missing field stands for);
    ``fields added`` lists those fields (dotted, under ``config.``). When one of them is not at its
    default, the difference names it."""
    diff = identity_difference(saved, run_config)
    old = saved.get("config")
    if diff is None or complete is None or not isinstance(old, Mapping):
        return diff, []
    new = _jsonable(run_config.get("config"))
    added = _added_paths(old, new, "config.") if isinstance(new, Mapping) else []
    if not added:
        return diff, []
    try:
        filled = _jsonable(dict(complete(old)))
    except Exception:  # noqa: BLE001 - a field that no longer exists: the plain difference says which
        return diff, []
    if first_difference(old, _restrict(filled, old)) is not None:
        return diff, []  # completing it changed what was saved: compare what was saved
    for path in added:
        default, now = _at(filled, path), _at(new, path)
        if default != now:
            value = default if isinstance(default, str) else json.dumps(default)
            return (
                f"{path}: not in the saved config.json (written before the field existed), so it "
                f"resumes only at {default!r} (what that run did); now {now!r}; "
                f"--set {path.removeprefix('config.')}={value} resumes it"
            ), added
    return identity_difference({**saved, "config": _restrict(filled, new)}, run_config), added


def _added_paths(old: Mapping[str, Any], new: Mapping[str, Any], prefix: str) -> list[str]:
    """The dotted paths of the keys that ``new`` has and ``old`` lacks (the topmost of each)."""
    out = []
    for k, v in new.items():
        if k not in old:
            out.append(prefix + str(k))
        elif isinstance(v, Mapping) and isinstance(old[k], Mapping):
            out += _added_paths(old[k], v, f"{prefix}{k}.")
    return out


def _restrict(filled: Any, old: Any) -> Any:
    """``filled`` with only the keys that ``old`` has (recursively)."""
    if isinstance(filled, Mapping) and isinstance(old, Mapping):
        return {k: _restrict(filled[k], old[k]) if k in filled else None for k in old}
    return filled


def _at(data: Any, path: str) -> Any:
    for part in path.split(".")[1:]:  # the leading "config."
        data = data.get(part) if isinstance(data, Mapping) else None
    return data


def benchmark_identity(spec: str, questions: Iterable[Any] | None = None) -> tuple[str, str | None]:
    """(sha256, resolved path) of a benchmark: of its file's bytes when ``spec`` names files (all
    of them, in order), else of the questions themselves (path None)."""
    kind, sep, rest = spec.strip().partition(":")
    names = [spec.strip()] if not sep or len(kind) == 1 else [f.strip() for f in rest.split(",") if f.strip()]
    paths = [Path(n) for n in names]
    if paths and all(p.is_file() for p in paths):
        h = hashlib.sha256()
        for p in paths:
            with open(p, "rb") as f:
                for block in iter(lambda: f.read(1 << 20), b""):
                    h.update(block)
        return h.hexdigest(), ",".join(str(p.resolve()) for p in paths)
    h = hashlib.sha256(spec.encode("utf-8"))
    for q in questions or ():
        data = dataclasses.asdict(q) if dataclasses.is_dataclass(q) else q
        if isinstance(data, dict) and data.get("generator") is None:
            data.pop("generator", None)  # the identity of the runs made before the field existed
        h.update(json.dumps(data, sort_keys=True, default=str).encode("utf-8"))
    return h.hexdigest(), None


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file, fsync and a rename (never a
    half-written file); temporaries of earlier writes killed before their rename are removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    for stale in path.parent.glob(f"{glob_escape(path.name)}.*.tmp"):
        stale.unlink(missing_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json_atomic(path: Path, data: Any) -> None:
    """Write JSON to ``path`` atomically (``write_text_atomic``), the API key scrubbed."""
    write_text_atomic(path, scrub(json.dumps(data, indent=2, sort_keys=False, default=json_default)) + "\n")


def glob_escape(name: str) -> str:
    """``name`` with glob metacharacters quoted."""
    return re.sub(r"([*?\[])", r"[\1]", name)


def json_default(obj: Any) -> Any:
    """numpy scalars and arrays, tuples in dataclasses: make them JSON-able."""
    if hasattr(obj, "tolist"):
        return obj.tolist()
    if isinstance(obj, (set, frozenset)):
        return sorted(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


def dumps_row(row: Mapping[str, Any]) -> str:
    """One results.jsonl line (without the newline); NaN/inf are written as null."""
    return scrub(json.dumps(_finite(row), separators=(",", ":"), default=json_default))


def _finite(obj: Any) -> Any:
    if isinstance(obj, float) and (obj != obj or obj in (float("inf"), float("-inf"))):
        return None
    if isinstance(obj, Mapping):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def read_results(path: Path, repair: bool = False) -> list[dict[str, Any]]:
    """The rows of a results.jsonl file ([] when it does not exist).

    A last line without its newline is what a kill during the write leaves behind: it is dropped,
    and with ``repair`` the file is truncated to the last complete line. A complete line that is
    not a JSON object raises ``DataFormatError`` naming the file and the line.
    """
    path = Path(path)
    if not path.exists():
        return []
    data = path.read_bytes()
    rows: list[dict[str, Any]] = []
    good_end = 0  # byte offset just past the last complete line
    complete = data.split(b"\n")[:-1]  # the piece after the last newline is dropped
    for i, raw in enumerate(complete):
        good_end += len(raw) + 1
        if not raw.strip():
            continue
        try:
            row = json.loads(raw.decode("utf-8"))
        except (ValueError, UnicodeDecodeError) as e:
            raise DataFormatError(f"malformed results row ({e})", str(path), i + 1) from e
        if not isinstance(row, dict):
            raise DataFormatError("results row is not a JSON object", str(path), i + 1)
        if not isinstance(row.get("question_id"), (str, int)):
            raise DataFormatError("results row has no question_id", str(path), i + 1)
        rows.append(row)
    # The piece after the last newline is the torn end of an interrupted write (or nothing). It is
    # dropped even when it parses, and its episode runs again.
    if repair and good_end < len(data):
        with open(path, "r+b") as f:
            f.truncate(good_end)
            f.flush()
            os.fsync(f.fileno())
    return rows


class ResultsWriter:
    """Appends rows to results.jsonl, each followed by flush + fsync. Only the parent writes."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f: TextIO | None = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 - closed in close()

    def append(self, row: Mapping[str, Any]) -> None:
        if self._f is None:
            raise ValueError("ResultsWriter is closed")
        self._f.write(dumps_row(row) + "\n")
        self._f.flush()
        os.fsync(self._f.fileno())

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None

    def __enter__(self) -> ResultsWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def row_key(row: Mapping[str, Any]) -> tuple[str, int]:
    """The identity of an episode in a run: (question_id, trial)."""
    return str(row["question_id"]), int(row.get("trial", 0))


def dedupe(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Rows with the first occurrence of each (question_id, trial) kept, in file order."""
    seen: set[tuple[str, int]] = set()
    out = []
    for r in rows:
        k = row_key(r)
        if k not in seen:
            seen.add(k)
            out.append(dict(r))
    return out


def load_rows(out_dir: str | Path) -> list[dict[str, Any]]:
    """The deduplicated rows of a run directory, sorted by (trial, question_id)."""
    rows = dedupe(read_results(Path(out_dir) / RESULTS_JSONL))
    return sorted(rows, key=lambda r: (int(r.get("trial", 0)), str(r["question_id"])))


def git_sha(start: Path | None = None) -> str | None:
    """The commit of the source tree this package was imported from, or None outside a checkout."""
    where = Path(start) if start is not None else Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=where, capture_output=True, text=True, timeout=5, check=False
        )
    except (OSError, subprocess.SubprocessError):
        return None
    sha = out.stdout.strip()
    return sha if out.returncode == 0 and re.fullmatch(r"[0-9a-f]{40}", sha) else None


def utc_now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def first_difference(a: Any, b: Any, prefix: str = "") -> str | None:
    """A short description of the first place two JSON values differ, None when equal."""
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        for k in sorted(set(a) | set(b), key=str):
            if k not in a or k not in b:
                return f"{prefix}{k} only in {'the saved run' if k in a else 'this command'}"
            d = first_difference(a[k], b[k], f"{prefix}{k}.")
            if d:
                return d
        return None
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            d = first_difference(x, y, f"{prefix}{i}.")
            if d:
                return d
        return None
    if a != b:
        return f"{prefix.rstrip('.')}: saved {a!r}, now {b!r}"
    return None


def read_json_object(path: Path, what: str = "JSON file") -> dict[str, Any]:
    """The JSON object in ``path``; DataFormatError naming ``what`` when it cannot be read or is
    not an object."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise DataFormatError(f"unreadable {what} ({e})", str(path)) from e
    if not isinstance(data, dict):
        raise DataFormatError(f"{what} is not a JSON object", str(path))
    return data


def read_config(out_dir: Path) -> dict[str, Any] | None:
    """The config.json of a run directory (None when there is none); DataFormatError when it
    cannot be read or is not a JSON object."""
    cfg_path = Path(out_dir) / CONFIG_JSON
    return read_json_object(cfg_path, "run config") if cfg_path.exists() else None


def prepare(
    out_dir: Path,
    run_config: Mapping[str, Any],
    force: bool = False,
    must_exist: bool = False,
    keep_errors: bool = False,
    wanted: Collection[tuple[str, int]] | None = None,
    complete: ConfigCompleter | None = None,
) -> list[dict[str, Any]]:
    """Create or reopen a run directory; return the rows already finished there.

    ``run_config`` is what config.json will hold (it must have the ``IDENTITY_KEYS``). An existing
    run with a different benchmark or config is refused with ``ConfigError`` unless ``force``.
    ``force`` always starts the run over, with the same configuration too: the old results.jsonl,
    retried.jsonl and episodes/ are moved aside (``results.<time>.jsonl``, ...), and a warning
    (logged, so on stderr and in run.log) says what was moved where. A saved config.json that
    lacks config fields which are at their defaults now (``complete``, see ``resume_difference``)
    resumes, and config.json is rewritten with them; run.log records the upgrade.
    ``must_exist`` (``--resume``) refuses a directory that holds no run. Rows of episodes that
    ended in error are taken out of results.jsonl (kept in retried.jsonl) so that they run again,
    unless ``keep_errors``; with ``wanted`` (the (question_id, trial) pairs this command runs),
    only theirs (another shard's failures stay until that shard is rerun).
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError(f"--out {out_dir} is a file, not a run directory")
    cfg_path = out_dir / CONFIG_JSON
    res_path = out_dir / RESULTS_JSONL
    if must_exist and not cfg_path.exists():
        raise ConfigError(f"nothing to resume: {out_dir} has no {CONFIG_JSON}")
    rows: list[dict[str, Any]] = []
    saved = read_config(out_dir)
    if saved is not None:
        diff, added = resume_difference(saved, run_config, complete)
        if diff and not force:
            raise ConfigError(
                f"{out_dir} holds a run with a different configuration ({diff}); rerun the same "
                "command to resume it, choose another --out, or pass --force to start over"
            )
        if force:
            move_aside(out_dir, "another configuration" if diff else "--force")
        else:
            if added:
                log.info(
                    "%s: config.json was written before the config field(s) %s existed; they are at "
                    "their defaults now, so the run resumes and config.json records them",
                    out_dir,
                    ", ".join(added),
                )
            rows = dedupe(read_results(res_path, repair=True))
            def retried(r: Mapping[str, Any]) -> bool:
                return bool(r.get("error")) and (wanted is None or row_key(r) in wanted)

            if not keep_errors and any(retried(r) for r in rows):
                failed = [r for r in rows if retried(r)]
                rows = [r for r in rows if not retried(r)]
                with open(out_dir / RETRIED_JSONL, "a", encoding="utf-8") as f:
                    f.writelines(dumps_row(r) + "\n" for r in failed)
                rewrite_results(res_path, rows)
            run_config = {
                **run_config,
                "created_utc": saved.get("created_utc", run_config.get("created_utc")),
            }
    out_dir.mkdir(parents=True, exist_ok=True)
    for stale in out_dir.glob(f"{RESULTS_JSONL}.*.tmp"):  # a rewrite killed before its rename
        stale.unlink(missing_ok=True)
    write_json_atomic(cfg_path, dict(run_config))
    # Episode folders are built under a temporary name; a killed run leaves its temporaries behind.
    episodes = out_dir / EPISODES_DIR
    for stale in [*episodes.glob(".*.tmp-*"), *episodes.glob("*/.*.tmp-*")]:
        shutil.rmtree(stale, ignore_errors=True)
    return rows


def move_aside(out_dir: Path, why: str) -> list[tuple[str, str]]:
    """Rename a run's results.jsonl, retried.jsonl and episodes/ to ``results.<time>.jsonl``,
    ``retried.<time>.jsonl`` and ``episodes.<time>/`` (a suffix -2, -3, ... when that name is taken)
    and log a warning naming them; the (old, new) names moved."""
    stamp = utc_now().replace(":", "").replace("-", "")
    moved = []
    for name in (RESULTS_JSONL, RETRIED_JSONL, EPISODES_DIR):
        src = out_dir / name
        if not src.exists():
            continue
        stem, dot, ext = name.partition(".")
        n = 1
        while True:
            tag = stamp if n == 1 else f"{stamp}-{n}"
            dst = out_dir / (f"{stem}.{tag}.{ext}" if dot else f"{stem}.{tag}")
            if not dst.exists():
                break
            n += 1
        src.rename(dst)
        moved.append((name, dst.name))
    if moved:
        log.warning(
            "%s: starting over (%s): moved aside %s",
            out_dir,
            why,
            ", ".join(f"{a} -> {b}" for a, b in moved),
        )
    return moved


def rewrite_results(path: Path, rows: Iterable[Mapping[str, Any]]) -> None:
    """Replace results.jsonl by ``rows`` (a temporary file and a rename)."""
    write_text_atomic(path, "".join(dumps_row(r) + "\n" for r in rows))


class RunLock:
    """An advisory lock (``fcntl.flock``) on a run directory's .lock file, held while a command
    writes the run; the file holds the holder's pid. A second holder is refused with
    ``ConfigError`` naming that pid. The lock goes with the process (a killed run holds none)."""

    def __init__(self, out_dir: Path):
        self.path = Path(out_dir) / LOCK_FILE
        self._fd: int | None = None

    def acquire(self) -> RunLock:
        try:
            import fcntl
        except ImportError:  # no advisory locks on this platform: run unlocked
            return self
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            os.close(fd)
            if e.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise
            try:
                holder = self.path.read_text(encoding="utf-8").strip() or "unknown"
            except OSError:
                holder = "unknown"
            raise ConfigError(
                f"{self.path.parent} is in use by another fasteqa run (pid {holder}); wait for it "
                "to finish or choose another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        os.fsync(fd)
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            import fcntl

            with contextlib.suppress(OSError):
                os.ftruncate(self._fd, 0)
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def _jsonable(obj: Any) -> Any:
    return json.loads(json.dumps(obj, default=json_default))
