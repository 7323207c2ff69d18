"""HTTP client for any OpenAI-compatible server (vLLM, llama.cpp, Ollama, OpenAI, Gemini).

Only the wire protocol lives here: POST a JSON body, get a JSON object back, within a time
budget. One call never takes longer than `timeout_s` in total, retries and back-off included:
each attempt gets the budget that is left, the body is read in chunks against the same
deadline (a server that trickles bytes is cut off too), and waiting for a concurrency slot
counts against it. Connection errors, 429 and 5xx are retried with exponential back-off and
jitter; a timeout is not (the budget is spent). Every failure is an `app.llm.errors` type.

With tracing on (app.telemetry), each logical call is a CLIENT span named by the GenAI
conventions ("text_completion gemma-3-270m", "chat ...") with the model, the request's
max_tokens and temperature, and the server-counted tokens (`gen_ai.usage.input_tokens`,
`gen_ai.usage.output_tokens`); its HTTP attempts are the httpx spans under it.
"""

from __future__ import annotations

import contextlib
import json
import random
import threading
import time
from collections.abc import Callable
from typing import Any

import httpx

from app import telemetry
from app.llm.errors import (
    LLMBadResponse,
    LLMError,
    LLMRateLimited,
    LLMRequestRejected,
    LLMTimeout,
    LLMUnavailable,
)

_RETRY_AFTER_CAP_S = 10.0


