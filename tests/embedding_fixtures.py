"""A fake OpenAI-compatible /v1/embeddings server on 127.0.0.1 for tests (no model).

Each text's vector is a deterministic function of the text (`fake_vector`), scaled by 3 so the
client must normalise it, and answers list the vectors in reverse order with their `index`, as
the API allows. `script` is a queue of behaviours for the next requests: "ok", "429", "500",
"slow" (answers after `slow_s`), "short" (one vector too few); then `default`.
"""

from __future__ import annotations

import hashlib
import json
import threading
import time
from collections import deque
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import numpy as np


def fake_vector(text: str, dim: int) -> np.ndarray:
    seed = int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little")
    vec = np.random.default_rng(seed).standard_normal(dim).astype(np.float32)
    return vec / np.linalg.norm(vec)


class FakeEmbeddingsServer:
    def __init__(self, *, dim: int = 8, model: str = "fake-embed", slow_s: float = 2.0) -> None:
        self.dim = dim
        self.model = model
        self.slow_s = slow_s
        self.script: deque[str] = deque()
        self.default = "ok"
        self.bodies: list[dict] = []
        self.lock = threading.Lock()
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args) -> None:
                pass

            def do_POST(self) -> None:
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                with server.lock:
                    server.bodies.append({"path": self.path, "auth": self.headers.get("Authorization"),
                                          **body})
                    behaviour = server.script.popleft() if server.script else server.default
                if self.path != "/v1/embeddings":
                    return self._send(404, {"error": "not found"})
                if behaviour in ("429", "500"):
                    return self._send(int(behaviour), {"error": behaviour})
                if behaviour == "slow":
                    time.sleep(server.slow_s)
                texts = body["input"]
                if behaviour == "short":
                    texts = texts[:-1]
                data = [{"object": "embedding", "index": i,
                         "embedding": (3 * fake_vector(t, server.dim)).tolist()}
                        for i, t in enumerate(texts)]
                self._send(200, {"object": "list", "model": body.get("model"),
                                 "data": list(reversed(data))})

            def _send(self, status: int, payload: dict) -> None:
                raw = json.dumps(payload).encode()
                try:
                    self.send_response(status)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(raw)))
                    self.end_headers()
                    self.wfile.write(raw)
                except OSError:
                    pass

        self._httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self._httpd.daemon_threads = True
        self.base_url = f"http://127.0.0.1:{self._httpd.server_address[1]}/v1"
        self._thread = threading.Thread(target=self._httpd.serve_forever, daemon=True)
        self._thread.start()

    def embedding_requests(self) -> list[dict]:
        with self.lock:
            return [b for b in self.bodies if b["path"] == "/v1/embeddings"]

    def close(self) -> None:
        self._httpd.shutdown()
        self._httpd.server_close()
