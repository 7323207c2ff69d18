"""Merge concurrent encode calls into one encoder call.

Encoders run one call at a time (a lock keeps torch's or OpenVINO's threads from fighting), so
concurrent requests that each write one example queue up behind each other. `MicroBatcher`
lets them queue as texts instead: whoever finds the encoder idle becomes the leader, takes
every text waiting (up to `max_texts`), encodes them in one call and hands each caller its
rows. Nobody waits for a timer: a caller alone is encoded at once, as before, and texts only
merge while an encoder call is already running. `window_s` > 0 adds a short gather wait for
callers that prefer throughput to latency.

    batcher = MicroBatcher(embedder)
    batcher.encode(["How many eggs?"]).shape
    # -> (1, 384)
"""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np


class _Call:
    __slots__ = ("texts", "result", "error", "done")

    def __init__(self, texts: list[str]) -> None:
        self.texts = texts
        self.result: np.ndarray | None = None
        self.error: BaseException | None = None
        self.done = False


class MicroBatcher:
    """An encoder with the same interface as `inner` whose concurrent calls share batches."""

    def __init__(self, inner: Any, *, max_texts: int = 256, window_s: float = 0.0) -> None:
        if max_texts < 1:
            raise ValueError("max_texts must be >= 1")
        self.inner = inner
        self.max_texts = max_texts
        self.window_s = max(0.0, float(window_s))
        self._cond = threading.Condition()
        self._waiting: list[_Call] = []
        self._leading = False
        self.calls = 0  # encoder calls made (tests and benchmarks read it)

    @property
    def name(self) -> str:
        return self.inner.name

    @property
    def dim(self) -> int:
        return self.inner.dim

    def __getattr__(self, attr: str) -> Any:  # batch_size, backend, ... of the inner encoder
        if attr == "inner":
            raise AttributeError(attr)
        return getattr(self.inner, attr)

    def encode(self, texts: list[str]) -> np.ndarray:
        texts = list(texts)
        if not texts:
            return np.zeros((0, self.dim), dtype=np.float32)
        call = _Call(texts)
        with self._cond:
            self._waiting.append(call)
            self._cond.notify_all()
            while not call.done:
                if self._leading:
                    self._cond.wait()
                    continue
                self._leading = True
                try:
                    self._lead()
                finally:
                    self._leading = False
                    self._cond.notify_all()
        if call.error is not None:
            raise call.error
        assert call.result is not None
        return call.result

    def encode_one(self, text: str) -> np.ndarray:
        return self.encode([text])[0]

    def _lead(self) -> None:
        """Take the waiting calls (the lock is held on entry and exit, not while encoding)."""
        if self.window_s:
            deadline = time.monotonic() + self.window_s
            while sum(len(c.texts) for c in self._waiting) < self.max_texts:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self._cond.wait(left)
        batch: list[_Call] = []
        size = 0
        while self._waiting and (not batch or size + len(self._waiting[0].texts) <= self.max_texts):
            call = self._waiting.pop(0)
            batch.append(call)
            size += len(call.texts)
        self._cond.release()
        try:
            try:
                vectors = self.inner.encode([t for c in batch for t in c.texts])
                self.calls += 1
            except BaseException as exc:  # noqa: BLE001 - every caller of the batch gets it
                for call in batch:
                    call.error = exc
            else:
                start = 0
                for call in batch:
                    call.result = vectors[start:start + len(call.texts)]
                    start += len(call.texts)
        finally:
            self._cond.acquire()
            for call in batch:
                call.done = True
