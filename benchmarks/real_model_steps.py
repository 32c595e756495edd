"""Model calls, tokens and seconds per step against a real llama.cpp server: the previous
defaults and the new settings on the same questions, in the same run (issue 23).

A text-only model (``perception.openai.vision=false``) serves every role it can; the captions come
from the learned perception network (``perception.captioner=learned``), so no role is an oracle.
The server is started in a child process with ``xllamacpp`` on 127.0.0.1 (a free port, an API key
of its own), unless ``--base-url`` names one already running. Both settings run the same
multiple-choice questions of held-out procedural houses; per setting the script prints the
episodes, SR, counted steps, and per counted step the model calls, prompt tokens, completion
tokens and model seconds (the perception and reasoning stages: every request, the parse and the
final answer included), then the ratio new / previous of each.

    FASTEQA_TEST_GGUF=qwen2.5-coder-1.5b-instruct-q4_k_m.gguf \\
        .venv/bin/python benchmarks/real_model_steps.py --questions 4 --max-steps 12 --out runs/steps

Skipped (exit 0, with the reason) unless ``FASTEQA_TEST_GGUF`` names a GGUF file and ``xllamacpp``
imports, or ``--base-url`` is given. ``--previous KEY=VALUE`` / ``--new KEY=VALUE`` (repeatable)
replace a setting's overrides; ``--set KEY=VALUE`` applies to both.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

PREVIOUS = {
    # the defaults before issue 23: an unreadable decision is "continue" / an empty answer, one
    # timeout for every request (raised so that the episodes finish on a slow CPU)
    "perception.openai.readable_decisions": "false",
    "perception.openai.derive_timeouts": "false",
    "perception.openai.timeout_s": "600",
}
NEW = {
    "perception.openai.joint_view": "true",
    "perception.openai.stop_max_tokens": "128",
    "perception.prompt_set": "static-first",
    "agent.stop_skip_unchanged": "true",
    "agent.stop_guard_min_score": "0.5",
}
KEY_ENV = "FASTEQA_BENCH_SERVER_KEY"
SERVE = """
import sys, time, xllamacpp
p = xllamacpp.CommonParams()
p.model.path = sys.argv[1]
p.port = int(sys.argv[2])
p.n_ctx = int(sys.argv[5])
p.n_parallel = 1
p.cpuparams.n_threads = int(sys.argv[6])
p.model_alias = {sys.argv[3]}  # a set of names in xllamacpp
p.api_keys = [sys.argv[4]]
server = xllamacpp.Server(p)
while True:
    time.sleep(3600)
