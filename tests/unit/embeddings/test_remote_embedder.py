"""RemoteEmbedder against a fake /v1/embeddings server on loopback."""

from __future__ import annotations

import numpy as np
import pytest

from app.embedders.remote import EmbeddingsUnavailable, RemoteEmbedder
from tests.embedding_fixtures import FakeEmbeddingsServer, fake_vector


@pytest.fixture
def server():
    srv = FakeEmbeddingsServer(dim=8, slow_s=1.5)
    yield srv
    srv.close()


def make(server, **kw) -> RemoteEmbedder:
    kw = {"model": "fake-embed", "batch_size": 3, "backoff_s": 0.01, "timeout_s": 5.0, **kw}
    return RemoteEmbedder(server.base_url, **kw)


def test_vectors_are_normalised_float32_in_input_order(server):
    emb = make(server, api_key="sk-test")
    texts = ["a", "b", "c", "d", "e"]
    out = emb.encode(texts)
    assert out.dtype == np.float32 and out.shape == (5, 8)
    assert np.allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-6)
    assert np.allclose(out, np.stack([fake_vector(t, 8) for t in texts]), atol=1e-6)
    assert emb.dim == 8 and emb.name == "fake-embed"
    sent = server.embedding_requests()
    assert [len(b["input"]) for b in sent] == [3, 2]  # batch_size 3
    assert sent[0]["model"] == "fake-embed" and sent[0]["auth"] == "Bearer sk-test"


def test_cache_by_text_sends_each_text_once(server):
    emb = make(server)
    emb.encode(["x", "y"])
    again = emb.encode(["y", "x", "z", "z"])
    assert np.allclose(again[0], fake_vector("y", 8), atol=1e-6)
    inputs = [b["input"] for b in server.embedding_requests()]
    assert inputs == [["x", "y"], ["z"]]


def test_cache_is_bounded(server):
    emb = make(server, cache_size=2)
    emb.encode(["p", "q", "r"])
    emb.encode(["p"])  # evicted by q and r
    assert [b["input"] for b in server.embedding_requests()][-1] == ["p"]


def test_retries_429_and_5xx_then_succeeds(server):
    server.script.extend(["429", "500"])
    emb = make(server, retries=3)
    out = emb.encode(["hello"])
    assert np.allclose(out[0], fake_vector("hello", 8), atol=1e-6)
    assert len(server.embedding_requests()) == 3


def test_retries_a_timeout(server):
    server.script.append("slow")
    emb = make(server, retries=2, timeout_s=0.5)
    out = emb.encode(["late"])
    assert np.allclose(out[0], fake_vector("late", 8), atol=1e-6)
    assert len(server.embedding_requests()) == 2


def test_gives_up_with_a_503_naming_the_endpoint(server):
    server.default = "500"
    emb = make(server, retries=1)
    with pytest.raises(EmbeddingsUnavailable) as err:
        emb.encode(["never"])
    assert err.value.status_code == 503 and server.base_url in err.value.message
    assert len(server.embedding_requests()) == 2


def test_wrong_number_of_vectors_is_an_error(server):
    server.script.append("short")
    emb = make(server, retries=0)
    with pytest.raises(EmbeddingsUnavailable, match="1 vectors for 2 texts"):
        emb.encode(["one", "two"])


def test_unreachable_endpoint_is_unavailable():
    emb = RemoteEmbedder("http://127.0.0.1:9/v1", model="m", retries=1, backoff_s=0.01,
                         timeout_s=2.0)
    with pytest.raises(EmbeddingsUnavailable):
        emb.encode(["x"])
