"""Embeddings from any OpenAI-compatible `/v1/embeddings` endpoint (vLLM, llama.cpp's server,
OpenAI, Gemini's compatible API), behind the local encoder's interface.

Requests carry at most `batch_size` texts. The wire (retries with back-off and jitter on 429,
5xx and connection errors, one time budget per request) is `app.llm.client.OpenAICompatClient`;
a request that times out is sent again too, up to `retries` times. Vectors are L2-normalised
here (not every provider does) and kept in an in-memory LRU by text.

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

import hashlib
import random
import threading
import time
from collections import OrderedDict

import httpx
import numpy as np

from app.errors import Unavailable
from app.llm.client import OpenAICompatClient
from app.llm.errors import LLMError, LLMTimeout


class EmbeddingsUnavailable(Unavailable):
    """The embeddings endpoint failed (after retries) or answered something unusable."""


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
        self.timeout_s = float(timeout_s)
        self.retries = max(0, int(retries))
        self.backoff_s = max(0.0, float(backoff_s))
        self.backend = "remote"
        self._client = OpenAICompatClient(self.base_url, api_key=api_key, timeout_s=timeout_s,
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

    def _remember(self, items) -> None:
        if not self._cache_size:
            return
        with self._cache_lock:
            for key, vec in items:
                self._cache[key] = vec
                self._cache.move_to_end(key)
            while len(self._cache) > self._cache_size:
                self._cache.popitem(last=False)

    def _request(self, texts: list[str]) -> np.ndarray:
        body = {"model": self.name, "input": texts, "encoding_format": "float"}
        where = f"{self.base_url}/embeddings"
        for attempt in range(self.retries + 1):
            try:
                data = self._client.post("/embeddings", body)
                break
            except LLMTimeout as exc:
                if attempt == self.retries:
                    raise EmbeddingsUnavailable(f"embeddings endpoint {where}: {exc}") from exc
                time.sleep(self.backoff_s * (2 ** attempt) * random.uniform(0.75, 1.25))
            except LLMError as exc:
                raise EmbeddingsUnavailable(f"embeddings endpoint {where}: {exc}") from exc
        vectors = _vectors_of(data, len(texts), where)
        if self._dim is None:
            self._dim = vectors.shape[1]
        elif vectors.shape[1] != self._dim:
            raise EmbeddingsUnavailable(f"embeddings endpoint {where} answered {vectors.shape[1]}"
                                        f"-dimensional vectors after {self._dim}-dimensional ones")
        self.requests += 1
        return vectors


def _vectors_of(data: dict, n: int, where: str) -> np.ndarray:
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
