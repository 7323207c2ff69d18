"""The local encoder's backends: OpenVINO gives torch's vectors (to 1e-3 cosine, the bar of
issue 16) and falls back to torch, with a log line, when its package is missing."""

from __future__ import annotations

import logging
import sys

import numpy as np
import pytest

from app.config import Settings
from app.embedders.loading import Embedder, embedder_from_settings

pytest.importorskip("openvino")

TEXTS = [
    "How many eggs?",
    "Janet’s ducks lay 16 eggs per day. She eats three for breakfast every morning and bakes "
    "muffins for her friends every day with four. How much does she make every day?",
    "eggs_per_day = 16\neggs_eaten = 3\neggs_baked = 4\nans = (eggs_per_day - eggs_eaten - "
    "eggs_baked) * 2",
    " ".join(["a very long passage that the tokenizer must truncate at 256 tokens"] * 40),
    "",
]


@pytest.fixture(scope="module")
def ov_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("ov")


@pytest.fixture(scope="module")
def openvino_embedder(ov_cache):
    return embedder_from_settings(Settings(embedding={"backend": "openvino", "cache_dir": ov_cache}))


def test_openvino_matches_torch(openvino_embedder, embedder):
    assert openvino_embedder.backend.startswith("openvino")
    assert (openvino_embedder.name, openvino_embedder.dim) == (embedder.name, embedder.dim)
    fast, ref = openvino_embedder.encode(TEXTS), embedder.encode(TEXTS)
    assert fast.dtype == np.float32 and fast.shape == ref.shape
    assert np.allclose(np.linalg.norm(fast, axis=1), 1.0, atol=1e-5)
    assert float(np.max(1 - np.sum(fast * ref, axis=1))) < 1e-3
    # Batching does not change a text's vector.
    assert np.allclose(openvino_embedder.encode([TEXTS[1]])[0], fast[1], atol=2e-3)


def test_export_is_reused_from_the_cache(openvino_embedder, ov_cache, caplog):
    assert len(list(ov_cache.glob("*/model.xml"))) == 1
    with caplog.at_level(logging.INFO, logger="exemplar.embeddings"):
        again = embedder_from_settings(Settings(embedding={"backend": "openvino",
                                                           "cache_dir": ov_cache}))
    assert again.backend.startswith("openvino") and "exporting" not in caplog.text
    assert np.allclose(again.encode(TEXTS[:1]), openvino_embedder.encode(TEXTS[:1]), atol=1e-6)


def test_missing_openvino_falls_back_to_torch(monkeypatch, caplog):
    monkeypatch.setitem(sys.modules, "openvino", None)  # import openvino -> ImportError
    monkeypatch.delitem(sys.modules, "app.embedders.openvino", raising=False)
    with caplog.at_level(logging.INFO, logger="exemplar.embeddings"):
        emb = embedder_from_settings(Settings(embedding={"backend": "auto"}))
    assert isinstance(emb, Embedder) and emb.backend == "torch"
    assert "openvino is not installed" in caplog.text and "using torch" in caplog.text