class OpenAICompatClient:
    """POSTs to `{base_url}/completions` and `{base_url}/chat/completions`.

    `base_url` includes the API version path, as OpenAI's SDKs spell it:
    `http://127.0.0.1:8080/v1`, `https://api.openai.com/v1`, `http://localhost:11434/v1`,
    `https://generativelanguage.googleapis.com/v1beta/openai`.

    With a server listening there:

        client = OpenAICompatClient("http://127.0.0.1:8080/v1", timeout_s=30)
        body = client.completions({"model": "m", "prompt": "1 + 1 =", "max_tokens": 3})
        body["choices"][0]["text"]
    """

    def __init__(
        self,
        base_url: str,
        *,
        api_key: str | None = None,
        timeout_s: float = 120.0,
        max_concurrency: int = 4,
        retries: int = 3,
        backoff_s: float = 0.5,
        transport: httpx.BaseTransport | None = None,
    ):
        if timeout_s <= 0:
            raise ValueError("timeout_s must be > 0")
        if max_concurrency < 1:
            raise ValueError("max_concurrency must be >= 1")
        self.base_url = base_url.rstrip("/")
        self.timeout_s = float(timeout_s)
        self.retries = max(0, int(retries))
        self.backoff_s = max(0.0, float(backoff_s))
        self._slots = threading.BoundedSemaphore(max_concurrency)
        headers = {"Accept": "application/json"}
        if api_key:
            headers["Authorization"] = f"Bearer {api_key}"
        self._http = httpx.Client(
            headers=headers,
            transport=transport,
            limits=httpx.Limits(max_connections=max_concurrency, max_keepalive_connections=max_concurrency),
            follow_redirects=False,
        )

    def completions(self, body: dict[str, Any], *, timeout_s: float | None = None) -> dict[str, Any]:
        data = self.post("/completions", body, timeout_s=timeout_s)
        _require_choices(data, "text", self.base_url)
        return data

    def stream(
        self, path: str, body: dict[str, Any], *, should_stop: Callable[[str], bool],
        timeout_s: float | None = None,
    ) -> dict[str, Any]:
        """POST `path` ("/completions" or "/chat/completions") with `stream: true`, read as it
        comes: after each piece `should_stop(text so far)` is asked, and True closes the
        connection (the server stops generating). The answer has the shape the unstreamed call
        returns (`text` and `message`), `finish_reason` "cut" when it was cut, and `usage` only
        where the server sent one (an OpenAI-style final chunk)."""
        data = self.request("POST", path, {**body, "stream": True}, timeout_s=timeout_s,
                            stream_text=should_stop)
        _require_choices(data, "text", self.base_url)
        return data

    def count_tokens(self, text: str, *, timeout_s: float | None = None) -> int | None:
        """Tokens in `text` by the server's own tokenizer: llama-cpp-python's
        `/extras/tokenize/count`, else llama.cpp's `/tokenize`; None when neither answers."""
        root = self.base_url.removesuffix("/v1")
        for path, field in (("/extras/tokenize/count", "count"), ("/tokenize", "tokens")):
            try:
                response = self._http.post(root + path, json={"input": text, "content": text},
                                           timeout=timeout_s or self.timeout_s)
                if response.status_code != 200:
                    continue
                value = response.json().get(field)
            except (httpx.HTTPError, ValueError, AttributeError):
                continue
            if isinstance(value, int):
                return value
            if isinstance(value, list):
                return len(value)
        return None

    def chat_completions(self, body: dict[str, Any], *, timeout_s: float | None = None) -> dict[str, Any]:
        data = self.post("/chat/completions", body, timeout_s=timeout_s)
        _require_choices(data, "message", self.base_url)
        return data

    def models(self, *, timeout_s: float | None = None) -> list[str]:
        data = self.request("GET", "/models", None, timeout_s=timeout_s)
        items = data.get("data")
        if not isinstance(items, list):
            raise LLMBadResponse(f"{self.base_url}/models: no 'data' list in the answer", endpoint=self.base_url)
        return [str(item.get("id")) for item in items if isinstance(item, dict)]

    def post(self, path: str, body: dict[str, Any], *, timeout_s: float | None = None) -> dict[str, Any]:
        return self.request("POST", path, body, timeout_s=timeout_s)

    def request(
        self, method: str, path: str, body: dict[str, Any] | None, *, timeout_s: float | None = None,
        stream_text: Callable[[str], bool] | None = None,
    ) -> dict[str, Any]:
        """One logical call: retries inside, a typed `LLMError` out, never past the budget."""
        budget = self.timeout_s if timeout_s is None else float(timeout_s)
        deadline = time.monotonic() + budget
        url = self.base_url + path
        spanned = telemetry.span(*_span_of(path, body, url), client=True) \
            if telemetry.active() is not None else contextlib.nullcontext()
        with spanned as span:
            if not self._slots.acquire(timeout=budget):
                raise LLMTimeout(f"{url}: no free connection slot within {budget:.1f}s", endpoint=url)
            try:
                data = self._with_retries(method, url, body, deadline, budget, stream_text)
            finally:
                self._slots.release()
            if span is not None:
                telemetry.set_attributes(span, _usage_attributes(data))
            return data

    def close(self) -> None:
        self._http.close()

    def __enter__(self) -> OpenAICompatClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _with_retries(
        self, method: str, url: str, body: dict[str, Any] | None, deadline: float, budget: float,
        stream_text: Callable[[str], bool] | None = None,
    ) -> dict[str, Any]:
        last: LLMError | None = None
        for attempt in range(1, self.retries + 2):
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            retry_after = None
            try:
                return self._attempt(method, url, body, deadline, remaining, stream_text)
            except _Retryable as retryable:
                last = retryable.error
                last.attempts = attempt
                retry_after = retryable.retry_after
            if attempt > self.retries:
                break
            pause = self.backoff_s * (2 ** (attempt - 1)) * random.uniform(0.75, 1.25)
            if retry_after is not None:
                pause = max(pause, min(retry_after, _RETRY_AFTER_CAP_S))
            if time.monotonic() + pause >= deadline:
                break
            time.sleep(pause)
        if last is None:
            raise LLMTimeout(f"{url}: no answer within {budget:.1f}s", endpoint=url)
        raise last

    def _attempt(
        self, method: str, url: str, body: dict[str, Any] | None, deadline: float, remaining: float,
        stream_text: Callable[[str], bool] | None = None,
    ) -> dict[str, Any]:
        try:
            with self._http.stream(method, url, json=body, timeout=httpx.Timeout(remaining)) as response:
                if stream_text is not None and response.status_code == 200:
                    return _read_events(response, url, deadline, stream_text)
                raw = bytearray()
                for chunk in response.iter_bytes():
                    raw.extend(chunk)
                    if time.monotonic() > deadline:
                        raise LLMTimeout(f"{url}: answer still arriving when the budget ran out", endpoint=url)
                status = response.status_code
                headers = response.headers
        except httpx.ConnectTimeout as exc:
            raise LLMUnavailable(f"{url}: could not connect in time ({exc})", endpoint=url) from exc
        except httpx.TimeoutException as exc:
            raise LLMTimeout(f"{url}: no answer within the time budget ({type(exc).__name__})", endpoint=url) from exc
        except httpx.ConnectError as exc:
            raise _Retryable(LLMUnavailable(f"{url}: cannot connect ({exc})", endpoint=url)) from exc
        except httpx.RemoteProtocolError as exc:
            # A dropped keep-alive connection is transient; bytes that are not HTTP are garbage.
            kind = LLMUnavailable if "disconnect" in str(exc).lower() else LLMBadResponse
            raise _Retryable(kind(f"{url}: broken HTTP answer ({exc})", endpoint=url)) from exc
        except (httpx.ReadError, httpx.WriteError, httpx.CloseError) as exc:
            raise _Retryable(LLMUnavailable(f"{url}: connection failed ({exc})", endpoint=url)) from exc
        except httpx.HTTPError as exc:
            raise LLMUnavailable(f"{url}: {type(exc).__name__}: {exc}", endpoint=url) from exc

        text = raw.decode("utf-8", errors="replace")
        if status == 429:
            raise _Retryable(
                LLMRateLimited(f"{url}: rate limited (429): {_snippet(text)}", endpoint=url),
                retry_after=_retry_after_s(headers.get("retry-after")),
            )
        if status >= 500:
            raise _Retryable(LLMUnavailable(f"{url}: server error {status}: {_snippet(text)}", endpoint=url))
        if status >= 400:
            raise LLMRequestRejected(
                f"{url}: request rejected ({status}): {_snippet(text)}", upstream_status=status, endpoint=url
            )
        if status >= 300:
            raise LLMBadResponse(f"{url}: unexpected redirect {status}", endpoint=url)
        return _json_object(text, url, "answer")


