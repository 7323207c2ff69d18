"""docker/smoke.sh's client: a user's session against the compose stack, from a container on its
network, through the API replicas (each step on another replica, so a pool written through one
must be seen by the next request to any other).

    python smoke_client.py session http://exemplar-smoke_api_1:8000 http://exemplar-smoke_api_2:8000
    python smoke_client.py submit-long URL       # a long tabletop job; prints its id once running
    python smoke_client.py handed-back URL ID    # the job is queued again (its workers stopped)
    python smoke_client.py finished URL ID       # ... and another worker ran it to the end

The stack's API asks for keys (it listens on 0.0.0.0): EXEMPLAR_SMOKE_API_KEY is a write key
(docker/smoke.sh makes one with `exemplar keys create`), sent as `Authorization: Bearer`.

Exits non-zero at the first step that does not do what a user expects.
"""

from __future__ import annotations

import itertools
import json
import os
import sys
import time
import uuid

import httpx

API_KEY = os.environ.get("EXEMPLAR_SMOKE_API_KEY", "")


def client(url: str, timeout: float) -> httpx.Client:
    headers = {"Authorization": f"Bearer {API_KEY}"} if API_KEY else {}
    return httpx.Client(base_url=url, timeout=timeout, headers=headers)

EXAMPLES = [
    {"question": "Tom has 3 apples and buys 2 more. How many apples does he have?",
     "answer": "apples = 3\nbought = 2\nans = apples + bought"},
    {"question": "A box holds 6 eggs. How many eggs are in 4 boxes?",
     "answer": "per_box = 6\nboxes = 4\nans = per_box * boxes"},
    {"question": "Sara had 20 dollars and spent 7. How much money is left?",
     "answer": "money = 20\nspent = 7\nans = money - spent"},
    {"question": "A pen costs 3 dollars. How much do 5 pens cost?",
     "answer": "price = 3\npens = 5\nans = price * pens"},
    {"question": "There are 12 cookies shared by 4 children. How many does each child get?",
     "answer": "cookies = 12\nchildren = 4\nans = cookies / children"},
]


def step(name: str):
    def wrap(fn):
        def run(*args, **kwargs):
            started = time.monotonic()
            out = fn(*args, **kwargs)
            print(f"ok   {name} ({time.monotonic() - started:.1f} s)", flush=True)
            return out
        return run
    return wrap


def check(cond: bool, what: str, body: object = None) -> None:
    if not cond:
        detail = json.dumps(body, indent=1)[:2000] if body is not None else ""
        raise SystemExit(f"FAIL {what}\n{detail}")


def answer(resp: httpx.Response, status: int = 200) -> dict:
    try:
        body = resp.json()
    except ValueError:
        body = resp.text
    check(resp.status_code == status, f"{resp.request.method} {resp.request.url}: HTTP "
          f"{resp.status_code}, expected {status}", body)
    return body


