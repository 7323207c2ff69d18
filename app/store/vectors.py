"""float32 vectors <-> database blobs. Little-endian float32, so any backend stores them alike."""

from __future__ import annotations

import numpy as np

DTYPE = np.dtype("<f4")


def to_blob(vector: np.ndarray) -> bytes:
    return np.ascontiguousarray(vector, dtype=DTYPE).tobytes()


def from_blob(blob: bytes) -> np.ndarray:
    return np.frombuffer(blob, dtype=DTYPE)


def stack_blobs(blobs: list[bytes], dim: int) -> np.ndarray:
    """One (n, dim) float32 matrix from n blobs, in a single copy."""
    if not blobs:
        return np.zeros((0, dim), dtype=np.float32)
    return np.frombuffer(b"".join(blobs), dtype=DTYPE).reshape(len(blobs), dim)
