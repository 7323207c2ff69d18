"""Insert throughput of the example store, embedding included: today's torch encoder (the
baseline) against a faster backend (OpenVINO by default), measured in the same run, and how far
apart their vectors are.

    .venv/bin/python bench/store.py [--n 1000] [--batch 1000] [--backend openvino]
                                    [--concurrent 8] [--database-url URL]

Prints, for each encoder: encoding alone (examples/s; an example is its question and its
answer) and inserts over HTTP (embedding included); the fast/baseline ratios; the largest
cosine distance between the two encoders' vectors of the same texts (the bar is 1e-3). With
`--concurrent N`, also N clients each POSTing one example at a time, with and without the
micro-batcher (app/embedders/batcher.py). Timings alternate baseline/fast so a change in
machine load hits both sides alike.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
from fastapi.testclient import TestClient

from app.config import Settings, get_settings
from app.core.texts import embedded_text
from app.embedders.batcher import MicroBatcher
from app.embedders.loading import embedder_from_settings, load_embedder
from app.main import create_app
from app.services import build_services
from app.store.migrate import upgrade


def load_examples(n: int) -> list[dict]:
    path = get_settings().paths.data_dir / "gsm8k" / "train.jsonl"
    rows = [json.loads(line) for line in path.read_text().splitlines()[:n]]
    return [{"question": r["question"], "answer": r["answer"]} for r in rows]


def embed_seconds(embedder, texts: list[str]) -> tuple[float, np.ndarray]:
    t0 = time.perf_counter()
    vectors = embedder.encode(texts)
    return time.perf_counter() - t0, vectors


def insert_seconds(url: str, embedder, examples: list[dict], batch: int, *, clients: int = 0) -> float:
    """POST the examples in batches (or, with `clients`, one example per request from that many
    threads); the wall time."""
    upgrade(url)
    with build_services(Settings(database={"url": url}), embedder=embedder) as services, \
            TestClient(create_app(services=services)) as client:
        client.delete("/v1/pools/bench")
        client.post("/v1/pools", json={"name": "bench", "domain": "math"}).raise_for_status()
        t0 = time.perf_counter()
        if clients:
            def post_some(part: list[dict]) -> None:
                for example in part:
                    client.post("/v1/pools/bench/examples",
                                json={"examples": [example]}).raise_for_status()

            threads = [threading.Thread(target=post_some, args=(examples[i::clients],))
                       for i in range(clients)]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
        else:
            for start in range(0, len(examples), batch):
                client.post("/v1/pools/bench/examples",
                            json={"examples": examples[start:start + batch]}).raise_for_status()
        seconds = time.perf_counter() - t0
        count = client.get("/v1/pools/bench").json()["example_count"]
        client.delete("/v1/pools/bench")
    assert count == len(examples), count
    return seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--batch", type=int, default=1000)
    ap.add_argument("--backend", default="openvino", help="the fast side: openvino or torch")
    ap.add_argument("--concurrent", type=int, default=0, help="clients for the micro-batcher run")
    ap.add_argument("--database-url", default=None)
    args = ap.parse_args()

    examples = load_examples(args.n)
    texts = [embedded_text(e["question"], None) for e in examples] + [e["answer"] for e in examples]
    baseline = load_embedder()
    fast = embedder_from_settings(Settings(embedding={"backend": args.backend, "microbatch": False}))
    for e in (baseline, fast):
        e.encode(["warm up"] * 8)
    sides = {"baseline": baseline, "fast": fast}
    names = {"baseline": "torch", "fast": getattr(fast, "backend", args.backend)}

    embed_s = {k: 0.0 for k in sides}
    vectors = {}
    for _round in range(2):
        for key, embedder in sides.items():
            seconds, vectors[key] = embed_seconds(embedder, texts)
            embed_s[key] += seconds / 2
    cos = np.sum(vectors["baseline"] * vectors["fast"], axis=1)
    max_cos_diff = float(np.max(1.0 - cos))

    insert_s = {k: 0.0 for k in sides}
    conc_s: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        url = args.database_url or f"sqlite:///{Path(tmp) / 'bench.db'}"
        for key, embedder in sides.items():
            insert_s[key] = insert_seconds(url, embedder, examples, args.batch)
        if args.concurrent:
            part = examples[: max(args.concurrent * 8, 64)]
            for _round in range(2):
                for label, embedder in (("lock", fast), ("micro-batcher", MicroBatcher(fast))):
                    conc_s[label] = conc_s.get(label, 0.0) + insert_seconds(
                        url, embedder, part, 1, clients=args.concurrent) / 2

    n = len(examples)
    print(f"backend: {url.split(':', 1)[0]}   examples: {n}   batch: {args.batch}   "
          f"baseline: torch   fast: {names['fast']}")
    for key in sides:
        print(f"{key:>8} ({names[key]}): embedding alone {n / embed_s[key]:6.1f} examples/s   "
              f"insert over HTTP {n / insert_s[key]:6.1f} examples/s")
    print(f"speed-up fast/baseline: embedding alone {embed_s['baseline'] / embed_s['fast']:.2f}x   "
          f"insert over HTTP {insert_s['baseline'] / insert_s['fast']:.2f}x")
    print(f"max cosine difference between the two encoders' vectors: {max_cos_diff:.2e} "
          f"({'within' if max_cos_diff <= 1e-3 else 'OVER'} the 1e-3 bar)")
    if conc_s:
        k = len(examples[: max(args.concurrent * 8, 64)])
        print(f"{args.concurrent} clients x single-example POSTs ({k} examples, {names['fast']}): "
              f"lock {k / conc_s['lock']:.1f} examples/s, micro-batcher "
              f"{k / conc_s['micro-batcher']:.1f} examples/s "
              f"({conc_s['lock'] / conc_s['micro-batcher']:.2f}x)")


if __name__ == "__main__":
    main()
