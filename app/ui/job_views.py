"""What the console says about a job, beyond its queue state: what it is about (question or
instruction, pool, strategy), what came of it (an outcome separate from the state: a job that ran
to its end but whose robot failed its task is not a success), its progress in words, and where a
queued job waits. Pure functions of the job's data, plus the two queries the pages need."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.jobs.states import JobState
from app.store.models import Job

# The queue's state in words: "succeeded" only means the handler ran to its end.
STATE_LABELS: dict[str, str] = {
    JobState.QUEUED: "queued", JobState.RUNNING: "running", JobState.SUCCEEDED: "finished",
    JobState.FAILED: "job failed", JobState.CANCELLED: "cancelled"}


@dataclass(frozen=True)
class Outcome:
    label: str
    tone: str  # good, bad, neutral, pending (a CSS class)
    why: str = ""


@dataclass(frozen=True)
class JobContext:
    subject: str       # the question, the robot's instruction, or what the job works on
    pool: str
    strategy: str
    program: str       # a tabletop execute job's code ("" otherwise)
    label: str = "about"  # what the subject is: question, instruction, ...


def instruction_of(query: str) -> str:
    """The instruction in a Code-as-Policies query (its comment lines), else the text itself.

    >>> instruction_of("objects = ['red block', 'blue bowl']\\n# put the red block in the blue bowl.")
    'put the red block in the blue bowl.'
    >>> instruction_of("How many pens?")
    'How many pens?'
    """
    comments = [line.strip().lstrip("#").strip() for line in query.splitlines()
                if line.strip().startswith("#")]
    return " ".join(c for c in comments if c) or query.strip()


def _task_words(task: Any) -> str:
    if not isinstance(task, dict):
        return ""
    if task.get("instruction"):
        return str(task["instruction"])
    attributes = task.get("attributes") or {}
    words = ", ".join(f"{k} {v}" for k, v in attributes.items())
    return f"task {task.get('template', '?')}" + (f" ({words})" if words else "") + \
        (f", seed {task['seed']}" if task.get("seed") is not None else "")


def context_of(kind: str, payload: dict[str, Any] | None, result: dict[str, Any] | None) -> JobContext:
    """What the job is about, from what it was given and (once finished) what it reported.

    >>> context_of("solve", {"pool": "robot", "strategy": "mmr", "task": {"template": "stack"}},
    ...            {"question": "objects = ['a']\\n# stack the blocks."}).subject
    'stack the blocks.'
    >>> context_of("tabletop", {"code": "say('hi')", "scene": {"objects": ["red block"]}}, None).subject
    'scene: red block'
    """
    payload, result = payload or {}, result or {}
    subject, label = "", "about"
    if kind == "tabletop":
        label = "instruction"
        subject = _task_words(result.get("task")) or _task_words(payload.get("task"))
        if not subject and isinstance(payload.get("scene"), dict):
            subject = "scene: " + ", ".join(map(str, payload["scene"].get("objects") or []))
    elif kind == "solve":
        query = result.get("question") or payload.get("question") or ""
        robot = bool(payload.get("task")) or result.get("domain") == "tabletop"
        label = "instruction" if robot else "question"
        subject = (instruction_of(query) if robot else query.strip()) if query \
            else _task_words(payload.get("task"))
    elif kind == "augment":
        stages = payload.get("stages")
        subject = "augment" + (f" stages {', '.join(map(str, stages))}" if stages else "")
    else:
        subject = str(payload.get("question") or "")
    return JobContext(subject=subject, pool=str(payload.get("pool") or result.get("pool") or ""),
                      strategy=str(payload.get("strategy") or result.get("strategy") or ""),
                      program=str(payload.get("code") or "") if kind == "tabletop" else "",
                      label=label)


def outcome_of(kind: str, status: str, result: dict[str, Any] | None,
               error: dict[str, Any] | None = None) -> Outcome:
    """What came of the job: for a finished one, whether its task was done.

    >>> outcome_of("tabletop", "succeeded", {"success": False}).label
    'task failed'
    >>> outcome_of("solve", "succeeded", {"ok": True, "correct": True}).tone
    'good'
    >>> outcome_of("augment", "succeeded", {"counts": {"accepted": 0, "rejected": 5}}).label
    'nothing accepted'
    """
    result = result or {}
    if status == JobState.QUEUED:
        return Outcome("waiting", "pending")
    if status == JobState.RUNNING:
        return Outcome("running", "pending")
    if status == JobState.CANCELLED:
        return Outcome("cancelled", "neutral")
    if status == JobState.FAILED:
        return Outcome("not run to the end", "bad", (error or {}).get("message", ""))
    err = result.get("error") or {}
    why = f"{err.get('type', 'error')}: {err.get('message', '')}" if err else ""
    if kind == "tabletop":
        if result.get("success") is True:
            return Outcome("task passed", "good")
        if result.get("success") is False:
            return Outcome("task failed", "bad", why)
        return (Outcome("program error", "bad", why) if err
                else Outcome("ran (no task to check)", "neutral"))
    if kind == "solve":
        if result.get("success") is not None:
            return (Outcome("task passed", "good") if result["success"]
                    else Outcome("task failed", "bad", why))
        if result.get("correct") is not None:
            return (Outcome("correct", "good") if result["correct"]
                    else Outcome("wrong answer", "bad"))
        return Outcome("answered", "neutral") if result.get("ok") else Outcome("no answer", "bad", why)
    if kind == "augment":
        accepted = (result.get("counts") or {}).get("accepted", 0)
        return (Outcome(f"{accepted} accepted", "good") if accepted
                else Outcome("nothing accepted", "bad"))
    return Outcome("done", "neutral")


def progress_words(kind: str, progress: dict[str, Any] | None) -> str:
    """A job's progress as a sentence, not its raw keys.

    >>> progress_words("augment", {"examples_done": 8, "examples_total": 8, "accepted": 5,
    ...                            "rejected": 73, "llm_calls": 108})
    '8 of 8 seeds done: 5 accepted, 73 rejected, 108 LLM calls'
    >>> progress_words("tabletop", {"stage": "running", "actions_started": 2, "child_calls": 0})
    'running the program: 2 robot actions so far'
    """
    p = progress or {}
    if not p:
        return ""
    if kind == "augment":
        words = [f"{p.get('accepted', 0)} accepted", f"{p.get('rejected', 0)} rejected"]
        if p.get("skipped"):
            words.append(f"{p['skipped']} skipped")
        words.append(f"{p.get('llm_calls', 0)} LLM calls")
        return f"{p.get('examples_done', 0)} of {p.get('examples_total', '?')} seeds done: " + ", ".join(words)
    if kind == "tabletop":
        acts, calls = p.get("actions_started", 0), p.get("child_calls", 0)
        counted = f"{acts} robot action{'s' if acts != 1 else ''}" + (
            f" and {calls} child LLM call{'s' if calls != 1 else ''}" if calls else "")
        if p.get("stage") == "done":
            return f"the program ended after {counted}"
        return f"running the program: {counted} so far"
    if kind == "solve":
        stage = str(p.get("stage", "")).replace("_", " ")
        if p.get("attempt"):
            return f"{stage or 'working'}, try {p['attempt']}" + (
                f" of {p['tries']}" if p.get("tries") else "")
        return stage
    if "done" in p and "total" in p:
        return f"{p['done']} of {p['total']} done"
    return ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in p.items())


@dataclass(frozen=True)
class QueuePlace:
    ahead: int     # queued jobs that were queued before it
    running: int   # jobs running now (the workers' hands are full with those)


def queue_place(session: Session, job_id: str) -> QueuePlace:
    """Where a queued job waits: how many queued jobs are ahead of it, how many run."""
    created = select(Job.created_at).where(Job.id == job_id).scalar_subquery()
    ahead = session.scalar(select(func.count()).select_from(Job).where(
        Job.status == JobState.QUEUED, Job.created_at < created)) or 0
    running = session.scalar(select(func.count()).select_from(Job).where(Job.status == JobState.RUNNING)) or 0
    return QueuePlace(int(ahead), int(running))


@dataclass(frozen=True)
class JobRow:
    """A job in the console's list: its summary, what it is about and what came of it."""

    id: str
    kind: str
    status: str
    state: str
    attempts: int
    max_attempts: int
    created_at: Any
    finished_at: Any
    context: JobContext
    outcome: Outcome
    progress: str


def job_rows(session: Session, *, status: str | None, kind: str | None, limit: int) -> list[JobRow]:
    """The newest jobs (of one status and kind when given) with their context and outcome:
    one query, payloads and results included (images are not)."""
    stmt = select(Job.id, Job.kind, Job.status, Job.payload, Job.result, Job.error, Job.progress,
                  Job.attempts, Job.max_attempts, Job.created_at, Job.finished_at) \
        .order_by(Job.created_at.desc(), Job.id).limit(limit)
    if status:
        stmt = stmt.where(Job.status == status)
    if kind:
        stmt = stmt.where(Job.kind == kind)
    rows = []
    for r in session.execute(stmt).all():
        rows.append(JobRow(
            id=r.id, kind=r.kind, status=r.status, state=STATE_LABELS.get(r.status, r.status),
            attempts=r.attempts, max_attempts=r.max_attempts, created_at=r.created_at,
            finished_at=r.finished_at, context=context_of(r.kind, r.payload, r.result),
            outcome=outcome_of(r.kind, r.status, r.result, r.error),
            progress=progress_words(r.kind, r.progress)))
    return rows
