"""Insert throughput of the example store, embedding included, and the share spent embedding.

    .venv/bin/python bench/store.py [--n 1000] [--batch 1000] [--database-url URL]

Baseline in the same run: encoding the same texts with the embedder alone (the floor of any
write path that embeds on write).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from fastapi.testclient import TestClient

from app.config import Settings, get_settings
from app.embeddings import load_embedder
from app.examples.service import question_text
from app.main import create_app
from app.store.migrate import upgrade


def load_examples(n: int) -> list[dict]:
    path = get_settings().data_dir / "gsm8k" / "train.jsonl"
    rows = [json.loads(line) for line in path.read_text().splitlines()[:n]]
    return [{"question": r["question"], "answer": r["answer"]} for r in rows]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--batch", type=int, default=1000)
    ap.add_argument("--database-url", default=None)
    args = ap.parse_args()

    examples = load_examples(args.n)
    embedder = load_embedder()
    embedder.encode(["warm up"] * 8)

    texts = [question_text(e["question"], None) for e in examples] + [e["answer"] for e in examples]

    def embed_only() -> float:
        t0 = time.perf_counter()
        embedder.encode(texts)
        return time.perf_counter() - t0

    # Measured before and after the inserts, so a change in machine load hits both sides alike.
    embed_before = embed_only()

    with tempfile.TemporaryDirectory() as tmp:
        url = args.database_url or f"sqlite:///{Path(tmp) / 'bench.db'}"
        upgrade(url)
        app = create_app(Settings(database_url=url))
        with TestClient(app) as client:
            client.post("/v1/pools", json={"name": "bench", "domain": "math"})
            t0 = time.perf_counter()
            for start in range(0, len(examples), args.batch):
                r = client.post("/v1/pools/bench/examples",
                                json={"examples": examples[start:start + args.batch]})
                r.raise_for_status()
            insert_s = time.perf_counter() - t0
            count = client.get("/v1/pools/bench").json()["example_count"]
            client.delete("/v1/pools/bench")
    embed_s = (embed_before + embed_only()) / 2
    assert count == len(examples), count
    print(f"backend: {url.split(':', 1)[0]}   examples: {len(examples)}   batch: {args.batch}")
    print(f"insert over HTTP, embedding included: {insert_s:.2f} s = "
          f"{len(examples) / insert_s:.0f} examples/s")
    print(f"embedding alone (baseline, same texts): {embed_s:.2f} s = "
          f"{len(examples) / embed_s:.0f} examples/s")
    print(f"share of insert time spent embedding: {embed_s / insert_s:.1%}   "
          f"(insert / embed-only ratio: {insert_s / embed_s:.2f}x)")


if __name__ == "__main__":
    main()
