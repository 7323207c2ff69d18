"""A scriptable misbehaving OpenAI-compatible server on 127.0.0.1 for the client's failure tests."""

from __future__ import annotations

import json
import socket
import threading
import time
from collections import deque

import pytest


class FakeOpenAIServer:
    """Each connection takes the next behaviour from `script` (then `default`):

    ok, chat_ok, no_usage, 500, 429, 400, garbage (200 + not JSON), json_list (200 + a JSON
    list), no_choices, bytes (not HTTP), close (hang up at once), silent (never answers),
    trickle (headers, then one byte every 0.3 s)."""

    def __init__(self) -> None:
        self.script: deque[str] = deque()
        self.default = "ok"
        self.bodies: list[dict] = []
        self.connections = 0
        self._stop = threading.Event()
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind(("127.0.0.1", 0))
        self._sock.listen(16)
        self._sock.settimeout(0.2)
        self.port = self._sock.getsockname()[1]
        self.base_url = f"http://127.0.0.1:{self.port}/v1"
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self._sock.close()

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self._sock.accept()
            except (TimeoutError, OSError):
                continue
            self.connections += 1
            behaviour = self.script.popleft() if self.script else self.default
            threading.Thread(target=self._handle, args=(conn, behaviour), daemon=True).start()

    def _handle(self, conn: socket.socket, behaviour: str) -> None:
        with conn:
            conn.settimeout(5)
            try:
                body = _read_request(conn)
            except OSError:
                return
            if body:
                try:
                    self.bodies.append(json.loads(body))
                except ValueError:
                    pass
            if behaviour == "silent":
                self._stop.wait(30)
                return
            if behaviour == "close":
                return
            if behaviour == "bytes":
                conn.sendall(b"\x00\xff\xfe this is not HTTP\r\n\r\n")
                return
            if behaviour == "trickle":
                conn.sendall(b"HTTP/1.1 200 OK\r\nContent-Type: application/json\r\nContent-Length: 1000\r\n\r\n")
                for _ in range(100):
                    if self._stop.wait(0.3):
                        return
                    try:
                        conn.sendall(b" ")
                    except OSError:
                        return
                return
            status, payload = _canned(behaviour)
            data = payload.encode()
            head = (
                f"HTTP/1.1 {status} X\r\nContent-Type: application/json\r\nContent-Length: {len(data)}\r\n"
                "Connection: close\r\n\r\n"
            )
            try:
                conn.sendall(head.encode() + data)
            except OSError:
                pass


def _canned(behaviour: str) -> tuple[int, str]:
    usage = {"prompt_tokens": 7, "completion_tokens": 3, "total_tokens": 10}
    if behaviour == "ok":
        return 200, json.dumps({"choices": [{"text": " 42\n\nQuestion: more", "finish_reason": "stop"}], "usage": usage})
    if behaviour == "chat_ok":
        msg = {"role": "assistant", "content": "hello"}
        return 200, json.dumps({"choices": [{"message": msg, "finish_reason": "stop"}], "usage": usage})
    if behaviour == "no_usage":
        return 200, json.dumps({"choices": [{"text": "x", "finish_reason": "length"}]})
    if behaviour == "models":
        return 200, json.dumps({"data": [{"id": "fake-model"}]})
    if behaviour == "500":
        return 500, '{"error": "boom"}'
    if behaviour == "429":
        return 429, '{"error": "slow down"}'
    if behaviour == "400":
        return 400, '{"error": "no such model"}'
    if behaviour == "garbage":
        return 200, "<html>this is not json</html>"
    if behaviour == "json_list":
        return 200, "[1, 2, 3]"
    if behaviour == "no_choices":
        return 200, '{"id": "x", "object": "text_completion"}'
    raise ValueError(behaviour)


def _read_request(conn: socket.socket) -> bytes:
    buf = b""
    while b"\r\n\r\n" not in buf:
        chunk = conn.recv(65536)
        if not chunk:
            return b""
        buf += chunk
    head, _, rest = buf.partition(b"\r\n\r\n")
    length = 0
    for line in head.split(b"\r\n")[1:]:
        name, _, value = line.partition(b":")
        if name.strip().lower() == b"content-length":
            length = int(value.strip())
    while len(rest) < length:
        chunk = conn.recv(65536)
        if not chunk:
            break
        rest += chunk
    return rest


@pytest.fixture
def fake_server():
    server = FakeOpenAIServer()
    yield server
    server.close()


@pytest.fixture
def stopwatch():
    class Watch:
        def __enter__(self):
            self.start = time.monotonic()
            return self

        def __exit__(self, *exc):
            self.elapsed = time.monotonic() - self.start

    return Watch
