"""Domain errors. Services raise these; app/api/errors.py turns them into HTTP answers."""

from __future__ import annotations


class ExemplarError(Exception):
    status_code = 400

    def __init__(self, message: str, *, field: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.field = field


class NotFound(ExemplarError):
    status_code = 404


class Conflict(ExemplarError):
    status_code = 409


class InvalidInput(ExemplarError):
    status_code = 422


class TooLarge(ExemplarError):
    status_code = 413


class TooManyRequests(ExemplarError):
    status_code = 429


class Unavailable(ExemplarError):
    status_code = 503
