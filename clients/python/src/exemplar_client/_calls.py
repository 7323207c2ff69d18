"""One `Call` per API operation: its method, path, query, body and how its answer parses. The
sync and async clients only send them (`ExemplarClient._send`, `AsyncExemplarClient._send`)."""

from __future__ import annotations

import email.utils
import json
import random
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar
from urllib.parse import quote

import httpx
from pydantic import BaseModel

from exemplar_client import models as m

T = TypeVar("T")
M = TypeVar("M", bound=BaseModel)

TERMINAL = frozenset({"succeeded", "failed", "cancelled"})
RETRY_STATUSES = frozenset({429, 503})


@dataclass(frozen=True)
class Call(Generic[T]):
    method: str
    path: str
    parse: Callable[[httpx.Response], T]
    ok: frozenset[int] = frozenset({200})
    params: Mapping[str, Any] | None = None
    json: Any = None
    content: bytes | None = None
    headers: Mapping[str, str] = field(default_factory=dict)
    retry: bool = True


def model(cls: type[M]) -> Callable[[httpx.Response], M]:
    return lambda r: cls.model_validate_json(r.content)


def by_status(parsers: Mapping[int, type[BaseModel]]) -> Callable[[httpx.Response], Any]:
    return lambda r: parsers[r.status_code].model_validate_json(r.content)


def nothing(_r: httpx.Response) -> None:
    return None


def body_of(cls: type[M], body: M | Mapping[str, Any] | None, fields: Mapping[str, Any]) -> dict[str, Any]:
    """The JSON of a request body given as a model, a mapping or keyword fields (checked
    against the model first: an unknown or mistyped field fails here, before any request)."""
    if body is not None and fields:
        raise TypeError(f"pass a {cls.__name__} or keyword fields, not both")
    if body is None:
        body = cls.model_validate(dict(fields))
    elif not isinstance(body, cls):
        body = cls.model_validate(body)
    return body.model_dump(mode="json", by_alias=True, exclude_unset=True)


