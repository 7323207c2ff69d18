"""Fixtures for the LLM unit tests (the fake server itself lives in tests/llm_fixtures.py)."""

from __future__ import annotations

import time

import pytest


@pytest.fixture
def fake_server(fake_llm_server):
    return fake_llm_server


@pytest.fixture
def stopwatch():
    class Watch:
        def __enter__(self):
            self.start = time.monotonic()
            return self

        def __exit__(self, *exc):
            self.elapsed = time.monotonic() - self.start

    return Watch
