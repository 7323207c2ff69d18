"""`exemplar reembed --pool P` as a user runs it: a process configured with another encoder
(a remote endpoint) rebuilds the pool's vectors as a job and prints the switch (both databases)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.embedding_fixtures import FakeEmbeddingsServer

ROOT = Path(__file__).resolve().parents[3]
MAIN = "import sys; from app.cli import main; sys.exit(main(sys.argv[1:]))"


@pytest.fixture
def fake_endpoint():
    server = FakeEmbeddingsServer(dim=8, model="fake-embed")
    yield server
    server.close()


def exemplar(settings, endpoint, *args):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "EXEMPLAR_DATABASE_URL": settings.database.url,
           "EXEMPLAR_EMBEDDING_BASE_URL": endpoint.base_url,
           "EXEMPLAR_EMBEDDING_MODEL": "fake-embed", "EXEMPLAR_LLM_START": "lazy"}
    return subprocess.run([sys.executable, "-c", MAIN, *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)


def test_reembed_command_switches_the_pool(client, settings, fake_endpoint):
    client.post("/v1/pools", json={"name": "p", "domain": "math"})
    client.post("/v1/pools/p/examples", json={"examples": [
        {"question": f"What is {i} plus {i}?", "answer": f"ans = {i} + {i}"} for i in range(5)]})

    done = exemplar(settings, fake_endpoint, "reembed", "--pool", "p")
    assert done.returncode == 0, done.stderr
    assert "5 examples re-embedded with fake-embed (dim 8; was all-MiniLM-L6-v2, dim 384)" \
        in done.stdout
    assert "reembed p" in done.stderr  # the progress bar
    pool = client.get("/v1/pools/p").json()
    assert (pool["embedding_model"], pool["embedding_dim"]) == ("fake-embed", 8)
    assert len(fake_endpoint.embedding_requests()) >= 1

    missing = exemplar(settings, fake_endpoint, "reembed", "--pool", "nope")
    assert missing.returncode == 1 and "pool 'nope' not found" in missing.stderr
