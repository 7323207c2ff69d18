"""A job's state (the `jobs.status` column) and how one attempt at it ended
(`job_attempts.outcome`): the only place their names are spelled.

Both are `StrEnum`s: a member is its text, so it is what the database column holds, what the
API shows and what a comparison with a plain string from an older row matches.

>>> JobState("queued") is JobState.QUEUED, JobState.SUCCEEDED == "succeeded"
(True, True)
>>> sorted(state.value for state in TERMINAL_STATES)
['cancelled', 'failed', 'succeeded']
"""

from __future__ import annotations

from enum import StrEnum


class JobState(StrEnum):
    QUEUED = "queued"
    RUNNING = "running"
    SUCCEEDED = "succeeded"  # the handler ran to its end (its result may still say it failed)
    FAILED = "failed"
    CANCELLED = "cancelled"


#: a job in one of these states never runs again (a failed one only through a retry)
TERMINAL_STATES: frozenset[JobState] = frozenset(
    {JobState.SUCCEEDED, JobState.FAILED, JobState.CANCELLED})


class AttemptOutcome(StrEnum):
    """retry: a retryable failure, queued again; released: handed back at a worker's shutdown,
    not counted; lease_expired: its worker stopped heartbeating."""

    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    RETRY = "retry"
    CANCELLED = "cancelled"
    RELEASED = "released"
    LEASE_EXPIRED = "lease_expired"


__all__ = ["TERMINAL_STATES", "AttemptOutcome", "JobState"]
