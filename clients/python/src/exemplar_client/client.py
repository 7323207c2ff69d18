"""`ExemplarClient` (sync) and `AsyncExemplarClient` (asyncio), both on httpx.

Each API operation is a method named as its operationId in openapi.yaml, taking the request
body as a model from `exemplar_client.models`, a dict, or keyword fields, and returning the
response model. Answers of 429 and 503 are retried (`max_retries`), after the answer's
Retry-After when it has one; any other error status raises an `ApiError` subclass with the
service's `detail` and `field`.

    with ExemplarClient("http://127.0.0.1:8000", api_key="exk_...") as client:
        client.create_pool(name="gsm8k", domain="math")
        client.add_examples("gsm8k", [{"question": "2 + 3?", "answer": "ans = 2 + 3"}])
        chosen = client.select_examples(pool="gsm8k", question="4 + 5?", strategy="scheme1")
        job = client.wait_for(client.execute_tabletop("say('hi')", scene={"objects": []}))
"""

from __future__ import annotations

import asyncio
import json
import os
import time
from collections.abc import AsyncIterator, Iterable, Iterator, Mapping
from typing import Any, TypeVar

import httpx

from exemplar_client import _calls as c
from exemplar_client import models as m
from exemplar_client.errors import JobFailedError, JobTimeoutError, error_for

T = TypeVar("T")

DEFAULT_BASE_URL = "http://127.0.0.1:8000"
Body = Mapping[str, Any] | None


def _headers(api_key: str | None, extra: Mapping[str, str] | None) -> dict[str, str]:
    headers = {"user-agent": "exemplar-client", **(extra or {})}
    key = api_key if api_key is not None else os.environ.get("EXEMPLAR_API_KEY")
    if key:
        headers["authorization"] = f"Bearer {key}"
    return headers


class _Settings:
    def __init__(self, max_retries: int, backoff_s: float, max_backoff_s: float,
                 poll_s: float) -> None:
        self.max_retries = max_retries
        self.backoff_s = backoff_s
        self.max_backoff_s = max_backoff_s
        self.poll_s = poll_s
        self.max_wait_s: float | None = None  # read from the server's schema on first use


