"""A fault-injecting OpenAI-compatible chat-completions server on 127.0.0.1, for tests only.

``FaultServer(mode)`` starts it on a free port (``url`` ends in ``/v1``); ``mode`` may be changed
while it runs. Modes:

- ``healthy``: a reply every role can read (JSON for JSON-mode requests, else a text that ends in
  "Stop: yes", "Answer: A" and "Score: 5");
- ``429``: HTTP 429 with ``Retry-After: <retry_after>``;
- ``500``: HTTP 500 with an OpenAI-style error body;
- ``hang``: no reply for ``hang_s`` seconds (the client times out first);
- ``malformed``: a JSON body cut short;
- ``html``: a 200 proxy page in HTML;
- ``empty``: a completion with no choices;
- ``refusal``: a completion whose message is a refusal;
- ``echo``: HTTP 500 whose error message echoes the request's bearer token (the API key), as
  some gateways do.

``fail_times``: when set, the fault of ``mode`` is served that many times, then ``healthy``.
``requests`` counts what was received; ``keys`` records every bearer token seen.
"""

from __future__ import annotations

import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

MODES = ("healthy", "429", "500", "hang", "malformed", "html", "empty", "refusal", "echo")

PARSER_JSON = {"targets": ["sofa"], "rooms": ["living room"], "question_type": "identification"}
TEXT = "I looked at the views.\nStop: yes\nAnswer: A\nScore: 5"


def completion(
    content: str | None, refusal: str | None = None, n_choices: int = 1, model: str = "fault-model"
) -> dict:
    message = {"role": "assistant", "content": content, "refusal": refusal}
    return {
        "id": "chatcmpl-fault",
        "object": "chat.completion",
        "created": int(time.time()),
        "model": model,
        "choices": [
            {"index": 0, "message": message, "finish_reason": "stop", "logprobs": None}
            for _ in range(n_choices)
        ],
        "usage": {"prompt_tokens": 7, "completion_tokens": 3, "total_tokens": 10},
    }


class FaultServer:
    def __init__(self, mode: str = "healthy", retry_after: float = 0.1, hang_s: float = 30.0):
        self.mode = mode
        self.retry_after = retry_after
        self.hang_s = hang_s
        self.fail_times: int | None = None
        self.served_model = "fault-model"  # the id healthy replies name
        self.requests = 0
        self.keys: list[str] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        server = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, format, *args):
                pass

            def do_POST(self):
                length = int(self.headers.get("Content-Length", 0))
                raw = self.rfile.read(length) if length else b"{}"
                try:
                    body = json.loads(raw or b"{}")
                except ValueError:
                    body = {}
                token = (self.headers.get("Authorization") or "").removeprefix("Bearer ").strip()
                with server._lock:
                    server.requests += 1
                    server.keys.append(token)
                server._answer(self, body, token)

        self._httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self._httpd.daemon_threads = True
        self._thread = threading.Thread(target=self._httpd.serve_forever, args=(0.05,), daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self._httpd.server_address[1]}/v1"

    def close(self) -> None:
        self._stop.set()
        self._httpd.shutdown()
        self._httpd.server_close()

    def __enter__(self) -> FaultServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ replies

    def _answer(self, h: BaseHTTPRequestHandler, body: dict, token: str) -> None:
        with self._lock:
            mode = self.mode
            if self.fail_times is not None:
                if self.fail_times <= 0:
                    mode = "healthy"
                self.fail_times -= 1
        if mode == "healthy":
            json_mode = (body.get("response_format") or {}).get("type") in ("json_object", "json_schema")
            text = json.dumps(PARSER_JSON) if json_mode else TEXT
            self._send(h, 200, completion(text, model=self.served_model))
        elif mode == "429":
            err = {"error": {"message": "rate limited", "type": "rate_limit_error", "code": "rate_limit"}}
            self._send(h, 429, err, {"Retry-After": f"{self.retry_after:g}"})
        elif mode == "500":
            self._send(h, 500, {"error": {"message": "internal error", "type": "server_error"}})
        elif mode == "echo":
            msg = f"upstream rejected the request made with key {token}"
            self._send(h, 500, {"error": {"message": msg, "type": "server_error"}})
        elif mode == "hang":
            self._stop.wait(self.hang_s)
            self._send(h, 200, completion(TEXT))
        elif mode == "malformed":
            self._raw(h, 200, b'{"id": "x", "choices": [{"message": {"content": "Ans', "application/json")
        elif mode == "html":
            self._raw(h, 200, b"<html><body><h1>502 Bad Gateway</h1></body></html>", "text/html")
        elif mode == "empty":
            self._send(h, 200, completion(TEXT, n_choices=0))
        elif mode == "refusal":
            self._send(h, 200, completion(None, refusal="I'm sorry, but I can't help with that."))
        else:
            raise ValueError(f"unknown mode {mode!r}; valid: {', '.join(MODES)}")

    def _send(self, h: BaseHTTPRequestHandler, status: int, obj: dict, headers: dict | None = None) -> None:
        self._raw(h, status, json.dumps(obj).encode(), "application/json", headers)

    @staticmethod
    def _raw(h, status: int, data: bytes, ctype: str, headers: dict | None = None) -> None:
        try:
            h.send_response(status)
            h.send_header("Content-Type", ctype)
            h.send_header("Content-Length", str(len(data)))
            for k, v in (headers or {}).items():
                h.send_header(k, v)
            h.end_headers()
            h.wfile.write(data)
        except OSError:
            pass  # the client gave up (timeout)
