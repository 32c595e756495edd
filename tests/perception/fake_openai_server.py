"""A local HTTP server speaking the chat-completions protocol, for the openai backend's tests only.

Threaded ``http.server`` on 127.0.0.1, port 0. Replies are scripted: ``push(Reply(...))`` queues
them in order; when the queue is empty ``default(body)`` answers. Every request body and its
headers are recorded in ``requests`` so tests can count retries and inspect what was sent.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer


@dataclass
class Reply:
    """One scripted answer. ``status`` != 200 sends an OpenAI-style error body instead.

    top_logprobs: for the first generated token, {token: probability}; sent only when the request
    asked for logprobs and ``send_logprobs`` is set."""

    content: str = "Yes"
    status: int = 200
    top_logprobs: dict[str, float] | None = None
    send_logprobs: bool = True
    sleep_s: float = 0.0
    error_message: str = "scripted error"
    headers: dict[str, str] = field(default_factory=dict)
    refusal: str | None = None
    prompt_tokens: int = 11
    completion_tokens: int = 3
    positions: list[dict[str, float]] | None = None
    """Per generated token, {token: probability} (the first is the one chosen); sent instead of
    ``top_logprobs`` when the request asked for logprobs."""
    timings: dict[str, float] | None = None
    """llama.cpp's ``timings`` object, sent beside ``usage`` when set."""


@dataclass
class Recorded:
    path: str
    headers: dict[str, str]
    body: dict


class FakeChatServer:
    """Start with ``FakeChatServer()``; ``url`` is the base URL (``http://127.0.0.1:PORT/v1``)."""

    def __init__(self, default: Callable[[dict], Reply] | None = None):
        self.requests: list[Recorded] = []
        self.queue: deque[Reply] = deque()
        self.default = default or (lambda body: Reply())
        self.reject_response_format = False
        self.reject_json_schema = False
        self.reject_logprobs = False
        self.served_model: str | None = None  # the id replies name; None = the requested model
        self._lock = threading.Lock()
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, format, *args):  # keep test output quiet
                pass

            def do_POST(self):
                length = int(self.headers.get("Content-Length", 0))
                body = json.loads(self.rfile.read(length) or b"{}")
                server._handle(self, body)

        self._httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self._httpd.daemon_threads = True
        self._thread = threading.Thread(target=self._httpd.serve_forever, args=(0.05,), daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self._httpd.server_address[1]}/v1"

    def push(self, *replies: Reply) -> None:
        with self._lock:
            self.queue.extend(replies)

    def close(self) -> None:
        self._httpd.shutdown()
        self._httpd.server_close()

    # ------------------------------------------------------------------ protocol

    def _handle(self, handler: BaseHTTPRequestHandler, body: dict) -> None:
        with self._lock:
            self.requests.append(
                Recorded(handler.path, {k.lower(): v for k, v in handler.headers.items()}, body)
            )
        if not handler.path.endswith("/chat/completions"):
            return self._send(
                handler, 404, {"error": {"message": "not found", "type": "invalid_request_error"}}
            )
        if self.reject_response_format and "response_format" in body:
            return self._send(handler, 400, _error("response_format is not supported by this server"))
        if self.reject_json_schema and (body.get("response_format") or {}).get("type") == "json_schema":
            return self._send(handler, 400, _error("'response_format.type' json_schema is not supported"))
        if self.reject_logprobs and body.get("logprobs"):
            return self._send(handler, 400, _error("logprobs are not supported by this server"))
        with self._lock:
            reply = self.queue.popleft() if self.queue else None
        if reply is None:
            reply = self.default(body)
        if reply.sleep_s:
            time.sleep(reply.sleep_s)
        if reply.status != 200:
            return self._send(handler, reply.status, _error(reply.error_message), reply.headers)
        logprobs = None
        if body.get("logprobs") and reply.positions and reply.send_logprobs:
            n = int(body.get("top_logprobs") or 1)
            logprobs = {"content": [_position(alts, n) for alts in reply.positions]}
        elif body.get("logprobs") and reply.top_logprobs and reply.send_logprobs:
            n = int(body.get("top_logprobs") or 1)
            alts = sorted(reply.top_logprobs.items(), key=lambda kv: -kv[1])[:n]
            chosen = alts[0][0]
            logprobs = {
                "content": [
                    {
                        "token": chosen,
                        "logprob": math.log(alts[0][1]),
                        "bytes": list(chosen.encode()),
                        "top_logprobs": [
                            {"token": t, "logprob": math.log(p), "bytes": list(t.encode())} for t, p in alts
                        ],
                    }
                ]
            }
        payload = {
            "id": f"chatcmpl-{len(self.requests)}",
            "object": "chat.completion",
            "created": 1700000000,
            "model": self.served_model or body.get("model", "fake"),
            "system_fingerprint": "fp-fake",
            "choices": [
                {
                    "index": 0,
                    "message": {"role": "assistant", "content": reply.content, "refusal": reply.refusal},
                    "logprobs": logprobs,
                    "finish_reason": "stop",
                }
            ],
            "usage": {
                "prompt_tokens": reply.prompt_tokens,
                "completion_tokens": reply.completion_tokens,
                "total_tokens": reply.prompt_tokens + reply.completion_tokens,
            },
        }
        if reply.timings is not None:
            payload["timings"] = reply.timings
        self._send(handler, 200, payload, reply.headers)

    @staticmethod
    def _send(
        handler: BaseHTTPRequestHandler, status: int, payload: dict, headers: dict | None = None
    ) -> None:
        data = json.dumps(payload).encode()
        try:
            handler.send_response(status)
            handler.send_header("Content-Type", "application/json")
            handler.send_header("Content-Length", str(len(data)))
            for k, v in (headers or {}).items():
                handler.send_header(k, v)
            handler.end_headers()
            handler.wfile.write(data)
        except (BrokenPipeError, ConnectionResetError):
            pass  # the client gave up (timeout tests)


def _position(alternatives: dict[str, float], n: int) -> dict:
    """One token of a logprobs ``content`` list: the first alternative is the one chosen."""
    chosen, p = next(iter(alternatives.items()))
    top = list(alternatives.items())[:n]
    return {
        "token": chosen,
        "logprob": math.log(p),
        "bytes": list(chosen.encode()),
        "top_logprobs": [{"token": t, "logprob": math.log(q), "bytes": list(t.encode())} for t, q in top],
    }


def _error(message: str) -> dict:
    return {"error": {"message": message, "type": "invalid_request_error", "param": None, "code": None}}
