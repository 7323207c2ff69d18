"""Pytest plugin: one embedded LLM for the whole test run (loaded from tests/conftest.py by
`pytest_plugins = ["tests.llm_fixtures"]`).

Fixtures:
    embedded_llm_server  session: the llama-cpp-python server with Gemma 3 270M on 127.0.0.1,
                         started once on first use and stopped at the end of the run. With
                         EXEMPLAR_TEST_LLM_BASE_URL set, that endpoint is used instead
                         (_MODEL and _DIALECT name its model and dialect).
    llm                  a fresh `LLM` on that server (in-memory cache and accounting, so each
                         test sees its own counts).
    embedded_llm_env     sets EXEMPLAR_LLM_BASE_URL / _MODEL / _DIALECT to the shared server for
                         one test, so an app or worker built from settings uses it instead of
                         starting a model of its own.
    fake_llm_server      a scriptable misbehaving OpenAI-compatible server on 127.0.0.1 (500,
                         429, garbage, silence, trickle, ...; see FakeOpenAIServer) for testing
                         code against LLM failures without a model.

Importing this plugin sets EXEMPLAR_LLM_START=lazy (unless already set): an app created in a
test starts no LLM until a request needs one.
"""

from __future__ import annotations

import json
import os
import socket
import threading
from collections import deque
from dataclasses import dataclass

import pytest

from app.llm import LLM, EmbeddedServer, MemoryLLMStore, OpenAICompatClient

os.environ.setdefault("EXEMPLAR_LLM_START", "lazy")


@dataclass(frozen=True)
class LLMEndpoint:
    base_url: str
    model: str
    dialect: str


@pytest.fixture(scope="session")
def embedded_llm_server():
    external = os.environ.get("EXEMPLAR_TEST_LLM_BASE_URL")
    if external:
        yield LLMEndpoint(external, os.environ.get("EXEMPLAR_TEST_LLM_MODEL", ""),
                          os.environ.get("EXEMPLAR_TEST_LLM_DIALECT", "openai"))
        return
    try:
        import llama_cpp  # noqa: F401
    except ImportError:
        if os.environ.get("CI"):
            pytest.fail("llama-cpp-python[server] is not installed, and CI must test the embedded LLM")
        pytest.skip("llama-cpp-python[server] is not installed: no embedded LLM")
    server = EmbeddedServer(startup_timeout_s=180)
    server.start()
    try:
        yield LLMEndpoint(server.base_url, server.model, "llama_cpp")
    finally:
        server.stop()


@pytest.fixture
def llm(embedded_llm_server):
    client = OpenAICompatClient(embedded_llm_server.base_url, timeout_s=120, max_concurrency=1, retries=1)
    instance = LLM(client, model=embedded_llm_server.model, store=MemoryLLMStore(),
                   dialect=embedded_llm_server.dialect)  # fmt: skip
    yield instance
    instance.close()


@pytest.fixture
def embedded_llm_env(embedded_llm_server, monkeypatch):
    monkeypatch.setenv("EXEMPLAR_LLM_BASE_URL", embedded_llm_server.base_url)
    monkeypatch.setenv("EXEMPLAR_LLM_MODEL", embedded_llm_server.model)
    monkeypatch.setenv("EXEMPLAR_LLM_DIALECT", embedded_llm_server.dialect)
    try:
        from app.config import get_settings

        get_settings.cache_clear()
        yield embedded_llm_server
        get_settings.cache_clear()
    except ImportError:
        yield embedded_llm_server


@pytest.fixture
def fake_llm_server():
    server = FakeOpenAIServer()
    yield server
    server.close()


class FakeOpenAIServer:
    """Each connection takes the next behaviour from `script` (then `default`):

    ok, chat_ok, no_usage, 500, 429, 400, garbage (200 + not JSON), json_list (200 + a JSON
    list), no_choices, bytes (not HTTP), close (hang up at once), silent (never answers),
    trickle (headers, then one byte every 0.3 s); or `reply(text)`'s entry: a completion with
    that text, its usage counted in words of the request's prompt and of the text."""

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

    def reply(self, *texts: str) -> None:
        """Script the next completions' texts, one per request, in order."""
        self.script.extend(("text", text) for text in texts)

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
            if isinstance(behaviour, tuple):
                status, payload = _text_reply(behaviour[1], self.bodies[-1] if body else {})
            else:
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


def _text_reply(text: str, request: dict) -> tuple[int, str]:
    prompt = request.get("prompt") or " ".join(m.get("content", "") for m in request.get("messages") or [])
    usage = {"prompt_tokens": len(str(prompt).split()), "completion_tokens": len(text.split())}
    usage["total_tokens"] = usage["prompt_tokens"] + usage["completion_tokens"]
    return 200, json.dumps({"choices": [{"text": text, "finish_reason": "stop"}], "usage": usage})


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
