"""MicroBatcher: concurrent callers share encoder calls and each gets its own rows."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from app.embedders.batcher import MicroBatcher


class SlowEncoder:
    """Vectors that name their text; the first call blocks until `release` is set, so the
    callers that arrive meanwhile must queue."""

    name, dim = "fake", 2

    def __init__(self) -> None:
        self.calls: list[list[str]] = []
        self.started = threading.Event()
        self.release = threading.Event()
        self.fail_on: str | None = None

    def encode(self, texts):
        self.calls.append(list(texts))
        if len(self.calls) == 1:
            self.started.set()
            assert self.release.wait(10)
        if self.fail_on in texts:
            raise RuntimeError("encoder broke")
        return np.array([[float(t.split("-")[0]), float(t.split("-")[1])] for t in texts],
                        dtype=np.float32)


def run_concurrently(batcher, requests):
    results, errors = {}, {}

    def call(i, texts):
        try:
            results[i] = batcher.encode(texts)
        except Exception as exc:  # noqa: BLE001
            errors[i] = exc

    threads = [threading.Thread(target=call, args=(i, t)) for i, t in enumerate(requests)]
    return threads, results, errors


def test_callers_waiting_behind_a_call_share_the_next_one():
    inner = SlowEncoder()
    batcher = MicroBatcher(inner)
    first = threading.Thread(target=batcher.encode, args=(["0-0"],))
    first.start()
    assert inner.started.wait(10)
    requests = [[f"{i}-{j}" for j in range(i % 3 + 1)] for i in range(1, 7)]
    threads, results, errors = run_concurrently(batcher, requests)
    for t in threads:
        t.start()
    while len(batcher._waiting) < len(requests):  # all queued behind the first call
        threading.Event().wait(0.01)
    inner.release.set()
    for t in threads + [first]:
        t.join(10)
    assert not errors
    assert len(inner.calls) == 2  # the blocked one, then all six together
    for i, texts in enumerate(requests):
        expected = [[float(i + 1), float(j)] for j in range(len(texts))]
        assert results[i].tolist() == expected


def test_max_texts_splits_the_queue():
    inner = SlowEncoder()
    batcher = MicroBatcher(inner, max_texts=4)
    first = threading.Thread(target=batcher.encode, args=(["0-0"],))
    first.start()
    assert inner.started.wait(10)
    requests = [[f"{i}-0", f"{i}-1"] for i in range(1, 5)]  # 8 texts
    threads, results, errors = run_concurrently(batcher, requests)
    for t in threads:
        t.start()
    while len(batcher._waiting) < len(requests):
        threading.Event().wait(0.01)
    inner.release.set()
    for t in threads + [first]:
        t.join(10)
    assert not errors
    assert [len(c) for c in inner.calls] == [1, 4, 4]
    assert all(results[i].tolist() == [[i + 1.0, 0.0], [i + 1.0, 1.0]] for i in range(4))


def test_an_error_reaches_every_caller_of_that_batch_and_not_later_ones():
    inner = SlowEncoder()
    inner.fail_on = "2-0"
    batcher = MicroBatcher(inner)
    first = threading.Thread(target=batcher.encode, args=(["0-0"],))
    first.start()
    assert inner.started.wait(10)
    threads, results, errors = run_concurrently(batcher, [["1-0"], ["2-0"]])
    for t in threads:
        t.start()
    while len(batcher._waiting) < 2:
        threading.Event().wait(0.01)
    inner.release.set()
    for t in threads + [first]:
        t.join(10)
    assert set(errors) == {0, 1} and all("encoder broke" in str(e) for e in errors.values())
    assert batcher.encode(["3-1"]).tolist() == [[3.0, 1.0]]


def test_alone_and_empty_calls():
    inner = SlowEncoder()
    inner.release.set()
    batcher = MicroBatcher(inner)
    assert batcher.encode(["4-2"]).tolist() == [[4.0, 2.0]]
    assert batcher.encode([]).shape == (0, 2)
    assert batcher.name == "fake" and batcher.dim == 2
    with pytest.raises(ValueError):
        MicroBatcher(inner, max_texts=0)
