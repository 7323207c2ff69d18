"""POST /v1/select latency against its floor and against LangChain's example selectors, and
POST /v1/select:batch throughput against single calls.

    .venv/bin/python bench/selection.py                      # pools of 1k and 10k examples
    .venv/bin/python bench/selection.py --sizes 1000,10000,100000 --requests 200
    .venv/bin/python bench/selection.py --backend pgvector --sizes 100000   # PostgreSQL + pgvector

Backends: `sqlite` (the numpy path: each API process holds each pool's matrix) and `pgvector`
(PostgreSQL 16 with pgvector started by `pgserver` in a temp dir, or `--database-url`: the
candidates come from one HNSW query, nothing per pool is held in the API process). The API runs
as its own process, started once every pool is written (so its first /select per pool is the
first after a restart), and its resident memory is read after each pool size: with
`--backend pgvector` a 1k pool is always measured too, as the reference for that figure.

For each pool size, in one run and interleaved question by question (so background load hits
every contender alike), it measures:

  floor 1 pass      one query encode + one matrix-vector pass over the pool's question matrix
  floor 3 texts     one batched encode of the question's three texts (question, its LLM
                    concepts, its LLM rough answer) + one pass over the pool per metric: the
                    floor of a Scheme 1 request whose LLM features come from the LLM cache
  /select scheme1   the full request over HTTP (uvicorn on loopback, SQLite), fresh question,
                    LLM texts served at once (as cache hits; no LLM runs in this benchmark)
  /select top_k     the same with the relevance-only strategy (one text to encode)
  /select mmr       our MMR strategy (one text to encode): the like-for-like LangChain MMR rival
  /select seen      scheme1 for a question already seen (all its features cached)
  LangChain semantic / MMR   SemanticSimilarityExampleSelector / MaxMarginalRelevanceExampleSelector
                    (k=4, fetch_k=20) over langchain_core's InMemoryVectorStore, same embedder,
                    called in-process (no HTTP: in their favour)

and the throughput of POST /v1/select:batch (--batch questions in one request: one encoder
call for all their texts) against the same number of single /select calls one after another,
scheme1 (three texts a question to encode) and top_k (one), fresh questions for both,
alternating which goes first over --batch-rounds rounds: printed as questions per second and
their ratio.

With --backend pgvector it also prints the candidates' recall: the rows the index returns
against the exact top 32 by relevance, at each --recall-ef-search, with the query's time.

Goals (issue 6): /select scheme1 p50 <= 1.3x its floor, and >= 2x faster than LangChain's MMR at
10k. Issue 16, at 100k on pgvector: first /select after a restart <= 1 s, top_k p50 <= 40 ms,
scheme1 <= 1.1x its floor, the API's resident memory within 50 MB of its size with a 1k pool.
Needs the `bench` extra (langchain-core). Pool texts are GSM8K train questions and answers
(--base of them embedded; larger pools reuse them with perturbed embeddings, and answer vectors
are perturbed question vectors: only their shape matters for the timing). Vectors are written
straight into the store (blobs, then the pgvector column), not through the encoder.
"""

from __future__ import annotations

import argparse  # noqa: E402
import hashlib  # noqa: E402
import json  # noqa: E402
import os
import shutil  # noqa: E402
import socket  # noqa: E402
import sys
import tempfile  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("HF_HUB_OFFLINE", "1")

BATCH_STRATEGIES = ("scheme1", "top_k")  # 3 texts a question to encode, and 1
CONCEPT_TEXTS = ["multiplication, addition, money", "division, equal groups", "percentage, discount, money",
                 "rates, time, distance", "fractions, subtraction", "ratios, proportion, counting"]


def percentile(xs: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(xs), q)) if xs else float("nan")


def load_gsm8k(data_dir: Path) -> tuple[list[str], list[str], list[str]]:
    train = [json.loads(l) for l in (data_dir / "gsm8k" / "train.jsonl").read_text().splitlines() if l.strip()]
    test = [json.loads(l) for l in (data_dir / "gsm8k" / "test.jsonl").read_text().splitlines() if l.strip()]
    return [r["question"] for r in train], [r["answer"] for r in train], [r["question"] for r in test]