@step("every API replica is ready (database, embedder, LLM, sandbox)")
def wait_ready(clients: list[httpx.Client], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    for c in clients:
        while True:
            try:
                r = c.get("/readyz")
                if r.status_code == 200:
                    break
                last = r.json()
            except httpx.HTTPError as exc:
                last = repr(exc)
            check(time.monotonic() < deadline, f"{c.base_url} not ready in {timeout_s:.0f} s", last)
            time.sleep(3)


@step("without a key the API answers 401")
def needs_key(url: str) -> None:
    with httpx.Client(base_url=url, timeout=60) as anonymous:
        answer(anonymous.get("/v1/pools"), 401)


@step("create a pool")
def create_pool(c: httpx.Client, pool: str) -> None:
    body = answer(c.post("/v1/pools", json={"name": pool, "domain": "math"}), 201)
    check(body.get("name") == pool, "the created pool has its name", body)


@step("import examples (JSONL)")
def import_examples(c: httpx.Client, pool: str) -> None:
    jsonl = "\n".join(json.dumps(e) for e in EXAMPLES) + "\n"
    body = answer(c.post(f"/v1/pools/{pool}/import", content=jsonl.encode()))
    check(body.get("created") == len(EXAMPLES), f"{len(EXAMPLES)} examples created", body)


@step("another replica lists them with their embeddings")
def list_examples(c: httpx.Client, pool: str) -> None:
    body = answer(c.get(f"/v1/pools/{pool}/examples", params={"limit": 10}))
    items = body.get("items", body if isinstance(body, list) else [])
    check(len(items) == len(EXAMPLES), "every imported example is listed", body)
    dims = {i.get("embedding", {}).get("dim") for i in items}
    check(dims == {384}, "384-dimensional embeddings", body)


@step("select examples for a new question (scheme 1, the LLM's features)")
def select(c: httpx.Client, pool: str) -> None:
    body = answer(c.post("/v1/select", json={
        "pool": pool, "question": "A shop sells 12 pens a day for 5 days. How many pens?"}),)
    check(len(body.get("examples", [])) >= 1, "at least one example chosen", body)
    check(body.get("candidates", 0) >= 1, "candidates found", body)
    print(f"     chose {len(body['examples'])} of {body['candidates']} candidates; "
          f"{body['llm_calls']} LLM calls; stop: {body['stop_reason']}; "
          f"llm_errors: {body['llm_errors']}", flush=True)


@step("execute a Python answer in the sandbox")
def execute(c: httpx.Client) -> None:
    body = answer(c.post("/v1/execute", json={"kind": "python", "code": "ans = 12 * 5",
                                               "expected": 60}))
    check(body.get("correct") is True and body.get("error") is None, "12 * 5 == 60", body)


@step("the sandbox keeps the service's secrets out of reach")
def hostile(c: httpx.Client) -> None:
    body = answer(c.post("/v1/execute", json={
        "kind": "python", "code": "ans = open('/proc/1/environ').read()"}))
    check(body.get("error") is not None and "exemplar" not in str(body.get("ans")),
          "reading the service's environment fails", body)


@step("/readyz: the sandbox runs with namespaces+seccomp")
def sandbox_level(c: httpx.Client) -> dict:
    body = answer(c.get("/readyz"))
    sandbox = body["checks"]["sandbox"]
    check(sandbox.get("started") is True and sandbox.get("level") == "namespaces+seccomp",
          "the started sandbox pool reports namespaces+seccomp", sandbox)
    return body


@step("a tabletop job through the API, run by a worker")
def tabletop(c: httpx.Client, timeout_s: float) -> None:
    r = c.post("/v1/execute", params={"wait": "true"}, json={
        "kind": "tabletop", "code": 'put_first_on_second("red block", "blue bowl")',
        "scene": {"objects": ["red block", "blue bowl"], "seed": 1}})
    check(r.status_code in (201, 202), f"tabletop submit: HTTP {r.status_code}", r.text)
    job = r.json()
    deadline = time.monotonic() + timeout_s
    while job["status"] not in ("succeeded", "failed", "cancelled"):
        check(time.monotonic() < deadline, f"job {job['id']} still {job['status']}", job)
        time.sleep(1)
        job = answer(c.get(f"/v1/jobs/{job['id']}"))
    check(job["status"] == "succeeded", "the tabletop job succeeded", job)
    poses = job["result"]["final_poses"]
    block, bowl = poses["red block"]["position"], poses["blue bowl"]["position"]
    gap = ((block[0] - bowl[0]) ** 2 + (block[1] - bowl[1]) ** 2) ** 0.5
    check(gap < 0.05, f"the red block ended in the blue bowl ({gap * 100:.1f} cm apart)", poses)
    check(len(job["images"]) >= 1, "the job has renders", job)
    png = c.get(f"/v1/jobs/{job['id']}/images/{job['images'][0]['name']}")
    check(png.status_code == 200 and png.content[:4] == b"\x89PNG", "a render is a PNG", png.status_code)
    print(f"     job {job['id']}: {job['status']} after {job['attempts']} attempt(s), "
          f"block {gap * 100:.1f} cm from the bowl's centre, {len(job['images'])} render(s)",
          flush=True)


@step("/readyz lists both workers")
def workers(c: httpx.Client, want: int) -> None:
    body = answer(c.get("/readyz"))
    check(len(body.get("workers", [])) >= want, f"{want} workers seen lately", body.get("workers"))
    print("     " + ", ".join(f"{w['host']} (pid {w['pid']}, LLM {w['llm_endpoint']})"
                              for w in body["workers"]), flush=True)


LONG_ACTIONS = 120  # far more than a worker's shutdown grace (10 s) lets finish


@step("a long tabletop job is running on a worker")
def submit_long(c: httpx.Client) -> str:
    code = "for _ in range(%d):\n    put_first_on_second('red block', 'blue bowl')\n" % LONG_ACTIONS
    job = answer(c.post("/v1/execute", json={
        "kind": "tabletop", "code": code, "scene": {"objects": ["red block", "blue bowl"], "seed": 2},
        "timeout_s": 600, "max_actions": LONG_ACTIONS + 10}), 202)
    deadline = time.monotonic() + 120
    while not (job["status"] == "running" and job.get("progress")):
        check(job["status"] in ("queued", "running"), "the long job is queued or running", job)
        check(time.monotonic() < deadline, "the long job started within 120 s", job)
        time.sleep(0.5)
        job = answer(c.get(f"/v1/jobs/{job['id']}"))
    print(f"     job {job['id']}: {job['status']}, progress {job['progress']}", flush=True)
    return job["id"]


@step("its worker stopped and handed it back to the queue")
def handed_back(c: httpx.Client, job_id: str) -> None:
    job = answer(c.get(f"/v1/jobs/{job_id}"))
    check(job["status"] == "queued", "the job is queued again, not failed or lost", job)
    print(f"     job {job_id}: {job['status']} after {job['attempts']} attempt(s)", flush=True)


@step("another worker ran the handed-back job to the end")
def finished(c: httpx.Client, job_id: str, timeout_s: float = 600) -> None:
    deadline = time.monotonic() + timeout_s
    job = answer(c.get(f"/v1/jobs/{job_id}"))
    while job["status"] not in ("succeeded", "failed", "cancelled"):
        check(time.monotonic() < deadline, f"job {job_id} still {job['status']}", job)
        time.sleep(1)
        job = answer(c.get(f"/v1/jobs/{job_id}"))
    # A hand-back is not a failed attempt: the restarted worker's run is counted as the first.
    check(job["status"] == "succeeded", "the handed-back job succeeded",
          {k: job[k] for k in ("status", "attempts", "error")})
    done = len(job["result"]["actions"])
    check(done == LONG_ACTIONS, f"all {LONG_ACTIONS} actions ran ({done})", job["result"].get("error"))
    print(f"     job {job_id}: {job['status']} (attempts counted: {job['attempts']}), {done} actions",
          flush=True)


def session(urls: list[str]) -> None:
    clients = [client(u, timeout=180) for u in urls]
    replica = itertools.cycle(clients)
    pool = f"smoke-{uuid.uuid4().hex[:8]}"
    wait_ready(clients, timeout_s=300)
    needs_key(urls[0])
    create_pool(next(replica), pool)
    import_examples(next(replica), pool)
    list_examples(next(replica), pool)
    select(next(replica), pool)
    c = next(replica)
    execute(c)
    hostile(c)
    body = sandbox_level(c)
    print(f"     sandbox: {json.dumps(body['checks']['sandbox'])}", flush=True)
    tabletop(next(replica), timeout_s=240)
    workers(clients[0], want=2)
    print(f"smoke: the session passed on {len(clients)} API replica(s)", flush=True)


def main(argv: list[str]) -> int:
    mode, args = (argv[1], argv[2:]) if len(argv) > 1 else ("session", [])
    if mode == "session":
        session(args or ["http://api:8000"])
        return 0
    c = client(args[0], timeout=60)
    if mode == "submit-long":
        print(f"job-id {submit_long(c)}", flush=True)
    elif mode == "handed-back":
        handed_back(c, args[1])
    elif mode == "finished":
        finished(c, args[1])
    else:
        raise SystemExit(f"unknown mode {mode!r}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