_OPERATIONS = {"/completions": "text_completion", "/chat/completions": "chat"}


def _span_of(path: str, body: dict[str, Any] | None,
             url: str) -> tuple[str, dict[str, str | int | float | bool | None]]:
    """The span's name and request attributes (OpenTelemetry's GenAI conventions)."""
    operation = _OPERATIONS.get(path, path.strip("/") or "request")
    body = body or {}
    model = body.get("model") if isinstance(body.get("model"), str) else None
    parsed = httpx.URL(url)

    def number(key: str) -> int | float | None:
        value = body.get(key)
        return value if isinstance(value, (int, float)) and not isinstance(value, bool) else None

    return (f"{operation} {model}" if model else operation), {
        "gen_ai.operation.name": operation, "gen_ai.request.model": model,
        "gen_ai.request.max_tokens": number("max_tokens"),
        "gen_ai.request.temperature": number("temperature"),
        "gen_ai.request.stream": bool(body.get("stream")) if "stream" in body else None,
        "server.address": parsed.host, "server.port": parsed.port}


def _usage_attributes(data: dict[str, Any]) -> dict[str, str | int | bool | list[str] | None]:
    raw_usage = data.get("usage")
    usage: dict[str, Any] = raw_usage if isinstance(raw_usage, dict) else {}
    choices = data.get("choices") if isinstance(data.get("choices"), list) else []
    first = choices[0] if choices and isinstance(choices[0], dict) else {}

    def count(key: str) -> int | None:
        value = usage.get(key)
        return value if isinstance(value, int) and not isinstance(value, bool) else None

    finish = first.get("finish_reason")
    return {"gen_ai.usage.input_tokens": count("prompt_tokens"),
            "gen_ai.usage.output_tokens": count("completion_tokens"),
            "gen_ai.response.model": data.get("model") if isinstance(data.get("model"), str) else None,
            "gen_ai.response.finish_reasons": [str(finish)] if finish is not None else None,
            "exemplar.llm.cut": True if data.get("cut") else None}