def cached_encode(embedder, texts: list[str], cache_dir: Path, label: str) -> np.ndarray:
    digest = hashlib.sha256(("\x1f".join(texts) + embedder.name).encode()).hexdigest()[:16]
    path = cache_dir / f"{label}-{digest}.npy"
    if path.exists():
        return np.load(path)
    t = time.perf_counter()
    vecs = embedder.encode(texts)
    print(f"  encoded {len(texts)} {label} in {time.perf_counter() - t:.0f}s (cached in {path})", flush=True)
    cache_dir.mkdir(parents=True, exist_ok=True)
    np.save(path, vecs)
    return vecs


def pool_rows(n: int, questions, answers, qv, av, cv, rng) -> tuple[list[dict], np.ndarray, list[str]]:
    """n example rows (texts + blobs); beyond the file, perturbed copies of its embeddings."""
    from app.store.vectors import to_blob

    base = len(questions)
    rows, qmat, qtexts = [], np.empty((n, qv.shape[1]), dtype=np.float32), []
    for i in range(n):
        j, variant = i % base, i // base
        q, a = questions[j], answers[j]
        vq, va, vc = qv[j], av[j], cv[j % len(cv)]
        if variant:
            q = f"{q} (variant {variant})"
            noise = rng.normal(scale=0.02, size=(3, qv.shape[1])).astype(np.float32)
            vq, va, vc = [(v + e) / np.linalg.norm(v + e) for v, e in zip((vq, va, vc), noise)]
        qmat[i] = vq
        qtexts.append(q)
        rows.append({
            "question": q, "answer": a, "complexity": a.count("\n"), "origin": "seed", "meta": {},
            "question_embedding": to_blob(vq), "answer_embedding": to_blob(va), "concepts_embedding": to_blob(vc),
            "concepts": CONCEPT_TEXTS[i % len(CONCEPT_TEXTS)], "embedding_model": "all-MiniLM-L6-v2",
            "content_hash": hashlib.sha256(f"{n}:{i}".encode()).hexdigest(),
        })
    return rows, qmat, qtexts


def create_pool(sessions, name: str, rows: list[dict]) -> None:
    from sqlalchemy import insert

    from app.store.models import Example, Pool

    with sessions() as s:
        pool = Pool(name=name, domain="math", prompt_format="pot", selection_params={}, version=1)
        s.add(pool)
        s.flush()
        for start in range(0, len(rows), 5000):
            s.execute(insert(Example), [{**r, "pool_id": pool.id} for r in rows[start:start + 5000]])
        s.commit()


def concepts_for(q: str) -> str:
    """Stand-in LLM concepts for a test question (served as an LLM-cache hit would be)."""
    return CONCEPT_TEXTS[int(hashlib.md5(q.encode()).hexdigest(), 16) % len(CONCEPT_TEXTS)]


def rough_for_factory(answers: list[str]):
    def rough_for(q: str) -> str:
        j = int(hashlib.md5(q.encode()).hexdigest(), 16) % len(answers)
        return "\n".join(f"step_{k} = {line[:60]!r}" for k, line in enumerate(answers[j].split("\n")[:-1])) + "\nans = 0"

    return rough_for


def index_vectors(engine, m: int, ef_construction: int) -> None:
    """pgvector: fill the question_vector column from the blobs just written, then build the
    HNSW index once over all of them (faster than growing it row by row) and refresh the
    planner's statistics."""
    from sqlalchemy import text

    from app.store import pgvector

    with engine.begin() as conn:
        dim = pgvector.column_dim(conn)
        conn.execute(text(f"DROP INDEX IF EXISTS {pgvector.INDEX}"))
        pgvector.backfill(conn, dim)
        conn.execute(text("SET LOCAL maintenance_work_mem = '1GB'"))
        pgvector.create_index(conn, m=m, ef_construction=ef_construction)
    with engine.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
        conn.execute(text("VACUUM ANALYZE examples"))


