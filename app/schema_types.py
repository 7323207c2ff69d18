"""Field types shared by the request and response schemas of every domain.

- ``UTCDateTime``: every timestamp leaves as RFC 3339 with an offset, in UTC. SQLite hands back
  naive datetimes (it has no time zone type); they were written as UTC, so they are read as UTC.
- ``DbInt``: an integer a client sends that reaches the database, bounded to the signed 64-bit
  range (a larger value is an OverflowError in the SQLite driver, a 500) and strict, so ``true``
  is not taken for ``1``.
- ``DbId`` / ``ColumnInt``: ids and integers stored in ``Integer`` columns, which are 32-bit on
  PostgreSQL (``int4``: a larger value is "integer out of range" there).
- ``NoNulText``: text that reaches a text column: PostgreSQL's cannot hold NUL characters.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated

from pydantic import AfterValidator, Field, StrictBool, StrictFloat, StrictInt

from app.core.clock import as_utc

INT64_MIN, INT64_MAX = -(2**63), 2**63 - 1
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1


UTCDateTime = Annotated[datetime, AfterValidator(as_utc)]


def no_nul(value: str | None) -> str | None:
    if value is not None and "\x00" in value:
        raise ValueError("must not contain NUL characters (\\u0000)")
    return value


NoNulText = Annotated[str, AfterValidator(no_nul)]

DbInt = Annotated[StrictInt, Field(ge=INT64_MIN, le=INT64_MAX)]
DbId = Annotated[StrictInt, Field(ge=1, le=INT32_MAX)]
ColumnInt = Annotated[StrictInt, Field(ge=INT32_MIN, le=INT32_MAX)]

__all__ = ["UTCDateTime", "NoNulText", "no_nul", "DbInt", "DbId", "ColumnInt", "StrictBool", "StrictFloat", "StrictInt",
           "INT64_MAX", "INT64_MIN", "INT32_MAX", "INT32_MIN"]