"""


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    gguf = args.gguf or os.environ.get("FASTEQA_TEST_GGUF")
    if args.base_url is None:
        reason = _skip_reason(gguf)
        if reason:
            print(f"skipped: {reason}")
            return 0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    bench = _questions(out, args.houses, args.seed, args.questions)
    settings = {"previous": {**PREVIOUS, **_pairs(args.previous)}, "new": {**NEW, **_pairs(args.new)}}
    if args.base_url is not None:
        key_env = args.api_key_env
        results = {name: _run(out / name, bench, args.base_url, args.model, key_env, args, over)
                   for name, over in settings.items()}  # fmt: skip
    else:
        key = f"sk-bench-{os.getpid()}-{int(time.time())}"
        os.environ[KEY_ENV] = key
        with _server(gguf, args.model, key, args.ctx, args.threads) as url:
            results = {name: _run(out / name, bench, url, args.model, KEY_ENV, args, over)
                       for name, over in settings.items()}  # fmt: skip
    _report(results, settings)
    return 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--gguf", help="the GGUF model file (default: $FASTEQA_TEST_GGUF)")
    p.add_argument("--base-url", help="an OpenAI-compatible server already running (no server is started)")
    p.add_argument("--model", default="fasteqa-bench-model", help="the model name (its alias)")
    p.add_argument("--api-key-env", default="OPENAI_API_KEY", help="key variable for --base-url")
    p.add_argument("--questions", type=int, default=2, help="multiple-choice questions (default 2)")
    p.add_argument("--houses", type=int, default=6, help="procedural houses to draw them from (default 6)")
    p.add_argument("--seed", type=int, default=9700, help="first house seed (default 9700, held out)")
    p.add_argument("--max-steps", type=int, default=8, help="agent.max_steps (default 8)")
    p.add_argument("--threads", type=int, default=2, help="server CPU threads (default 2)")
    p.add_argument("--ctx", type=int, default=4096, help="server context size (default 4096)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="an override for both")
    p.add_argument("--previous", action="append", default=[], metavar="KEY=VALUE", help="previous setting")
    p.add_argument("--new", action="append", default=[], metavar="KEY=VALUE", help="the new setting")
    p.add_argument("--out", default="runs/real-model-steps", help="a run directory per setting")
    return p


def _skip_reason(gguf: str | None) -> str | None:
    if not gguf:
        return "FASTEQA_TEST_GGUF is not set (path of a GGUF model for llama.cpp), and no --base-url"
    if not Path(gguf).is_file():
        return f"FASTEQA_TEST_GGUF={gguf!r} is not a file"
    try:
        import xllamacpp  # noqa: F401
    except ImportError:
        return "xllamacpp is not installed: pip install xllamacpp"
    return None


def _pairs(items: list[str]) -> dict[str, str]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"expected KEY=VALUE, got {item!r}")
        out[key] = value
    return out


def _questions(out: Path, houses: int, seed: int, n: int) -> Path:
    """The first ``n`` multiple-choice questions of ``houses`` procedural houses from ``seed``."""
    from fasteqa.cli import main as fasteqa

    every = out / "generated.jsonl"
    if not every.exists():
        argv = ["bench", "generate", "--houses", str(houses), "--seed", str(seed), "--out", str(every)]
        if fasteqa([*argv, "--quiet"]) != 0:
            raise SystemExit("fasteqa bench generate failed")
    rows = [json.loads(line) for line in every.read_text().splitlines() if line.strip()]
    chosen = [r for r in rows if r.get("choices")][:n]
    bench = out / "questions.jsonl"
    bench.write_text("".join(json.dumps(r) + "\n" for r in chosen))
    print(f"{len(chosen)} multiple-choice questions of houses {seed}..{seed + houses - 1}: {bench}")
    return bench


class _server:
    """The llama.cpp server in a child process; its base URL while entered."""

    def __init__(self, gguf: str, alias: str, key: str, ctx: int, threads: int):
        self.args = (gguf, alias, key, ctx, threads)

    def __enter__(self) -> str:
        gguf, alias, key, ctx, threads = self.args
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = int(s.getsockname()[1])
        cmd = [sys.executable, "-c", SERVE, gguf, str(port), alias, key, str(ctx), str(threads)]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        url = f"http://127.0.0.1:{port}/v1"
        request = urllib.request.Request(f"{url}/models", headers={"Authorization": f"Bearer {key}"})
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise SystemExit(f"the llama.cpp server exited with {self.proc.returncode}")
            try:
                with urllib.request.urlopen(request, timeout=5) as r:
                    if json.loads(r.read())["data"]:
                        print(f"llama.cpp server ready at {url}")
                        return url
            except (OSError, ValueError, KeyError):
                pass
            time.sleep(2)
        self.__exit__()
        raise SystemExit(f"the llama.cpp server did not answer at {url} within 300 s")

    def __exit__(self, *exc) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def _run(
    out: Path, bench: Path, url: str, model: str, key_env: str, args, over: dict[str, str]
) -> list[dict]:
    """One setting over the questions (resumable); its rows."""
    from fasteqa.cli import main as fasteqa

    sets = {
        "perception.openai.vision": "false",
        "perception.captioner": "learned",
        "perception.openai.base_url": url,
        "perception.openai.model": model,
        "perception.openai.api_key_env": key_env,
        "perception.openai.max_concurrency": "1",  # one server slot
        "agent.max_steps": str(args.max_steps),
        **_pairs(args.set),
        **over,
    }
    argv = ["eval", "--benchmark", str(bench), "--out", str(out), "--perception", "openai", "--no-record"]
    for k, v in sets.items():
        argv += ["--set", f"{k}={v}"]
    print(f"\n== {out.name}: {' '.join(f'{k}={v}' for k, v in over.items())}")
    code = fasteqa(argv)
    if code not in (0, 1):  # 1: some episode failed (its row says why)
        raise SystemExit(f"fasteqa eval exited with {code}")
    return [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines() if line.strip()]


def _figures(rows: list[dict]) -> dict[str, float]:
    ok = [r for r in rows if not r.get("error")]
    steps = sum(r["steps"] for r in ok) or 1
    calls = sum(sum(r["model_calls"].values()) for r in ok)
    prompt = sum(r["tokens"]["prompt"] for r in ok)
    completion = sum(r["tokens"]["completion"] for r in ok)
    model_s = sum(r["step_time_s"]["perception"] + r["step_time_s"]["reasoning"] for r in ok)
    return {
        "episodes": len(rows),
        "errors": len(rows) - len(ok),
        "empty": sum(1 for r in ok if not r.get("prediction")),
        "sr": 100.0 * sum(bool(r.get("correct")) for r in ok) / max(len(rows), 1),
        "steps": steps,
        "calls/step": calls / steps,
        "prompt tok/step": prompt / steps,
        "completion tok/step": completion / steps,
        "model s/step": model_s / steps,
    }


def _report(results: dict[str, list[dict]], settings: dict[str, dict[str, str]]) -> None:
    figs = {name: _figures(rows) for name, rows in results.items()}
    cols = ["episodes", "errors", "empty", "sr", "steps", "calls/step", "prompt tok/step",
            "completion tok/step", "model s/step"]  # fmt: skip
    print("\n| setting | " + " | ".join(cols) + " |")
    print("|---" * (len(cols) + 1) + "|")
    for name, f in figs.items():
        print(f"| {name} | " + " | ".join(_fmt(f[c]) for c in cols) + " |")
    prev, new = figs.get("previous"), figs.get("new")
    if prev and new:
        ratio = [c for c in cols[4:]]
        parts = ", ".join(f"{c} {new[c] / prev[c]:.2f}x" if prev[c] else f"{c} -" for c in ratio)
        print(f"\nnew / previous: {parts}")
        for name, rows in results.items():
            by_cat: dict[str, list[bool]] = {}
            for r in rows:
                by_cat.setdefault(r.get("category") or "?", []).append(bool(r.get("correct")))
            cats = ", ".join(f"{c} {sum(v)}/{len(v)}" for c, v in sorted(by_cat.items()))
            stops = sorted({str(r.get("stop_reason")) for r in rows})
            print(f"{name}: correct per category {cats}; stop reasons {', '.join(stops)}")


def _fmt(v: float) -> str:
    return f"{v:.0f}" if float(v).is_integer() else f"{v:.2f}"


if __name__ == "__main__":
    sys.exit(main())
