"""A Python client for the exemplar service: `ExemplarClient` (sync) and `AsyncExemplarClient`
on httpx, the API's bodies as pydantic models (`exemplar_client.models`), errors as
exceptions (`exemplar_client.errors`); adapters in `exemplar_client.langchain` and
`exemplar_client.dspy` (extras `langchain`, `dspy`)."""

from exemplar_client import models
from exemplar_client.client import AsyncExemplarClient, ExemplarClient
from exemplar_client.errors import (
    ApiError,
    AuthenticationError,
    BadRequestError,
    ConflictError,
    ExemplarClientError,
    JobFailedError,
    JobTimeoutError,
    NotFoundError,
    PayloadTooLargeError,
    PermissionDeniedError,
    RateLimitedError,
    ServerError,
    ValidationError,
)

__version__ = "0.1.0"

__all__ = ["ApiError", "AsyncExemplarClient", "AuthenticationError", "BadRequestError",
           "ConflictError", "ExemplarClient", "ExemplarClientError", "JobFailedError",
           "JobTimeoutError", "NotFoundError", "PayloadTooLargeError", "PermissionDeniedError",
           "RateLimitedError", "ServerError", "ValidationError", "models"]