def query(**params: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in params.items():
        if value is None or value == []:
            continue
        out[key] = ("true" if value else "false") if isinstance(value, bool) else value
    return out


def seg(value: str) -> str:
    return quote(str(value), safe="")


def retry_delay(response: httpx.Response, attempt: int, backoff_s: float, max_s: float) -> float:
    """Seconds to wait before retrying a 429/503: the answer's Retry-After (seconds or an
    HTTP date) when it has one, else exponential backoff with jitter; at most `max_s`."""
    header = response.headers.get("retry-after")
    if header:
        try:
            return min(max(float(header), 0.0), max_s)
        except ValueError:
            try:
                when = email.utils.parsedate_to_datetime(header)
                return min(max(when.timestamp() - time.time(), 0.0), max_s)
            except (TypeError, ValueError):
                pass
    return min(backoff_s * (2 ** attempt) * (0.5 + random.random() / 2), max_s)


def jsonl(response: httpx.Response) -> list[dict[str, Any]]:
    return [json.loads(line) for line in response.text.splitlines() if line.strip()]


def max_wait_from_openapi(spec: Mapping[str, Any]) -> float:
    """The longest `wait_s` the server takes on GET /v1/jobs/{id} (its schema's maximum)."""
    op = spec.get("paths", {}).get("/v1/jobs/{job_id}", {}).get("get", {})
    for param in op.get("parameters", []):
        if param.get("name") == "wait_s":
            schema = param.get("schema", {})
            for branch in schema.get("anyOf", [schema]):
                if "maximum" in branch:
                    return float(branch["maximum"])
    return 0.0


# --- the operations, named as their operationId in openapi.yaml ---------------------------

def get_health() -> Call[m.AliveOut]:
    return Call("GET", "/healthz", model(m.AliveOut))


def get_readiness() -> Call[m.ReadyOut]:
    return Call("GET", "/readyz", model(m.ReadyOut), ok=frozenset({200, 503}), retry=False)


def get_metrics() -> Call[str]:
    return Call("GET", "/metrics", lambda r: r.text)


def list_pools() -> Call[m.PoolList]:
    return Call("GET", "/v1/pools", model(m.PoolList))


def create_pool(body: Any, fields: Mapping[str, Any]) -> Call[m.PoolOut]:
    return Call("POST", "/v1/pools", model(m.PoolOut), ok=frozenset({201}),
                json=body_of(m.PoolIn, body, fields))


def get_pool(name: str) -> Call[m.PoolOut]:
    return Call("GET", f"/v1/pools/{seg(name)}", model(m.PoolOut))


def delete_pool(name: str) -> Call[None]:
    return Call("DELETE", f"/v1/pools/{seg(name)}", nothing, ok=frozenset({204}))


def update_pool(name: str, body: Any, fields: Mapping[str, Any]) -> Call[m.PoolOut]:
    return Call("PATCH", f"/v1/pools/{seg(name)}", model(m.PoolOut),
                json=body_of(m.PoolPatch, body, fields))


def import_examples(name: str, data: str | bytes, format: str, content_type: str,
                    dry_run: bool) -> Call[m.ImportOut]:
    content = data.encode("utf-8") if isinstance(data, str) else data
    return Call("POST", f"/v1/pools/{seg(name)}/import", model(m.ImportOut),
                params=query(format=format, dry_run=dry_run or None), content=content,
                headers={"content-type": content_type})


def export_pool(name: str) -> Call[list[dict[str, Any]]]:
    return Call("GET", f"/v1/pools/{seg(name)}/export", jsonl)


def reembed_pool(name: str) -> Call[m.JobOut]:
    return Call("POST", f"/v1/pools/{seg(name)}/reembed", model(m.JobOut), ok=frozenset({202}))


def add_examples(name: str, examples: Any) -> Call[m.AddExamplesOut]:
    body = examples if isinstance(examples, m.ExampleBatchIn) else {"examples": list(examples)}
    return Call("POST", f"/v1/pools/{seg(name)}/examples", model(m.AddExamplesOut),
                ok=frozenset({201}), json=body_of(m.ExampleBatchIn, body, {}))


def list_examples(name: str, **params: Any) -> Call[m.ExamplePage]:
    return Call("GET", f"/v1/pools/{seg(name)}/examples", model(m.ExamplePage),
                params=query(**params))


def get_example(name: str, example_id: int, include_embeddings: bool) -> Call[m.ExampleOut]:
    return Call("GET", f"/v1/pools/{seg(name)}/examples/{int(example_id)}", model(m.ExampleOut),
                params=query(include_embeddings=include_embeddings or None))


def delete_example(name: str, example_id: int) -> Call[None]:
    return Call("DELETE", f"/v1/pools/{seg(name)}/examples/{int(example_id)}", nothing,
                ok=frozenset({204}))


def update_example(name: str, example_id: int, body: Any,
                   fields: Mapping[str, Any]) -> Call[m.ExampleOut]:
    return Call("PATCH", f"/v1/pools/{seg(name)}/examples/{int(example_id)}", model(m.ExampleOut),
                json=body_of(m.ExamplePatch, body, fields))


def review_examples(name: str, body: Any, fields: Mapping[str, Any]) -> Call[m.ReviewOut]:
    return Call("POST", f"/v1/pools/{seg(name)}/review", model(m.ReviewOut),
                json=body_of(m.ReviewIn, body, fields))


def example_events(name: str, example_id: int) -> Call[m.EventPage]:
    return Call("GET", f"/v1/pools/{seg(name)}/examples/{int(example_id)}/events",
                model(m.EventPage))


def execute_program(body: Any, wait: bool, wait_s: float | None) -> Call[m.ExecuteOut | m.JobOut]:
    if isinstance(body, BaseModel):
        payload = body.model_dump(mode="json", by_alias=True, exclude_unset=True)
        if isinstance(body, m.TabletopExecuteIn):
            payload["kind"] = "tabletop"
    else:
        cls = m.TabletopExecuteIn if dict(body).get("kind") == "tabletop" else m.ExecuteIn
        payload = body_of(cls, body, {})
    return Call("POST", "/v1/execute",
                by_status({200: m.ExecuteOut, 201: m.JobOut, 202: m.JobOut}),
                ok=frozenset({200, 201, 202}), json=payload,
                params=query(wait=wait or None, wait_s=wait_s))


def list_jobs(status: str | None, kind: str | None, limit: int | None) -> Call[m.JobList]:
    return Call("GET", "/v1/jobs", model(m.JobList), params=query(status=status, kind=kind, limit=limit))


def get_job(job_id: str, wait_s: float | None) -> Call[m.JobOut]:
    return Call("GET", f"/v1/jobs/{seg(job_id)}", model(m.JobOut), params=query(wait_s=wait_s))


def get_job_image(job_id: str, name: str) -> Call[bytes]:
    return Call("GET", f"/v1/jobs/{seg(job_id)}/images/{seg(name)}", lambda r: r.content)


def cancel_job(job_id: str) -> Call[m.JobOut]:
    return Call("POST", f"/v1/jobs/{seg(job_id)}/cancel", model(m.JobOut))


def retry_job(job_id: str) -> Call[m.JobOut]:
    return Call("POST", f"/v1/jobs/{seg(job_id)}/retry", model(m.JobOut))


def augment_pool(body: Any, fields: Mapping[str, Any]) -> Call[m.JobOut]:
    return Call("POST", "/v1/augment", model(m.JobOut), ok=frozenset({202}),
                json=body_of(m.AugmentIn, body, fields))


def get_llm_stats(tag: str | None) -> Call[m.LLMStatsOut]:
    return Call("GET", "/v1/llm/stats", model(m.LLMStatsOut), params=query(tag=tag))


def select_examples(body: Any, fields: Mapping[str, Any]) -> Call[m.SelectOut]:
    return Call("POST", "/v1/select", model(m.SelectOut), json=body_of(m.SelectIn, body, fields))


def select_examples_batch(body: Any, fields: Mapping[str, Any]) -> Call[m.SelectBatchOut]:
    fields = dict(fields)
    if body is None and "questions" in fields:
        fields["questions"] = [{"question": q} if isinstance(q, str) else q
                               for q in fields["questions"]]
    return Call("POST", "/v1/select:batch", model(m.SelectBatchOut),
                json=body_of(m.SelectBatchIn, body, fields))


def solve_question(body: Any, fields: Mapping[str, Any], wait: bool,
                   wait_s: float | None) -> Call[m.SolveOut | m.JobOut]:
    return Call("POST", "/v1/solve", by_status({200: m.SolveOut, 202: m.JobOut}),
                ok=frozenset({200, 202}), json=body_of(m.SolveIn, body, fields),
                params=query(wait=wait or None, wait_s=wait_s))


def create_key(scope: str, name: str) -> Call[m.NewKeyOut]:
    return Call("POST", "/v1/keys", model(m.NewKeyOut), ok=frozenset({201}),
                json=body_of(m.KeyIn, None, {"scope": scope, "name": name}))


def list_keys(include_revoked: bool) -> Call[m.KeyList]:
    return Call("GET", "/v1/keys", model(m.KeyList), params=query(include_revoked=include_revoked or None))


def revoke_key(key_id: str) -> Call[m.KeyOut]:
    return Call("DELETE", f"/v1/keys/{seg(key_id)}", model(m.KeyOut))