class ExemplarClient:
    """A synchronous client. `api_key` defaults to $EXEMPLAR_API_KEY; `http` lets a caller
    pass a configured `httpx.Client` (then its base URL and headers are used as they are)."""

    def __init__(self, base_url: str = DEFAULT_BASE_URL, *, api_key: str | None = None,
                 timeout: float = 60.0, max_retries: int = 3, backoff_s: float = 0.5,
                 max_backoff_s: float = 30.0, poll_s: float = 1.0,
                 headers: Mapping[str, str] | None = None, http: httpx.Client | None = None,
                 transport: httpx.BaseTransport | None = None) -> None:
        self._own = http is None
        self.http = http or httpx.Client(base_url=base_url, timeout=timeout, transport=transport,
                                         headers=_headers(api_key, headers))
        self._s = _Settings(max_retries, backoff_s, max_backoff_s, poll_s)

    def close(self) -> None:
        if self._own:
            self.http.close()

    def __enter__(self) -> ExemplarClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _send(self, call: c.Call[T]) -> T:
        for attempt in range(self._s.max_retries + 1):
            response = self.http.request(call.method, call.path, params=call.params,
                                         json=call.json, content=call.content,
                                         headers=dict(call.headers))
            if response.status_code in call.ok:
                return call.parse(response)
            if (call.retry and response.status_code in c.RETRY_STATUSES
                    and attempt < self._s.max_retries):
                time.sleep(c.retry_delay(response, attempt, self._s.backoff_s, self._s.max_backoff_s))
                continue
            raise error_for(response)
        raise AssertionError("unreachable")

    # --- health ---------------------------------------------------------------------------
    def get_health(self) -> m.AliveOut:
        return self._send(c.get_health())

    def get_readiness(self) -> m.ReadyOut:
        """Ready or not (a 503 "not ready" is an answer here, not an error)."""
        return self._send(c.get_readiness())

    def get_metrics(self) -> str:
        return self._send(c.get_metrics())

    # --- pools ----------------------------------------------------------------------------
    def list_pools(self) -> m.PoolList:
        return self._send(c.list_pools())

    def create_pool(self, body: m.PoolIn | Body = None, /, **fields: Any) -> m.PoolOut:
        return self._send(c.create_pool(body, fields))

    def get_pool(self, name: str) -> m.PoolOut:
        return self._send(c.get_pool(name))

    def delete_pool(self, name: str) -> None:
        return self._send(c.delete_pool(name))

    def update_pool(self, name: str, body: m.PoolPatch | Body = None, /, **fields: Any) -> m.PoolOut:
        """Change `require_approval` or `description`; the fields left out stay."""
        return self._send(c.update_pool(name, body, fields))

    def import_examples(self, name: str, data: str | bytes, *, format: str = "auto",
                        content_type: str = "application/x-ndjson",
                        dry_run: bool = False) -> m.ImportOut:
        """With `dry_run`, the same report (created, duplicates, rejected) and nothing stored."""
        return self._send(c.import_examples(name, data, format, content_type, dry_run))

    def export_pool(self, name: str) -> list[dict[str, Any]]:
        """The pool as JSONL records (what `import_examples` reads back)."""
        return self._send(c.export_pool(name))

    def reembed_pool(self, name: str) -> m.JobOut:
        return self._send(c.reembed_pool(name))

    # --- examples -------------------------------------------------------------------------
    def add_examples(self, name: str, examples: m.ExampleBatchIn | Iterable[m.ExampleIn | Mapping[str, Any]]) -> m.AddExamplesOut:
        return self._send(c.add_examples(name, examples))

    def list_examples(self, name: str, *, origin: str | None = None, q: str | None = None,
                      metadata: list[str] | None = None, cursor: str | None = None,
                      limit: int | None = None, include_embeddings: bool = False,
                      review_state: str | None = None) -> m.ExamplePage:
        return self._send(c.list_examples(name, origin=origin, q=q, metadata=metadata or None,
                                          cursor=cursor, limit=limit,
                                          include_embeddings=include_embeddings or None,
                                          review_state=review_state))

    def iter_examples(self, name: str, *, origin: str | None = None, q: str | None = None,
                      metadata: list[str] | None = None, limit: int | None = None,
                      include_embeddings: bool = False,
                      review_state: str | None = None) -> Iterator[m.ExampleOut]:
        """Every matching example, page after page (`limit` is the page size)."""
        cursor = None
        while True:
            page = self.list_examples(name, origin=origin, q=q, metadata=metadata, cursor=cursor,
                                      limit=limit, include_embeddings=include_embeddings,
                                      review_state=review_state)
            yield from page.items
            if not page.next_cursor:
                return
            cursor = page.next_cursor

    def get_example(self, name: str, example_id: int, *, include_embeddings: bool = False) -> m.ExampleOut:
        return self._send(c.get_example(name, example_id, include_embeddings))

    def delete_example(self, name: str, example_id: int) -> None:
        return self._send(c.delete_example(name, example_id))

    def update_example(self, name: str, example_id: int, body: m.ExamplePatch | Body = None, /,
                       **fields: Any) -> m.ExampleOut:
        """Edit fields or set `review_state` (with a `reason`); the fields left out stay."""
        return self._send(c.update_example(name, example_id, body, fields))

    def review_examples(self, name: str, body: m.ReviewIn | Body = None, /,
                        **fields: Any) -> m.ReviewOut:
        """Approve, reject (or send back to pending) many examples at once: `ids`, `state`."""
        return self._send(c.review_examples(name, body, fields))

    def example_events(self, name: str, example_id: int) -> m.EventPage:
        """The example's history, oldest first: who changed what, and why."""
        return self._send(c.example_events(name, example_id))

    # --- execution ------------------------------------------------------------------------
    def execute_program(self, body: m.ExecuteIn | m.TabletopExecuteIn | Mapping[str, Any], *,
                        wait: bool = False, wait_s: float | None = None) -> m.ExecuteOut | m.JobOut:
        """200 `ExecuteOut` for python; `JobOut` for tabletop (finished: 201, else 202)."""
        return self._send(c.execute_program(body, wait, wait_s))

    def execute_python(self, code: str, **fields: Any) -> m.ExecuteOut:
        out = self.execute_program({"kind": "python", "code": code, **fields})
        assert isinstance(out, m.ExecuteOut)
        return out

    def execute_tabletop(self, code: str, *, wait: bool = False, wait_s: float | None = None,
                         **fields: Any) -> m.JobOut:
        out = self.execute_program({"kind": "tabletop", "code": code, **fields}, wait=wait,
                                   wait_s=wait_s)
        assert isinstance(out, m.JobOut)
        return out

    # --- jobs -----------------------------------------------------------------------------
    def list_jobs(self, *, status: str | None = None, kind: str | None = None,
                  limit: int | None = None) -> m.JobList:
        return self._send(c.list_jobs(status, kind, limit))

    def get_job(self, job_id: str, *, wait_s: float | None = None) -> m.JobOut:
        return self._send(c.get_job(job_id, wait_s))

    def get_job_image(self, job_id: str, name: str) -> bytes:
        return self._send(c.get_job_image(job_id, name))

    def cancel_job(self, job_id: str) -> m.JobOut:
        return self._send(c.cancel_job(job_id))

    def retry_job(self, job_id: str) -> m.JobOut:
        """Queue a failed job once more (a 409 `ConflictError` for any other state)."""
        return self._send(c.retry_job(job_id))

    def max_wait_s(self) -> float:
        """The longest `wait_s` this server takes (its schema's maximum), read once."""
        if self._s.max_wait_s is None:
            try:
                spec = self.http.get("/openapi.json")
                self._s.max_wait_s = c.max_wait_from_openapi(spec.json()) if spec.is_success else 0.0
            except (httpx.HTTPError, json.JSONDecodeError):
                self._s.max_wait_s = 0.0
        return self._s.max_wait_s

    def wait_for(self, job: m.JobOut | str, *, timeout_s: float | None = None,
                 raise_on_failure: bool = False) -> m.JobOut:
        """The job once it is succeeded, failed or cancelled: long-polls GET /v1/jobs/{id}
        (each wait at most the server's). `JobTimeoutError` after `timeout_s`;
        `JobFailedError` for a failed or cancelled job with `raise_on_failure`."""
        job_id = job if isinstance(job, str) else job.id
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        current = self.get_job(job_id) if isinstance(job, str) else job
        while current.status not in c.TERMINAL:
            remaining = None if deadline is None else deadline - time.monotonic()
            if remaining is not None and remaining <= 0:
                raise JobTimeoutError(current, timeout_s or 0.0)
            wait = self.max_wait_s() if remaining is None else min(self.max_wait_s(), remaining)
            if wait <= 0:
                time.sleep(self._s.poll_s if remaining is None else min(self._s.poll_s, remaining))
            current = self.get_job(job_id, wait_s=wait if wait > 0 else None)
        if raise_on_failure and current.status != "succeeded":
            raise JobFailedError(current)
        return current

    # --- augmentation, selection, solve -----------------------------------------------------
    def augment_pool(self, body: m.AugmentIn | Body = None, /, **fields: Any) -> m.JobOut:
        return self._send(c.augment_pool(body, fields))

    def get_llm_stats(self, *, tag: str | None = None) -> m.LLMStatsOut:
        return self._send(c.get_llm_stats(tag))

    def select_examples(self, body: m.SelectIn | Body = None, /, **fields: Any) -> m.SelectOut:
        return self._send(c.select_examples(body, fields))

    def select_examples_batch(self, body: m.SelectBatchIn | Body = None, /,
                              **fields: Any) -> m.SelectBatchOut:
        """`questions` may be strings or {question, passage} mappings."""
        return self._send(c.select_examples_batch(body, fields))

    def solve_question(self, body: m.SolveIn | Body = None, /, *, wait: bool = False,
                       wait_s: float | None = None, **fields: Any) -> m.SolveOut | m.JobOut:
        """200 `SolveOut`, or 202 `JobOut` for a tabletop solve still running."""
        return self._send(c.solve_question(body, fields, wait, wait_s))

    def solve(self, body: m.SolveIn | Body = None, /, *, timeout_s: float | None = None,
              **fields: Any) -> m.SolveOut:
        """`solve_question`, waiting for a tabletop solve's job: always the `SolveOut`."""
        out = self.solve_question(body, wait=True, **fields)
        if isinstance(out, m.SolveOut):
            return out
        job = self.wait_for(out, timeout_s=timeout_s, raise_on_failure=True)
        return m.SolveOut.model_validate(job.result)

    # --- keys -----------------------------------------------------------------------------
    def create_key(self, scope: str, *, name: str = "") -> m.NewKeyOut:
        return self._send(c.create_key(scope, name))

    def list_keys(self, *, include_revoked: bool = False) -> m.KeyList:
        return self._send(c.list_keys(include_revoked))

    def revoke_key(self, key_id: str) -> m.KeyOut:
        return self._send(c.revoke_key(key_id))