def start_pgserver():
    """(admin URL, server handle) of a PostgreSQL 16 with pgvector in a temp dir."""
    import pgserver

    root = tempfile.mkdtemp(prefix="bench-pgserver-")
    server = pgserver.get_server(os.path.join(root, "pgdata"), cleanup_mode="delete")
    return server.get_uri().replace("postgresql://", "postgresql+psycopg://", 1), server


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def serve_child(url: str, port: int, base: int):
    """The API in its own process (this file with --serve), the LLM texts as cache hits."""
    import subprocess

    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    proc = subprocess.Popen([sys.executable, __file__, "--serve", url, "--port", str(port), "--base", str(base)],
                            env=env, stdout=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    if "ready" not in line:
        proc.kill()
        raise RuntimeError(f"bench API did not start: {line!r}")
    return proc


def child_main(url: str, port: int, base: int) -> int:
    from app.config import Settings
    from app.main import create_app
    from app.selection import SelectionService, StaticFeatures, params_from_settings
    from app.services import build_services

    settings = Settings(database={"url": url}, llm={"start": "lazy"}, sandbox={"prestart": False})
    _, answers, _ = load_gsm8k(Path(settings.paths.data_dir))
    services = build_services(settings)
    services.use("selection", SelectionService(
        services.sessions, services.embedder,
        StaticFeatures(default_concepts=concepts_for, default_rough_answer=rough_for_factory(answers[:base]),
                       name="cached-llm"),
        defaults=params_from_settings(settings), hnsw_ef_search=settings.selection.hnsw_ef_search))
    app = create_app(services=services)
    server, thread = start_server(app, port)
    print("ready", flush=True)
    thread.join()
    return 0


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def start_server(app, port: int):
    import uvicorn

    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning",
                                           access_log=False, lifespan="on"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 180
    while not server.started:
        if time.monotonic() > deadline or not thread.is_alive():
            raise RuntimeError("uvicorn did not start")
        time.sleep(0.05)
    return server, thread


class LangChainEmbedder:
    """The same sentence-transformers model behind LangChain's Embeddings interface; documents
    already embedded for the pool are looked up rather than re-encoded (building the store is
    not what is timed)."""

    def __init__(self, embedder, known: dict[str, np.ndarray]):
        from langchain_core.embeddings import Embeddings

        class _E(Embeddings):
            def embed_documents(_self, texts):
                return [known[t].tolist() if t in known else embedder.encode([t])[0].tolist() for t in texts]

            def embed_query(_self, text):
                return embedder.encode([text])[0].tolist()

        self.lc = _E()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="1000,10000", help="pool sizes, comma-separated")
    ap.add_argument("--requests", type=int, default=150, help="measured questions per size")
    ap.add_argument("--warmup", type=int, default=10)
    ap.add_argument("--base", type=int, default=2000,
                    help="distinct GSM8K train texts embedded; larger pools reuse them, perturbed")
    ap.add_argument("--no-langchain", action="store_true")
    ap.add_argument("--cache-dir", default=str(Path(tempfile.gettempdir()) / "exemplar-bench-select"))
    ap.add_argument("--backend", choices=["sqlite", "pgvector"], default="sqlite")
    ap.add_argument("--database-url", default=None,
                    help="pgvector: an empty PostgreSQL database with pgvector (default: pgserver)")
    ap.add_argument("--hnsw-m", type=int, default=None, help="pgvector: the index's m "
                    "(default: the migration's)")
    ap.add_argument("--hnsw-ef-construction", type=int, default=None,
                    help="pgvector: the index's ef_construction (default: the migration's)")
    ap.add_argument("--recall-ef-search", default=None,
                    help="pgvector: hnsw.ef_search values (comma-separated) to measure the "
                    "candidates' recall and query time at (default: the service's setting)")
    ap.add_argument("--batch", type=int, default=32, help="questions per /v1/select:batch request")
    ap.add_argument("--batch-rounds", type=int, default=3)
    ap.add_argument("--serve", default=None, help=argparse.SUPPRESS)  # internal: the API child
    ap.add_argument("--port", type=int, default=0, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.serve:
        return child_main(args.serve, args.port, args.base)
    sizes = [int(s) for s in args.sizes.split(",") if s]
    if args.backend == "pgvector" and 1000 not in sizes:
        sizes = [1000] + sizes  # the memory reference

    import httpx

    from app.config import Settings
    from app.embedders.loading import load_embedder
    from app.store import pgvector
    from app.store.db import make_engine, make_sessionmaker
    from app.store.migrate import upgrade

    settings0 = Settings()
    questions, answers, test_questions = load_gsm8k(Path(settings0.paths.data_dir))
    train_tail = questions[args.base:]  # never in a pool's first copy: fresh test questions too
    questions, answers = questions[:args.base], answers[:args.base]
    embedder = load_embedder()
    cache_dir = Path(args.cache_dir)
    print(f"embedding {len(questions)} GSM8K train questions once...", flush=True)
    qv = cached_encode(embedder, questions, cache_dir, "questions")
    # Answer vectors only enter the timing through their shape (one pass per metric), so they
    # are the question vectors perturbed rather than a second long encode of the GSM8K answers.
    noise = np.random.default_rng(1).normal(scale=0.05, size=qv.shape).astype(np.float32)
    av = (qv + noise) / np.linalg.norm(qv + noise, axis=1, keepdims=True)
    cv = cached_encode(embedder, CONCEPT_TEXTS, cache_dir, "concepts")

    # stand-in LLM texts for each test question: a concept list and a rough program, served as
    # cache hits would be (instantly), so only their embedding is paid for
    rough_for = rough_for_factory(answers)

    server = None
    if args.backend == "pgvector":
        if args.database_url:
            url = args.database_url
        else:
            from sqlalchemy import text

            admin_url, server = start_pgserver()
            with make_engine(admin_url).connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
                conn.execute(text("CREATE DATABASE bench"))
            url = admin_url.replace("/postgres?", "/bench?", 1)
    else:
        url = f"sqlite:///{Path(tempfile.mkdtemp(prefix='bench-select-')) / 'bench.db'}"
    upgrade(url)
    engine = make_engine(url)
    sessions = make_sessionmaker(engine)
    if args.backend == "pgvector" and pgvector.indexed_dim(engine) is None:
        raise SystemExit(f"--backend pgvector: the database at {url} has no pgvector column")
    rng = np.random.default_rng(0)
    ef_search = Settings().selection.hnsw_ef_search
    recall_efs = [int(x) for x in (args.recall_ef_search or str(ef_search)).split(",") if x]
    hnsw = (args.hnsw_m or pgvector.HNSW_M, args.hnsw_ef_construction or pgvector.HNSW_EF_CONSTRUCTION)

    # every pool first: the API starts after, so its first request per pool is a cold one
    pools: dict[int, tuple] = {}
    for n in sizes:
        t = time.perf_counter()
        rows, qmat, qtexts = pool_rows(n, questions, answers, qv, av, cv, rng)
        create_pool(sessions, f"bench-{n}", rows)
        amat = np.frombuffer(b"".join(r["answer_embedding"] for r in rows), dtype="<f4").reshape(n, -1)
        cmat = np.frombuffer(b"".join(r["concepts_embedding"] for r in rows), dtype="<f4").reshape(n, -1)
        del rows
        pools[n] = (qmat, amat, cmat, qtexts)
        print(f"pool of {n:,}: written in {time.perf_counter() - t:.0f}s", flush=True)
    if args.backend == "pgvector":
        t = time.perf_counter()
        index_vectors(engine, *hnsw)
        print(f"pgvector column filled and HNSW index (m {hnsw[0]}, ef_construction {hnsw[1]}) "
              f"built in {time.perf_counter() - t:.0f}s", flush=True)

    port = free_port()
    t = time.perf_counter()
    api = serve_child(url, port, args.base)
    print(f"API process started in {time.perf_counter() - t:.1f}s (pid {api.pid}, "
          f"{rss_mb(api.pid):.0f} MB resident)", flush=True)
    client = httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=120)

    results: dict[int, dict[str, list[float]]] = {}
    extra: dict[int, dict[str, float]] = {}
    try:
        for size_index, n in enumerate(sizes):
            # questions are fresh for every size: question features are cached across pools
            per_size = 1 + args.warmup + args.requests
            fresh = (train_tail + test_questions)[size_index * per_size:(size_index + 1) * per_size]
            qmat, amat, cmat, qtexts = pools[n]
            name = f"bench-{n}"
            print(f"\npool of {n:,} ({args.backend}):", flush=True)
            modes: dict[str, callable] = {}

            def floor_one(q, qmat=qmat):
                v = embedder.encode([q])[0]
                return int(np.argmax(qmat @ v))

            def floor_three(q, qmat=qmat, amat=amat, cmat=cmat):
                v = embedder.encode([q, concepts_for(q), rough_for(q)])
                return int(np.argmax(qmat @ v[0] + cmat @ v[1] + amat @ v[2]))

            def select(q, strategy="scheme1", name=name):
                r = client.post("/v1/select", json={"pool": name, "question": q, "strategy": strategy})
                if r.status_code != 200:
                    raise RuntimeError(r.text)
                return len(r.json()["examples"])

            seen_q = test_questions[-1]
            fresh = [q for q in fresh if q != seen_q]
            modes["floor 1 pass"] = floor_one
            modes["floor 3 texts"] = floor_three
            modes["/select scheme1"] = select
            modes["/select top_k"] = lambda q, select=select: select(q, "top_k")
            # a trailing space: same encode, but not top_k's cached features (same key otherwise)
            modes["/select mmr"] = lambda q, select=select: select(q + " ", "mmr")
            modes["/select seen"] = lambda q, select=select: select(seen_q)
            if not args.no_langchain:
                from langchain_core.example_selectors import (
                    MaxMarginalRelevanceExampleSelector,
                    SemanticSimilarityExampleSelector,
                )
                from langchain_core.vectorstores import InMemoryVectorStore

                t = time.perf_counter()
                lc_emb = LangChainEmbedder(embedder, dict(zip(qtexts, qmat))).lc
                store = InMemoryVectorStore(lc_emb)
                store.add_texts(qtexts, metadatas=[{"question": q} for q in qtexts])
                print(f"  LangChain InMemoryVectorStore built in {time.perf_counter() - t:.1f}s", flush=True)
                sem = SemanticSimilarityExampleSelector(vectorstore=store, k=4, input_keys=["question"])
                mmr = MaxMarginalRelevanceExampleSelector(vectorstore=store, k=4, fetch_k=20, input_keys=["question"])
                modes["LangChain semantic"] = lambda q, sem=sem: len(sem.select_examples({"question": q}))
                modes["LangChain MMR"] = lambda q, mmr=mmr: len(mmr.select_examples({"question": q}))

            # the API's first request to this pool (sqlite: loads the pool matrix)
            t = time.perf_counter()
            r = client.post("/v1/select", json={"pool": name, "question": fresh[0], "strategy": "scheme1"})
            first_ms = 1000 * (time.perf_counter() - t)
            if r.status_code != 200:
                raise RuntimeError(r.text)
            print(f"  first /select after the API started: {first_ms:.0f} ms (server side: "
                  f"{r.json()['timings_ms']}; 'features' is the encoder)", flush=True)
            for q in fresh[1:1 + args.warmup]:
                for fn in modes.values():
                    fn(q)
            timings: dict[str, list[float]] = {m: [] for m in modes}
            names = list(modes)
            pool_qs = fresh[1 + args.warmup:]
            for i, q in enumerate(pool_qs):
                order = names[i % len(names):] + names[:i % len(names)]  # rotate who goes first
                for m in order:
                    t0 = time.perf_counter()
                    modes[m](q)
                    timings[m].append(1000 * (time.perf_counter() - t0))
            results[n] = timings
            extra[n] = {"first_ms": first_ms, "rss_mb": rss_mb(api.pid)}
            for strategy in BATCH_STRATEGIES:
                extra[n].update(batch_throughput(client, name, pool_qs, args.batch, args.batch_rounds,
                                                 strategy))
            report_size(n, timings)
            for strategy in BATCH_STRATEGIES:
                b, one = extra[n][f"{strategy} batch_qps"], extra[n][f"{strategy} single_qps"]
                print(f"  {strategy}, {args.batch} questions: /select:batch {b:.1f} q/s, "
                      f"{args.batch} single /select {one:.1f} q/s: batch / single {b / one:.2f}x", flush=True)
            print(f"  API resident memory after this pool: {extra[n]['rss_mb']:.0f} MB", flush=True)
            if args.backend == "pgvector":
                print(f"  pgvector candidates (40 fetched, as for K = 32) over {min(50, len(pool_qs))} "
                      "questions: recall of the exact top 32 | of the rows within the exact 32nd's "
                      "distance (+1e-6; ties) | the query's time", flush=True)
                for ef in recall_efs:
                    r = candidate_recall(sessions, name, qmat, pool_qs, embedder, ef)
                    print(f"    ef_search {ef:4d}: mean {r['recall'][0]:.3f} min {r['recall'][1]:.3f} | "
                          f"mean {r['within'][0]:.3f} min {r['within'][1]:.3f} | "
                          f"p50 {r['p50_ms']:.1f} ms p90 {r['p90_ms']:.1f} ms", flush=True)
    finally:
        client.close()
        api.terminate()
        api.wait(timeout=30)
        engine.dispose()
        if server is not None:
            server.cleanup()
            shutil.rmtree(server.pgdata.parent, ignore_errors=True)
    summary(results, extra)
    return 0