def _json_object(text: str, url: str, what: str) -> dict[str, Any]:
    try:
        data = json.loads(text)
    except ValueError as exc:
        raise LLMBadResponse(f"{url}: {what} is not JSON: {_snippet(text)}", endpoint=url) from exc
    if not isinstance(data, dict):
        raise LLMBadResponse(f"{url}: {what} is JSON but not an object: {_snippet(text)}", endpoint=url)
    return data


def _read_events(
    response: httpx.Response, url: str, deadline: float, should_stop: Callable[[str], bool]
) -> dict[str, Any]:
    """A completion's server-sent events, joined into one answer; leaving the `with` around
    this call closes the connection, which is how a cut stops the server."""
    text, finish, usage, cut = "", None, None, False
    for line in response.iter_lines():
        if time.monotonic() > deadline:
            raise LLMTimeout(f"{url}: answer still arriving when the budget ran out", endpoint=url)
        if not line.startswith("data:"):
            continue
        payload = line[5:].strip()
        if payload == "[DONE]":
            break
        chunk = _json_object(payload, url, "streamed piece")
        if chunk.get("error"):
            raise LLMBadResponse(f"{url}: error in the stream: {_snippet(json.dumps(chunk['error']))}", endpoint=url)
        if isinstance(chunk.get("usage"), dict):
            usage = chunk["usage"]
        choices = chunk.get("choices")
        if not isinstance(choices, list) or not choices or not isinstance(choices[0], dict):
            continue
        piece = choices[0].get("text")
        if piece is None:
            piece = (choices[0].get("delta") or {}).get("content")
        if isinstance(piece, str) and piece:
            text += piece
        if choices[0].get("finish_reason") is not None:
            finish = choices[0]["finish_reason"]
        if piece and should_stop(text):
            cut, finish = True, "cut"
            break
    choice = {"text": text, "message": {"role": "assistant", "content": text}, "finish_reason": finish}
    return {"choices": [choice], "usage": usage, "cut": cut}


class _Retryable(Exception):
    def __init__(self, error: LLMError, retry_after: float | None = None):
        super().__init__(str(error))
        self.error = error
        self.retry_after = retry_after


def _require_choices(data: dict[str, Any], field: str, endpoint: str) -> None:
    choices = data.get("choices")
    if not isinstance(choices, list) or not choices or not isinstance(choices[0], dict):
        raise LLMBadResponse(f"{endpoint}: answer has no 'choices': {_snippet(json.dumps(data))}", endpoint=endpoint)
    if field not in choices[0]:
        raise LLMBadResponse(f"{endpoint}: first choice has no '{field}'", endpoint=endpoint)
    if field == "message" and not isinstance(choices[0]["message"], dict):
        raise LLMBadResponse(f"{endpoint}: first choice's 'message' is not an object", endpoint=endpoint)
    usage = data.get("usage")
    if usage is not None and not isinstance(usage, dict):
        raise LLMBadResponse(f"{endpoint}: 'usage' is not an object", endpoint=endpoint)


def _retry_after_s(value: str | None) -> float | None:
    if not value:
        return None
    try:
        return max(0.0, float(value))
    except ValueError:
        return None


def _snippet(text: str, limit: int = 200) -> str:
    text = " ".join(text.split())
    return text if len(text) <= limit else text[:limit] + "…"
