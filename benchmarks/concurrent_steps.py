"""Model time of an agent step: the per-step requests concurrent vs one after another.

Per step the agent sends room classification, target relevance and question relevance, three
independent requests (``fasteqa.perception.shared.concurrent.sense_view``). This benchmark serves them
from a local OpenAI-compatible server that answers every request after a fixed delay, and times
the step's model calls on real procedural views with ``perception.openai.max_concurrency`` 1
(sequential) and the default (concurrent). Room classification and question relevance go to the
``openai`` backend; target relevance, which a chat model does not serve, goes to a stand-in that
sends its own request to the same server (the place of a remote CLIP service). It prints both
times, their ratio, and whether the outputs are identical.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/concurrent_steps.py --delay-ms 300 --steps 5
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from fasteqa.perception.base import Perception  # noqa: E402
from fasteqa.perception.openai.backend import OpenAIBackend, OpenAIConfig  # noqa: E402
from fasteqa.perception.semantic.backend import SemanticBackend  # noqa: E402
from fasteqa.perception.shared.concurrent import sense_view  # noqa: E402
from fasteqa.sim.procedural import ProceduralSimulator  # noqa: E402

VOCAB = ("kitchen", "bedroom", "living room", "bathroom", "hallway")


def serve(delay_s: float) -> ThreadingHTTPServer:
    """A chat-completions server answering after ``delay_s``: JSON rooms, or "Yes" with logprobs."""

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, format, *args):
            pass

        def do_POST(self):
            body = json.loads(self.rfile.read(int(self.headers.get("Content-Length", 0))) or b"{}")
            time.sleep(delay_s)
            content = json.dumps({"rooms": ["kitchen"]}) if body.get("response_format") else "Yes"
            logprobs = None
            if body.get("logprobs"):
                alts = [{"token": "Yes", "logprob": -0.2, "bytes": None}, {"token": "No", "logprob": -1.7}]
                logprobs = {"content": [{"token": "Yes", "logprob": -0.2, "top_logprobs": alts}]}
            payload = {
                "id": "bench",
                "object": "chat.completion",
                "created": 0,
                "model": "delay-server",
                "choices": [
                    {"index": 0, "message": {"role": "assistant", "content": content}, "logprobs": logprobs,
                     "finish_reason": "stop"}
                ],
                "usage": {"prompt_tokens": 10, "completion_tokens": 2, "total_tokens": 12},
            }  # fmt: skip
            data = json.dumps(payload).encode()
            self.send_response(200)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)

    httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    httpd.daemon_threads = True
    threading.Thread(target=httpd.serve_forever, args=(0.05,), daemon=True).start()
    return httpd


class RemoteScorer:
    """Target relevance from one request per step to the same server (a remote scorer's latency)."""

    def __init__(self, client: OpenAIBackend):
        self.client = client
        self.max_concurrency = client.max_concurrency

    def score(self, obs, targets):
        content, hashes = self.client._content("score: " + "; ".join(targets), [obs.rgb])
        self.client.chat("target_relevance", [{"role": "user", "content": content}], hashes, max_tokens=2)
        return [0.5 for _ in targets]


def run(url: str, views, max_concurrency: int) -> tuple[list, list[float]]:
    cfg = OpenAIConfig(model="bench", base_url=url, max_concurrency=max_concurrency)
    oa = OpenAIBackend(cfg)
    local = SemanticBackend()
    p = Perception(oa, oa, RemoteScorer(oa), oa, local, local)
    outs, times = [], []
    for obs in views:
        t0 = time.perf_counter()
        outs.append(sense_view(p, obs, VOCAB, ["sofa", "lamp"], "Is the sofa red?"))
        times.append(time.perf_counter() - t0)
    return outs, times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--delay-ms", type=float, default=300.0, help="the server's delay per request")
    ap.add_argument("--steps", type=int, default=5, help="views (steps) timed per setting")
    args = ap.parse_args()

    os.environ.setdefault("OPENAI_API_KEY", "no-key")
    httpd = serve(args.delay_ms / 1000.0)
    url = f"http://127.0.0.1:{httpd.server_address[1]}/v1"
    with ProceduralSimulator(1000, assets="primitive") as sim:  # 640 x 480 views
        views = [sim.observe()] + [sim.turn(0.5) for _ in range(args.steps - 1)]
    run(url, views[:1], 4)  # warm-up: client creation, connection
    seq_out, seq_t = run(url, views, 1)
    con_out, con_t = run(url, views, OpenAIConfig().max_concurrency)
    seq_m, con_m = statistics.median(seq_t), statistics.median(con_t)
    print(f"server delay {args.delay_ms:.0f} ms per request, 3 requests per step, {args.steps} steps")
    print(f"sequential  median {seq_m * 1000:7.1f} ms per step")
    print(f"concurrent  median {con_m * 1000:7.1f} ms per step")
    print(f"ratio concurrent / sequential: {con_m / seq_m:.2f}")
    print(f"outputs identical: {seq_out == con_out}")
    httpd.shutdown()


if __name__ == "__main__":
    main()
