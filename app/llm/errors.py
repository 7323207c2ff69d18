"""Typed failures of the LLM layer.

Every failure of a call is one of these, raised within the call's time budget; callers catch
`LLMError` (or one subclass) and never see an httpx exception. `http_status` is what an API
error handler should answer with when an LLM failure ends a request.
"""

from __future__ import annotations


class LLMError(Exception):
    """Base class: the LLM call did not produce a completion."""

    http_status = 502

    def __init__(self, message: str, *, endpoint: str | None = None, attempts: int = 1):
        super().__init__(message)
        self.endpoint = endpoint
        self.attempts = attempts


class LLMUnavailable(LLMError):
    """The endpoint is down: connection refused/reset, or it kept answering 5xx / 429."""

    http_status = 503


class LLMRateLimited(LLMUnavailable):
    """The endpoint kept answering 429 after all retries."""

    http_status = 503


class LLMTimeout(LLMError):
    """The endpoint did not finish answering within the call's time budget."""

    http_status = 504


class LLMBadResponse(LLMError):
    """The endpoint answered 2xx with something that is not an OpenAI-style completion."""

    http_status = 502


class LLMRequestRejected(LLMError):
    """The endpoint refused the request itself (4xx other than 429): wrong model name, bad key,
    prompt longer than the context. Retrying the same request cannot help."""

    http_status = 502

    def __init__(self, message: str, *, status_code: int, endpoint: str | None = None):
        super().__init__(message, endpoint=endpoint)
        self.status_code = status_code
