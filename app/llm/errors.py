"""Typed failures of the LLM layer.

Every failure of a call is one of these, raised within the call's time budget; callers catch
`LLMError` (or one subclass) and never see an httpx exception. They are `ExemplarError`s, so a
request that ends in one answers JSON with `status_code` (502/503/504), never a 500.
"""

from __future__ import annotations

from app.errors import ExemplarError


class LLMError(ExemplarError):
    """Base class: the LLM call did not produce a completion."""

    status_code = 502

    def __init__(self, message: str, *, endpoint: str | None = None, attempts: int = 1):
        super().__init__(message)
        self.endpoint = endpoint
        self.attempts = attempts

    @property
    def http_status(self) -> int:
        return self.status_code


class LLMUnavailable(LLMError):
    """The endpoint is down: connection refused/reset, or it kept answering 5xx / 429."""

    status_code = 503


class LLMRateLimited(LLMUnavailable):
    """The endpoint kept answering 429 after all retries."""

    status_code = 503


class LLMTimeout(LLMError):
    """The endpoint did not finish answering within the call's time budget."""

    status_code = 504


class LLMBadResponse(LLMError):
    """The endpoint answered 2xx with something that is not an OpenAI-style completion."""

    status_code = 502


class LLMRequestRejected(LLMError):
    """The endpoint refused the request itself (4xx other than 429): wrong model name, bad key,
    prompt longer than the context. Retrying the same request cannot help."""

    status_code = 502

    def __init__(self, message: str, *, upstream_status: int, endpoint: str | None = None):
        super().__init__(message, endpoint=endpoint)
        self.upstream_status = upstream_status
