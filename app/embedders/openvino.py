"""The local sentence-transformers model on OpenVINO: same tokenizer, same mean pooling and
normalisation, the transformer exported once from the local weights (never a hub download) and
kept in a cache directory keyed by the weights, the exporter and the runtime.

Measured with `bench/store.py` on the 2-core Xeon of our machines (which has AMX/bf16): the
speed comes from OpenVINO's bf16 kernels; in f32 it runs at torch's speed. bf16 vectors stay
within 1e-4 cosine of torch's f32 ones (mean pooling averages the rounding out).

    emb = OpenVINOEmbedder.load(default_model_path(), name="all-MiniLM-L6-v2")
    emb.encode(["How many eggs?"]).shape
    # -> (1, 384)
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import tempfile
import threading
import warnings
from pathlib import Path
from typing import Any

import numpy as np

# OpenVINO's telemetry (openvino-telemetry, on by default) sends usage events to Google Analytics
# from every process that converts or compiles a model: a service must not phone home, and with
# no network each API/worker start spent hundreds of DNS lookups on it. Set to 0 to send them.
os.environ.setdefault("OPENVINO_TELEMETRY_OPTOUT", "1")
# ImportError here is how app.embedders.loading learns it is not installed.
import openvino as ov  # noqa: E402

log = logging.getLogger("exemplar.embeddings")

INPUT_NAMES = ("input_ids", "attention_mask", "token_type_ids")


class UnsupportedModel(Exception):
    """The model is not a plain transformer + mean (or CLS) pooling + normalise pipeline."""


def default_cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "exemplar" / "embedders"


def cpu_has_bf16() -> bool:
    return "BF16" in ov.Core().get_property("CPU", "OPTIMIZATION_CAPABILITIES")


class OpenVINOEmbedder:
    def __init__(self, compiled: Any, tokenizer: Any, *, name: str, dim: int, max_seq_length: int,
                 pooling: str, batch_size: int = 64, precision: str = "f32") -> None:
        self._compiled = compiled
        self._tokenizer = tokenizer
        self._inputs = [i.get_any_name() for i in compiled.inputs]
        self.name = name
        self.dim = dim
        self.max_seq_length = max_seq_length
        self.pooling = pooling
        self.batch_size = batch_size
        self.backend = f"openvino-{precision}"
        self._lock = threading.Lock()

    @classmethod
    def load(cls, path: str, *, name: str, batch_size: int = 64, precision: str = "auto",
             cache_dir: Path | None = None) -> OpenVINOEmbedder:
        from sentence_transformers import SentenceTransformer

        from app.embedders.loading import quiet_model_loading

        quiet_model_loading()
        st = SentenceTransformer(path, device="cpu", local_files_only=True)
        pooling, dim = _pipeline_of(st)
        if precision == "auto":
            precision = "bf16" if cpu_has_bf16() else "f32"
        xml = _exported(st, path, Path(cache_dir or default_cache_dir()))
        core = ov.Core()
        compiled = core.compile_model(core.read_model(str(xml)), "CPU", {
            "PERFORMANCE_HINT": "LATENCY", "INFERENCE_PRECISION_HINT": precision})
        return cls(compiled, st.tokenizer, name=name, dim=dim, max_seq_length=st.max_seq_length,
                   pooling=pooling, batch_size=batch_size, precision=precision)

    def encode(self, texts: list[str]) -> np.ndarray:
        """(len(texts), dim) float32 rows of unit length; batches of similar length, as
        sentence-transformers makes them, so padding stays small."""
        texts = list(texts)
        out = np.zeros((len(texts), self.dim), dtype=np.float32)
        order = np.argsort([-len(t) for t in texts], kind="stable")
        with self._lock:
            for start in range(0, len(texts), self.batch_size):
                idx = order[start:start + self.batch_size]
                out[idx] = self._encode_batch([texts[i] for i in idx])
        return out

    def encode_one(self, text: str) -> np.ndarray:
        return self.encode([text])[0]

    def _encode_batch(self, texts: list[str]) -> np.ndarray:
        enc = self._tokenizer(texts, padding=True, truncation=True,
                              max_length=self.max_seq_length, return_tensors="np")
        feed = {k: np.asarray(enc[k], dtype=np.int64) if k in enc else
                np.zeros_like(enc["input_ids"], dtype=np.int64) for k in self._inputs}
        tokens = np.asarray(self._compiled(feed)[0], dtype=np.float32)
        if self.pooling == "cls":
            vectors = tokens[:, 0]
        else:
            mask = feed["attention_mask"][..., None].astype(np.float32)
            vectors = (tokens * mask).sum(axis=1) / np.clip(mask.sum(axis=1), 1e-9, None)
        norms = np.linalg.norm(vectors, axis=1, keepdims=True)
        return vectors / np.clip(norms, 1e-12, None)


def _pipeline_of(st: Any) -> tuple[str, int]:
    """(pooling, dim) when the model is transformer -> pooling -> normalise, else raise."""
    kinds = [type(m).__name__ for m in st]
    if kinds != ["Transformer", "Pooling", "Normalize"]:
        raise UnsupportedModel(f"modules {kinds}; only Transformer, Pooling, Normalize export")
    pooling = getattr(st[1], "pooling_mode", None) or st[1].get_config_dict().get("pooling_mode")
    if pooling not in ("mean", "cls"):
        raise UnsupportedModel(f"pooling {pooling!r}; only mean and cls export")
    dim = int((getattr(st, "get_embedding_dimension", None) or st.get_sentence_embedding_dimension)())
    return pooling, dim


def _cache_key(path: str) -> str:
    """Changes when the weights, the config, the exporter or the runtime do."""
    import torch
    import transformers

    root = Path(path)
    parts = [ov.__version__, torch.__version__, transformers.__version__, str(root.resolve())]
    for f in sorted(root.glob("*.json")) + sorted(root.glob("*.safetensors")) + sorted(root.glob("*.bin")):
        st = f.stat()
        parts.append(f"{f.name}:{st.st_size}:{int(st.st_mtime)}")
    return hashlib.sha256(json.dumps(parts).encode()).hexdigest()[:20]


class _DropMessages(logging.Filter):
    def __init__(self, *fragments: str) -> None:
        super().__init__()
        self.fragments = fragments

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        return not any(f in message for f in self.fragments)


def _exported(st: Any, path: str, cache_dir: Path) -> Path:
    """The OpenVINO IR of the model's transformer, exported on first use (~15 s)."""
    target = cache_dir / _cache_key(path)
    xml = target / "model.xml"
    if xml.exists():
        return xml
    import torch

    log.info("exporting the embedding model to OpenVINO in %s (once)", target)
    hf = st[0].model if hasattr(st[0], "model") else st[0].auto_model
    hf.eval()

    class TokenStates(torch.nn.Module):
        def __init__(self, model: Any) -> None:
            super().__init__()
            self.model = model

        def forward(self, input_ids, attention_mask, token_type_ids):
            return self.model(input_ids=input_ids, attention_mask=attention_mask,
                              token_type_ids=token_type_ids, return_dict=True).last_hidden_state

    sample = st.tokenizer(["an example", "another, longer example"], padding=True, return_tensors="pt")
    example = {k: sample[k] if k in sample else torch.zeros_like(sample["input_ids"])
               for k in INPUT_NAMES}
    # Tracing the model makes torch and transformers warn about what tracing cannot follow
    # (TracerWarning: data-dependent branches; FutureWarning: their own deprecations), and
    # transformers log that the encoder has no training loss when the tracer reads every
    # attribute; a user running `exemplar seed` for the first time would take them for errors.
    # Only these, only while exporting.
    tracing_noise = _DropMessages("was set in the config but it is unrecognized")
    hf_log = logging.getLogger("transformers.modeling_utils")
    hf_log.addFilter(tracing_noise)
    try:
        with torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter("ignore", torch.jit.TracerWarning)
            warnings.filterwarnings("ignore", category=FutureWarning, module=r"(torch|transformers)(\.|$)")
            model = ov.convert_model(TokenStates(hf), example_input=example)
    finally:
        hf_log.removeFilter(tracing_noise)
    cache_dir.mkdir(parents=True, exist_ok=True)
    # Write beside, then rename: processes exporting at once never see half a model.
    tmp = Path(tempfile.mkdtemp(prefix=".export-", dir=cache_dir))
    try:
        ov.save_model(model, str(tmp / "model.xml"), compress_to_fp16=False)
        try:
            tmp.rename(target)
        except OSError:  # another process got there first
            if not xml.exists():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return xml
