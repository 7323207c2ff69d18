"""Embeddings from any OpenAI-compatible `/v1/embeddings` endpoint (vLLM, llama.cpp's server,
OpenAI, Gemini's compatible API), behind the local encoder's interface.

Requests carry at most `batch_size` texts. The wire is this module's `EmbeddingsClient`: each
attempt within `timeout_s` (the answer read against the same deadline), and 429, 5xx,
connection errors and timeouts retried up to `retries` times with back-off and jitter (a 429's
Retry-After honoured up to 10 s); every failure is an `EmbeddingsUnavailable` (503). Vectors are
L2-normalised here (not every provider does) and kept in an in-memory LRU by text.

The cache is memory only, on purpose: every stored example's vectors are already in the
database (the write path embeds a text once), and the texts embedded at selection time are
cached with their other features by `app.selection.features.QueryFeatureCache`. What repeats
within a process is a question asked again, an import retried, a re-embed after a failed
attempt: an LRU covers those without a second copy of every vector in a table.

    emb = RemoteEmbedder("http://127.0.0.1:8080/v1", model="nomic-embed-text")
    emb.encode(["How many eggs?"]).shape
    # -> (1, 768)
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import random
import threading
import time
from collections import OrderedDict
from collections.abc import Iterable
from typing import Any

import httpx
import numpy as np

from app import telemetry
from app.errors import Unavailable

_RETRY_AFTER_CAP_S = 10.0


class EmbeddingsUnavailable(Unavailable):
    """The embeddings endpoint failed (after retries) or answered something unusable."""


class _Transient(Exception):
    """An attempt worth repeating (429, 5xx, a connection error, a timeout)."""

    def __init__(self, reason: str, retry_after: float | None = None) -> None:
        super().__init__(reason)
        self.retry_after = retry_after


class EmbeddingsClient:
    """POSTs `{"model", "input", "encoding_format": "float"}` to `{base_url}/embeddings` of an
    OpenAI-compatible server and returns its JSON object, or raises `EmbeddingsUnavailable`."""

    def __init__(self, base_url: str, *, api_key: str | None = None, timeout_s: float = 60.0,
                 retries: int = 3, backoff_s: float = 0.5, max_concurrency: int = 4,
                 transport: httpx.BaseTransport | None = None) -> None:
        if timeout_s <= 0:
            raise ValueError("timeout_s must be > 0")
        self.url = base_url.rstrip("/") + "/embeddings"
        self.timeout_s = float(timeout_s)
        self.retries = max(0, int(retries))
        self.backoff_s = max(0.0, float(backoff_s))
        headers = {"Accept": "application/json"}
        if api_key:
            headers["Authorization"] = f"Bearer {api_key}"
        slots = max(1, int(max_concurrency))
        self._http = httpx.Client(headers=headers, transport=transport, follow_redirects=False,
                                  limits=httpx.Limits(max_connections=slots, max_keepalive_connections=slots))

    def embed(self, model: str, texts: list[str]) -> dict[str, Any]:
        body = {"model": model, "input": texts, "encoding_format": "float"}
        parsed = httpx.URL(self.url)
        spanned = telemetry.span(f"embeddings {model}", {
            "gen_ai.operation.name": "embeddings", "gen_ai.request.model": model,
            "server.address": parsed.host, "server.port": parsed.port}, client=True) \
            if telemetry.active() is not None else contextlib.nullcontext()
        attempt = 0
        with spanned:
            while True:
                try:
                    return self._attempt(body)
                except _Transient as exc:
                    if attempt >= self.retries:
                        raise EmbeddingsUnavailable(f"embeddings endpoint {self.url}: {exc} "
                                                    f"({attempt + 1} attempts)") from exc
                    pause = self.backoff_s * (2 ** attempt) * random.uniform(0.75, 1.25)
                    if exc.retry_after is not None:
                        pause = max(pause, min(exc.retry_after, _RETRY_AFTER_CAP_S))
                    time.sleep(pause)
                    attempt += 1

    def close(self) -> None:
        self._http.close()

    def _attempt(self, body: dict[str, Any]) -> dict[str, Any]:
        deadline = time.monotonic() + self.timeout_s
        try:
            with self._http.stream("POST", self.url, json=body, timeout=httpx.Timeout(self.timeout_s)) as response:
                raw = bytearray()
                for chunk in response.iter_bytes():
                    raw.extend(chunk)
                    if time.monotonic() > deadline:
                        raise _Transient(f"answer still arriving after {self.timeout_s:g} s")
                status, retry_after = response.status_code, response.headers.get("retry-after")
        except httpx.TimeoutException as exc:
            raise _Transient(f"no answer within {self.timeout_s:g} s ({type(exc).__name__})") from exc
        except httpx.TransportError as exc:  # refused, reset, dropped, not HTTP
            raise _Transient(f"connection failed ({type(exc).__name__}: {exc})") from exc
        except httpx.HTTPError as exc:
            raise EmbeddingsUnavailable(f"embeddings endpoint {self.url}: {type(exc).__name__}: {exc}") from exc
        text = raw.decode("utf-8", errors="replace")
        if status == 429:
            raise _Transient(f"rate limited (429): {_snippet(text)}", retry_after=_seconds(retry_after))
        if status >= 500:
            raise _Transient(f"server error {status}: {_snippet(text)}")
        if status != 200:
            raise EmbeddingsUnavailable(f"embeddings endpoint {self.url}: answered {status}: {_snippet(text)}")
        try:
            data = json.loads(text)
        except ValueError as exc:
            raise EmbeddingsUnavailable(f"embeddings endpoint {self.url}: answer is not JSON: "
                                        f"{_snippet(text)}") from exc
        if not isinstance(data, dict):
            raise EmbeddingsUnavailable(f"embeddings endpoint {self.url}: answer is not a JSON object")
        return data


def _seconds(value: str | None) -> float | None:
    try:
        return max(0.0, float(value)) if value else None
    except ValueError:
        return None


def _snippet(text: str, limit: int = 200) -> str:
    text = " ".join(text.split())
    return text if len(text) <= limit else text[:limit] + "…"


class RemoteEmbedder:
    def __init__(self, base_url: str, *, model: str, api_key: str | None = None,
                 batch_size: int = 64, timeout_s: float = 60.0, retries: int = 3,
                 backoff_s: float = 0.5, cache_size: int = 4096, max_concurrency: int = 4,
                 transport: httpx.BaseTransport | None = None) -> None:
        if not model:
            raise ValueError("a remote embedder needs a model name (EXEMPLAR_EMBEDDING_MODEL)")
        self.name = model
        self.base_url = base_url.rstrip("/")
        self.batch_size = max(1, int(batch_size))
        self.backend = "remote"
        self._client = EmbeddingsClient(self.base_url, api_key=api_key, timeout_s=timeout_s,
                                        retries=retries, backoff_s=backoff_s,
                                        max_concurrency=max_concurrency, transport=transport)
        self._cache: OrderedDict[str, np.ndarray] = OrderedDict()
        self._cache_size = max(0, int(cache_size))
        self._cache_lock = threading.Lock()
        self._dim: int | None = None
        self.requests = 0  # HTTP requests that returned vectors (tests read it)

    @property
    def dim(self) -> int:
        """The endpoint's dimension, learnt from its first answer (one probe if need be)."""
        if self._dim is None:
            self.encode(["dimension probe"])
        assert self._dim is not None
        return self._dim

    def encode(self, texts: list[str]) -> np.ndarray:
        texts = list(texts)
        if not texts:
            return np.zeros((0, self.dim), dtype=np.float32)
        keys = [hashlib.sha256(t.encode("utf-8")).hexdigest() for t in texts]
        found: dict[str, np.ndarray] = {}
        with self._cache_lock:
            for key in keys:
                if key in self._cache:
                    self._cache.move_to_end(key)
                    found[key] = self._cache[key]
        missing: dict[str, str] = {}
        for key, text in zip(keys, texts):
            if key not in found:
                missing.setdefault(key, text)
        todo = list(missing.items())
        for start in range(0, len(todo), self.batch_size):
            chunk = todo[start:start + self.batch_size]
            vectors = self._request([t for _, t in chunk])
            for (key, _), vec in zip(chunk, vectors):
                found[key] = vec
            self._remember(zip((k for k, _ in chunk), vectors))
        return np.stack([found[k] for k in keys]).astype(np.float32, copy=False)

    def encode_one(self, text: str) -> np.ndarray:
        return self.encode([text])[0]

    def close(self) -> None:
        self._client.close()

    # --- internals -----------------------------------------------------------------------

    def _remember(self, items: Iterable[tuple[str, np.ndarray]]) -> None:
        if not self._cache_size:
            return
        with self._cache_lock:
            for key, vec in items:
                self._cache[key] = vec
                self._cache.move_to_end(key)
            while len(self._cache) > self._cache_size:
                self._cache.popitem(last=False)

    def _request(self, texts: list[str]) -> np.ndarray:
        where = self._client.url
        vectors = _vectors_of(self._client.embed(self.name, texts), len(texts), where)
        if self._dim is None:
            self._dim = vectors.shape[1]
        elif vectors.shape[1] != self._dim:
            raise EmbeddingsUnavailable(f"embeddings endpoint {where} answered {vectors.shape[1]}"
                                        f"-dimensional vectors after {self._dim}-dimensional ones")
        self.requests += 1
        return vectors


def _vectors_of(data: dict[str, Any], n: int, where: str) -> np.ndarray:
    items = data.get("data")
    if not isinstance(items, list) or len(items) != n:
        got = len(items) if isinstance(items, list) else "no"
        raise EmbeddingsUnavailable(f"embeddings endpoint {where}: {got} vectors for {n} texts")
    try:
        # OpenAI's answer gives each vector its input's index; order by it, not by position.
        ordered = sorted(items, key=lambda item: int(item.get("index", 0))) \
            if all("index" in item for item in items) else items
        matrix = np.asarray([item["embedding"] for item in ordered], dtype=np.float32)
    except (TypeError, KeyError, ValueError, AttributeError) as exc:
        raise EmbeddingsUnavailable(f"embeddings endpoint {where}: vectors not lists of numbers "
                                    f"({exc})") from exc
    if matrix.ndim != 2 or matrix.shape[1] == 0 or not np.isfinite(matrix).all():
        raise EmbeddingsUnavailable(f"embeddings endpoint {where}: malformed vectors")
    norms = np.linalg.norm(matrix, axis=1, keepdims=True)
    if (norms == 0).any():
        raise EmbeddingsUnavailable(f"embeddings endpoint {where}: a zero vector")
    return matrix / norms
