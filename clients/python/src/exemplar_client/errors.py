"""Errors the client raises: every answer of 400 and above becomes an `ApiError` (a subclass
by status) carrying the service's `{"detail", "field"}` body."""

from __future__ import annotations

from typing import Any

import httpx

from exemplar_client.models import ErrorOut, FieldErrorOut


class ExemplarClientError(Exception):
    """Anything this client raises on purpose."""


class ApiError(ExemplarClientError):
    """The service answered with an error status.

    `detail` says what is wrong and what to do, `field` names the request field at fault (or is
    None), `errors` lists every problem of a 422 from request validation."""

    status_code: int
    detail: str
    field: str | None
    errors: list[FieldErrorOut]

    def __init__(self, response: httpx.Response) -> None:
        self.response = response
        self.status_code = response.status_code
        self.body: Any = _json_or_none(response)
        if isinstance(self.body, dict) and isinstance(self.body.get("detail"), str):
            parsed = ErrorOut.model_validate({"field": None, **self.body})
            self.detail, self.field = parsed.detail, parsed.field
            self.errors = list(parsed.errors or [])
        else:
            self.detail = response.text[:500] or response.reason_phrase
            self.field, self.errors = None, []
        where = f" (field {self.field})" if self.field else ""
        super().__init__(f"HTTP {self.status_code} {response.request.method} "
                         f"{response.request.url.path}: {self.detail}{where}")


class BadRequestError(ApiError):
    """400: the body is not valid JSON."""


class AuthenticationError(ApiError):
    """401: no API key, or an unknown or revoked one."""


class PermissionDeniedError(ApiError):
    """403: the key's scope does not allow this request."""


class NotFoundError(ApiError):
    """404"""


class ConflictError(ApiError):
    """409: conflicts with the current state (a pool of that name exists, a job already ended, ...)."""


class PayloadTooLargeError(ApiError):
    """413"""


class ValidationError(ApiError):
    """422: a field is invalid; `field` names it, `errors` lists every problem."""


class RateLimitedError(ApiError):
    """429, after the client's retries."""


class ServerError(ApiError):
    """5xx (503 after the client's retries)."""


class JobTimeoutError(ExemplarClientError):
    """`wait_for` gave up before the job finished; `job` is the job as last seen."""

    def __init__(self, job: Any, timeout_s: float) -> None:
        self.job = job
        super().__init__(f"job {job.id} still {job.status} after {timeout_s:g} s")


class JobFailedError(ExemplarClientError):
    """The job ended failed or cancelled (raised by helpers that need its result)."""

    def __init__(self, job: Any) -> None:
        self.job = job
        error = job.error or {}
        super().__init__(f"job {job.id} {job.status}: {error.get('type', '')}: "
                         f"{error.get('message', '')}".rstrip(": "))


_BY_STATUS: dict[int, type[ApiError]] = {
    400: BadRequestError, 401: AuthenticationError, 403: PermissionDeniedError,
    404: NotFoundError, 409: ConflictError, 413: PayloadTooLargeError, 422: ValidationError,
    429: RateLimitedError,
}


def error_for(response: httpx.Response) -> ApiError:
    cls = _BY_STATUS.get(response.status_code)
    if cls is None:
        cls = ServerError if response.status_code >= 500 else ApiError
    return cls(response)


def _json_or_none(response: httpx.Response) -> Any:
    try:
        return response.json()
    except ValueError:
        return None