class AsyncExemplarClient:
    """The same operations as `ExemplarClient`, each a coroutine."""

    def __init__(self, base_url: str = DEFAULT_BASE_URL, *, api_key: str | None = None,
                 timeout: float = 60.0, max_retries: int = 3, backoff_s: float = 0.5,
                 max_backoff_s: float = 30.0, poll_s: float = 1.0,
                 headers: Mapping[str, str] | None = None, http: httpx.AsyncClient | None = None,
                 transport: httpx.AsyncBaseTransport | None = None) -> None:
        self._own = http is None
        self.http = http or httpx.AsyncClient(base_url=base_url, timeout=timeout,
                                              transport=transport,
                                              headers=_headers(api_key, headers))
        self._s = _Settings(max_retries, backoff_s, max_backoff_s, poll_s)

    async def aclose(self) -> None:
        if self._own:
            await self.http.aclose()

    async def __aenter__(self) -> AsyncExemplarClient:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()

    async def _send(self, call: c.Call[T]) -> T:
        for attempt in range(self._s.max_retries + 1):
            response = await self.http.request(call.method, call.path, params=call.params,
                                               json=call.json, content=call.content,
                                               headers=dict(call.headers))
            if response.status_code in call.ok:
                return call.parse(response)
            if (call.retry and response.status_code in c.RETRY_STATUSES
                    and attempt < self._s.max_retries):
                await asyncio.sleep(c.retry_delay(response, attempt, self._s.backoff_s,
                                                  self._s.max_backoff_s))
                continue
            raise error_for(response)
        raise AssertionError("unreachable")

    async def get_health(self) -> m.AliveOut:
        return await self._send(c.get_health())

    async def get_readiness(self) -> m.ReadyOut:
        return await self._send(c.get_readiness())

    async def get_metrics(self) -> str:
        return await self._send(c.get_metrics())

    async def list_pools(self) -> m.PoolList:
        return await self._send(c.list_pools())

    async def create_pool(self, body: m.PoolIn | Body = None, /, **fields: Any) -> m.PoolOut:
        return await self._send(c.create_pool(body, fields))

    async def get_pool(self, name: str) -> m.PoolOut:
        return await self._send(c.get_pool(name))

    async def delete_pool(self, name: str) -> None:
        return await self._send(c.delete_pool(name))

    async def update_pool(self, name: str, body: m.PoolPatch | Body = None, /,
                          **fields: Any) -> m.PoolOut:
        return await self._send(c.update_pool(name, body, fields))

    async def import_examples(self, name: str, data: str | bytes, *, format: str = "auto",
                              content_type: str = "application/x-ndjson",
                              dry_run: bool = False) -> m.ImportOut:
        return await self._send(c.import_examples(name, data, format, content_type, dry_run))

    async def export_pool(self, name: str) -> list[dict[str, Any]]:
        return await self._send(c.export_pool(name))

    async def reembed_pool(self, name: str) -> m.JobOut:
        return await self._send(c.reembed_pool(name))

    async def add_examples(self, name: str, examples: m.ExampleBatchIn | Iterable[m.ExampleIn | Mapping[str, Any]]) -> m.AddExamplesOut:
        return await self._send(c.add_examples(name, examples))

    async def list_examples(self, name: str, *, origin: str | None = None, q: str | None = None,
                            metadata: list[str] | None = None, cursor: str | None = None,
                            limit: int | None = None, include_embeddings: bool = False,
                            review_state: str | None = None) -> m.ExamplePage:
        return await self._send(c.list_examples(name, origin=origin, q=q, metadata=metadata or None,
                                                cursor=cursor, limit=limit,
                                                include_embeddings=include_embeddings or None,
                                                review_state=review_state))

    async def iter_examples(self, name: str, *, origin: str | None = None, q: str | None = None,
                            metadata: list[str] | None = None, limit: int | None = None,
                            include_embeddings: bool = False,
                            review_state: str | None = None) -> AsyncIterator[m.ExampleOut]:
        cursor = None
        while True:
            page = await self.list_examples(name, origin=origin, q=q, metadata=metadata,
                                            cursor=cursor, limit=limit,
                                            include_embeddings=include_embeddings,
                                            review_state=review_state)
            for item in page.items:
                yield item
            if not page.next_cursor:
                return
            cursor = page.next_cursor

    async def get_example(self, name: str, example_id: int, *,
                          include_embeddings: bool = False) -> m.ExampleOut:
        return await self._send(c.get_example(name, example_id, include_embeddings))

    async def delete_example(self, name: str, example_id: int) -> None:
        return await self._send(c.delete_example(name, example_id))

    async def update_example(self, name: str, example_id: int,
                             body: m.ExamplePatch | Body = None, /, **fields: Any) -> m.ExampleOut:
        return await self._send(c.update_example(name, example_id, body, fields))

    async def review_examples(self, name: str, body: m.ReviewIn | Body = None, /,
                              **fields: Any) -> m.ReviewOut:
        return await self._send(c.review_examples(name, body, fields))

    async def example_events(self, name: str, example_id: int) -> m.EventPage:
        return await self._send(c.example_events(name, example_id))

    async def execute_program(self, body: m.ExecuteIn | m.TabletopExecuteIn | Mapping[str, Any], *,
                              wait: bool = False, wait_s: float | None = None) -> m.ExecuteOut | m.JobOut:
        return await self._send(c.execute_program(body, wait, wait_s))

    async def execute_python(self, code: str, **fields: Any) -> m.ExecuteOut:
        out = await self.execute_program({"kind": "python", "code": code, **fields})
        assert isinstance(out, m.ExecuteOut)
        return out

    async def execute_tabletop(self, code: str, *, wait: bool = False, wait_s: float | None = None,
                               **fields: Any) -> m.JobOut:
        out = await self.execute_program({"kind": "tabletop", "code": code, **fields}, wait=wait,
                                         wait_s=wait_s)
        assert isinstance(out, m.JobOut)
        return out

    async def list_jobs(self, *, status: str | None = None, kind: str | None = None,
                        limit: int | None = None) -> m.JobList:
        return await self._send(c.list_jobs(status, kind, limit))

    async def get_job(self, job_id: str, *, wait_s: float | None = None) -> m.JobOut:
        return await self._send(c.get_job(job_id, wait_s))

    async def get_job_image(self, job_id: str, name: str) -> bytes:
        return await self._send(c.get_job_image(job_id, name))

    async def cancel_job(self, job_id: str) -> m.JobOut:
        return await self._send(c.cancel_job(job_id))

    async def retry_job(self, job_id: str) -> m.JobOut:
        return await self._send(c.retry_job(job_id))

    async def max_wait_s(self) -> float:
        if self._s.max_wait_s is None:
            try:
                spec = await self.http.get("/openapi.json")
                self._s.max_wait_s = c.max_wait_from_openapi(spec.json()) if spec.is_success else 0.0
            except (httpx.HTTPError, json.JSONDecodeError):
                self._s.max_wait_s = 0.0
        return self._s.max_wait_s

    async def wait_for(self, job: m.JobOut | str, *, timeout_s: float | None = None,
                       raise_on_failure: bool = False) -> m.JobOut:
        job_id = job if isinstance(job, str) else job.id
        loop = asyncio.get_running_loop()
        deadline = None if timeout_s is None else loop.time() + timeout_s
        current = await self.get_job(job_id) if isinstance(job, str) else job
        while current.status not in c.TERMINAL:
            remaining = None if deadline is None else deadline - loop.time()
            if remaining is not None and remaining <= 0:
                raise JobTimeoutError(current, timeout_s or 0.0)
            most = await self.max_wait_s()
            wait = most if remaining is None else min(most, remaining)
            if wait <= 0:
                await asyncio.sleep(self._s.poll_s if remaining is None else min(self._s.poll_s, remaining))
            current = await self.get_job(job_id, wait_s=wait if wait > 0 else None)
        if raise_on_failure and current.status != "succeeded":
            raise JobFailedError(current)
        return current

    async def augment_pool(self, body: m.AugmentIn | Body = None, /, **fields: Any) -> m.JobOut:
        return await self._send(c.augment_pool(body, fields))

    async def get_llm_stats(self, *, tag: str | None = None) -> m.LLMStatsOut:
        return await self._send(c.get_llm_stats(tag))

    async def select_examples(self, body: m.SelectIn | Body = None, /, **fields: Any) -> m.SelectOut:
        return await self._send(c.select_examples(body, fields))

    async def select_examples_batch(self, body: m.SelectBatchIn | Body = None, /,
                                    **fields: Any) -> m.SelectBatchOut:
        return await self._send(c.select_examples_batch(body, fields))

    async def solve_question(self, body: m.SolveIn | Body = None, /, *, wait: bool = False,
                             wait_s: float | None = None, **fields: Any) -> m.SolveOut | m.JobOut:
        return await self._send(c.solve_question(body, fields, wait, wait_s))

    async def solve(self, body: m.SolveIn | Body = None, /, *, timeout_s: float | None = None,
                    **fields: Any) -> m.SolveOut:
        out = await self.solve_question(body, wait=True, **fields)
        if isinstance(out, m.SolveOut):
            return out
        job = await self.wait_for(out, timeout_s=timeout_s, raise_on_failure=True)
        return m.SolveOut.model_validate(job.result)

    async def create_key(self, scope: str, *, name: str = "") -> m.NewKeyOut:
        return await self._send(c.create_key(scope, name))

    async def list_keys(self, *, include_revoked: bool = False) -> m.KeyList:
        return await self._send(c.list_keys(include_revoked))

    async def revoke_key(self, key_id: str) -> m.KeyOut:
        return await self._send(c.revoke_key(key_id))