def batch_throughput(client, name: str, questions: list[str], batch: int, rounds: int,
                     strategy: str = "scheme1") -> dict:
    """Questions per second: one /v1/select:batch of `batch` questions against `batch` single
    /v1/select calls in a row. Each round's questions carry a round and side tag, so neither
    side meets a question whose features the service has cached."""
    base = (questions * (batch // max(len(questions), 1) + 1))[:batch]
    spent = {"batch": 0.0, "single": 0.0}

    def run_batch(qs):
        r = client.post("/v1/select:batch", json={"pool": name, "strategy": strategy,
                                                  "questions": [{"question": q} for q in qs]})
        if r.status_code != 200 or len(r.json()["results"]) != len(qs):
            raise RuntimeError(r.text[:500])

    def run_single(qs):
        for q in qs:
            r = client.post("/v1/select", json={"pool": name, "question": q, "strategy": strategy})
            if r.status_code != 200:
                raise RuntimeError(r.text[:500])

    run_batch([f"{q} [warm]" for q in base[:4]])
    for i in range(rounds):
        sides = [("batch", run_batch), ("single", run_single)]
        for side, fn in (sides if i % 2 == 0 else sides[::-1]):
            qs = [f"{q} [{strategy} {side} {i}]" for q in base]
            t = time.perf_counter()
            fn(qs)
            spent[side] += time.perf_counter() - t
    total = batch * rounds
    return {f"{strategy} batch_qps": total / spent["batch"], f"{strategy} single_qps": total / spent["single"]}


def candidate_recall(sessions, name: str, qmat: np.ndarray, questions: list[str], embedder,
                     ef_search: int, k: int = 32, fetch: int = 40) -> dict:
    """The rows the index hands the service (`fetch`, as it fetches for K = `k`) against the
    exact top `k` by relevance, over the first 50 measured questions: "recall" counts the exact
    top k's rows among them, "within" any row no farther than the exact k-th (+1e-6: rows tied
    with the k-th are as good), both (mean, worst); and the query's p50 / p90 time."""
    from sqlalchemy import select

    from app.store import pgvector
    from app.store.models import Example, Pool

    vectors = embedder.encode(questions[:50])
    with sessions() as s:
        pool_id = s.scalar(select(Pool.id).where(Pool.name == name))
        ids = np.array(s.scalars(select(Example.id).where(Example.pool_id == pool_id).order_by(Example.id)).all())
        row_of = {int(e): i for i, e in enumerate(ids)}
        recall, within, times = [], [], []
        for v in vectors:
            v64 = v.astype(np.float64)
            # float32 for the whole pool, float64 (tie-exact) for the few rows that matter
            near = np.argpartition(-(qmat @ v), min(8 * k, len(qmat) - 1))[:8 * k]
            near_distance = 1.0 - qmat[near].astype(np.float64) @ v64
            order = np.argsort(near_distance, kind="stable")[:k]
            top, worst = near[order], near_distance[order[-1]] + 1e-6
            t = time.perf_counter()
            got = pgvector.nearest_ids(s, pool_id, v, fetch, ef_search=ef_search)
            times.append(1000 * (time.perf_counter() - t))
            s.rollback()
            recall.append(len(set(ids[top].tolist()) & set(got)) / k)
            got_distance = 1.0 - qmat[[row_of[e] for e in got]].astype(np.float64) @ v64
            within.append(min(k, int(np.sum(got_distance <= worst))) / k)
    return {"recall": (float(np.mean(recall)), float(np.min(recall))),
            "within": (float(np.mean(within)), float(np.min(within))),
            "p50_ms": percentile(times, 50), "p90_ms": percentile(times, 90)}


def report_size(n: int, timings: dict[str, list[float]]) -> None:
    f1 = percentile(timings["floor 1 pass"], 50)
    f3 = percentile(timings["floor 3 texts"], 50)
    print(f"  {'':22} {'p50 ms':>8} {'p99 ms':>8} {'p50/floor1':>10} {'p50/floor3':>10}")
    for m, xs in timings.items():
        p50, p99 = percentile(xs, 50), percentile(xs, 99)
        print(f"  {m:22} {p50:8.1f} {p99:8.1f} {p50 / f1:10.2f} {p50 / f3:10.2f}")


def summary(results: dict[int, dict[str, list[float]]], extra: dict[int, dict]) -> None:
    print("\nsummary (p50 ratios, same run):")
    smallest = min(extra) if extra else None
    for n, t in results.items():
        s1 = percentile(t["/select scheme1"], 50)
        tk = percentile(t["/select top_k"], 50)
        f1 = percentile(t["floor 1 pass"], 50)
        f3 = percentile(t["floor 3 texts"], 50)
        line = (f"  {n:>7,}: scheme1 / its floor (3 texts) {s1 / f3:.2f}x (goal <= 1.3), "
                f"top_k / floor (1 pass) {tk / f1:.2f}x")
        if "LangChain MMR" in t:
            line += (f", LangChain MMR / scheme1 {percentile(t['LangChain MMR'], 50) / s1:.2f}x (goal >= 2 at 10k)"
                     f", LangChain MMR / our mmr {percentile(t['LangChain MMR'], 50) / percentile(t['/select mmr'], 50):.2f}x"
                     f", LangChain semantic / top_k {percentile(t['LangChain semantic'], 50) / tk:.2f}x")
        print(line)
        e = extra.get(n, {})
        for strategy in BATCH_STRATEGIES:
            if f"{strategy} batch_qps" in e:
                b, one = e[f"{strategy} batch_qps"], e[f"{strategy} single_qps"]
                print(f"           /select:batch throughput / single /select, {strategy}: {b / one:.2f}x "
                      f"({b:.1f} against {one:.1f} questions/s)")
        print(f"           first /select after start {e.get('first_ms', float('nan')):.0f} ms (goal <= 1000 at 100k), "
              f"top_k p50 {tk:.1f} ms (goal <= 40), scheme1 / floor {s1 / f3:.2f}x (goal <= 1.1), API resident "
              f"{e.get('rss_mb', float('nan')):.0f} MB ({e.get('rss_mb', float('nan')) - extra[smallest]['rss_mb']:+.0f} MB "
              f"against the {smallest:,} pool; goal within 50)")


if __name__ == "__main__":
    sys.exit(main())
