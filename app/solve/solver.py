"""Solving one question: select the examples, prompt the LLM, run its program, retry with the
error; what POST /v1/solve, the `solve` job and the benchmarks call.

    from app.services import build_services
    from app.solve import SolveIn, solve

    with build_services() as services:
        solved = solve(services, SolveIn(pool="math", question="2 pens at $3 each; total?",
                                         strategy="fixed", retries=1, expected=6))
        solved.out.ans, solved.out.correct, [s.step for s in solved.out.steps]

Where each part runs. The LLM's program never runs in the calling process: math programs go
to the math sandbox (`Services.math_sandbox`, forked children without network or file writes),
robot programs to the tabletop sandbox (`Services.tabletop_sandbox`, a PyBullet scene per child).
The API runs a math solve itself (the LLM call and the sandbox run take a thread of its pool,
as /v1/select and /v1/execute do). A tabletop solve needs the simulator, which only workers
hold, and each retry needs the previous episode's verdict; so the API never waits per try:
it enqueues the whole solve as one job of kind `solve` (app.solve.jobs), and the worker runs
selection, the LLM calls (the program's and its child programs') and every episode. That keeps
`?wait=false` a plain 202 + job, lets `?wait=true` wait on one job, and lets a benchmark spread
trials over workers. Renders of try n are stored with the job as `try<n>_<name>`.

Accounting: every step's LLM calls, cache hits and server-counted tokens come from the LLM
layer (`Completion.usage`, `cached`) and the selection service (its feature calls), seconds from
the wall clock around the step.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from app import telemetry
from app.core import solve as core
from app.errors import InvalidInput, Unavailable
from app.solve.schemas import (
    ExampleUsed,
    RenderRef,
    SelectionSummary,
    SolveIn,
    SolveOut,
    StepOut,
    Totals,
    TryOut,
    VoteGroup,
    VoteOut,
)

if TYPE_CHECKING:
    from app.services import Services

TABLETOP_DOMAIN = "tabletop"


@dataclass(frozen=True)
class Problem:
    """What the prompt ends with, and for the tabletop what the episode runs in."""

    question: str
    passage: str | None
    task: dict[str, Any] | None = None  # the full task (scene, referents, check)
    scene: dict[str, Any] | None = None


@dataclass
class Solved:
    """A solve's response body, and the PNG renders of its episodes by name."""

    out: SolveOut
    images: dict[str, bytes] = field(default_factory=dict)


def pool_domain(services: Services, pool: str) -> tuple[str, str]:
    """(domain, prompt_format) of a pool; NotFound (404) when there is none."""
    with services.sessions() as session:
        info = services.selection.pool_info(session, pool)
    return info.domain, info.prompt_format


def problem_for(domain: str, spec: SolveIn) -> Problem:
    """The query the prompt ends with. Tabletop: the task's CaP query, or the scene's objects
    with the instruction; InvalidInput (422) when the request does not fit the pool's domain."""
    from app.tabletop.cap_format import format_query, parse_query

    if domain == TABLETOP_DOMAIN and spec.samples > 1:
        raise InvalidInput("samples (a vote over the answers) is for math pools; a tabletop "
                           "episode has no answer to vote on: use retries", field="samples")
    if domain != TABLETOP_DOMAIN:
        if spec.task is not None or spec.scene is not None:
            field = "task" if spec.task is not None else "scene"
            raise InvalidInput(f"{field} is for tabletop pools; this pool's domain is {domain!r}",
                               field=field)
        if spec.question is None:
            raise InvalidInput("question is required", field="question")
        return Problem(spec.question, spec.passage)

    if spec.task is not None:
        from app.tabletop.tasks import task_from_spec

        try:
            task = task_from_spec(spec.task)
        except (ValueError, KeyError, TypeError) as exc:
            raise InvalidInput(f"task: {exc}", field="task") from None
        return Problem(task["query"], None, task=task)
    if spec.scene is None:
        raise InvalidInput('a tabletop pool solves a task {"template": "pick_place", "seed": 0} or an '
                           'instruction in a scene {"objects": ["red block", "blue bowl"]}; give one',
                           field="task")
    from app.tabletop.scene import normalize_scene

    try:
        objects = [o["name"] for o in normalize_scene(spec.scene)]
    except (ValueError, KeyError, TypeError) as exc:
        raise InvalidInput(f"scene: {exc}", field="scene") from None
    if spec.question is None:
        raise InvalidInput("question (the instruction) is required with a scene", field="question")
    try:
        parse_query(spec.question)
        question = spec.question.strip()
    except (ValueError, SyntaxError):
        question = format_query(objects, spec.question.strip())
    return Problem(question, None, scene=spec.scene)


def check_request(services: Services, spec: SolveIn) -> tuple[str, Problem]:
    """The pool's domain and the problem, or the 404 / 422 the request deserves (the API calls
    this before it queues a tabletop solve, so a bad request never becomes a job)."""
    domain, _ = pool_domain(services, spec.pool)
    return domain, problem_for(domain, spec)


def solve(
    services: Services,
    spec: SolveIn,
    *,
    tag: str | None = None,
    job_id: str | None = None,
    progress: Callable[[Mapping[str, Any]], None] | None = None,
    check_cancelled: Callable[[], None] | None = None,
) -> Solved:
    """Solve one question over `spec.pool` with `services` (any `app.services.Services`).

    Raises NotFound (unknown pool), InvalidInput (bad knobs, a request the pool's domain does
    not take), an `LLMError` (the LLM is down or refuses: its `http_status`), Unavailable (no
    sandbox). A program that fails is not an error: it is a try with its `failure`.
    `tag` labels the LLM calls (`llm.usage(tag=...)`); `job_id` makes render URLs.
    """
    from app.llm import prompts
    from app.selection.selector import FORMAT_TEMPLATES

    report = progress or (lambda _p: None)
    cancelled = check_cancelled or (lambda: None)
    domain, problem = check_request(services, spec)
    knobs = spec.select
    report({"stage": "selecting"})
    t0 = time.perf_counter()
    selected = services.selection.select(
        spec.pool, problem.question, passage=problem.passage, strategy=spec.strategy,
        overrides=knobs.overrides() if knobs else None, order=knobs.order if knobs else None)
    steps = [StepOut(step="features", attempt=0, llm_calls=selected.llm_calls,
                     cached_calls=selected.feature_cached_calls,
                     prompt_tokens=selected.feature_prompt_tokens,
                     completion_tokens=selected.feature_completion_tokens,
                     seconds=round(selected.timings_ms.get("features", 0.0) / 1000.0, 4))]
    template = prompts.load(FORMAT_TEMPLATES.get(selected.prompt_format, selected.prompt_format))
    # the template's prefill (if any) ends the rendered prompt; the program starts with it
    prefill = template.render([], {"question": problem.question, "context": problem.passage or ""},
                              header="").prefill
    run = _episode_runner(services, spec, problem, tag) if domain == TABLETOP_DOMAIN else \
        _math_runner(services, spec, domain)

    llm = None
    tries: list[TryOut] = []
    images: dict[str, bytes] = {}
    temperature = spec.sampling_temperature
    sampled = {"temperature": temperature, "seed": None, "cache": None}
    finals: list[TryOut] = []  # each sample's last try
    for sample in range(1, spec.samples + 1):
        if temperature > 0:
            # a seeded sample is one fixed draw: cached under its seed, so a rerun is free
            sampled = {"temperature": temperature, "seed": spec.seed + sample - 1, "cache": True}
        failed: list[tuple[str, str]] = []
        chain: list[TryOut] = []
        while True:
            attempt = len(chain) + 1
            cancelled()
            report({"stage": "generating", "attempt": attempt, "tries": spec.retries + 1,
                    "sample": sample, "samples": spec.samples})
            if llm is None:
                llm = services.llm.get()
            prompt = core.follow_up_prompt(selected.prompt, failed, selected.prompt_format)
            t_gen = time.perf_counter()
            done = llm.complete(prompt, role=template.role,
                                stop=template.stop if attempt == 1 else core.retry_stops(template.stop),
                                max_tokens=spec.max_tokens or template.max_tokens,
                                repeat_penalty=template.repeat_penalty, tag=tag,
                                **{k: v for k, v in sampled.items() if v is not None},
                                **({"grammar": template.grammar} if template.grammar else {}))
            steps.append(StepOut(step="generation" if attempt == 1 else "retry", attempt=attempt,
                                 sample=sample, llm_calls=0 if done.cached else 1,
                                 cached_calls=int(done.cached),
                                 prompt_tokens=done.usage.prompt_tokens,
                                 completion_tokens=done.usage.completion_tokens,
                                 seconds=round(time.perf_counter() - t_gen, 4)))
            code = core.clean_program(prefill + done.text)
            cancelled()
            report({"stage": "executing", "attempt": attempt, "tries": spec.retries + 1,
                    "sample": sample, "samples": spec.samples})
            t_run = time.perf_counter()
            outcome, usage, episode_images = run(code, attempt)
            steps.append(StepOut(step="execution", attempt=attempt, sample=sample, **usage,
                                 seconds=round(time.perf_counter() - t_run, 4)))
            prefix = f"try{attempt}" if spec.samples == 1 else f"s{sample}_try{attempt}"
            for name, png in episode_images.items():
                images[f"{prefix}_{name}"] = png
            chain.append(TryOut(
                attempt=attempt, sample=sample, code=code,
                prompt_added=prompt[len(selected.prompt):] if attempt > 1 else None,
                prompt_tokens=done.usage.prompt_tokens,
                completion_tokens=done.usage.completion_tokens,
                cached=done.cached, finish_reason=done.finish_reason,
                renders=[RenderRef(name=f"{prefix}_{n}",
                                   url=f"/v1/jobs/{job_id}/images/{prefix}_{n}" if job_id else None)
                         for n in episode_images],
                **outcome))
            failure = chain[-1].failure
            if not core.should_retry(failure, attempt, spec.retries):
                break
            failed.append((code, failure))
        tries.extend(chain)
        finals.append(chain[-1])

    vote = None
    last = finals[-1]
    if spec.samples > 1:
        winner, groups = core.majority_vote([t.ans if t.failure is None else None for t in finals])
        if winner is not None:
            last = finals[winner]
        vote = VoteOut(samples=spec.samples, voted=sum(t.failure is None for t in finals),
                       chosen_sample=None if winner is None else winner + 1,
                       temperature=temperature,
                       groups=[VoteGroup(ans=finals[first].ans, samples=[m + 1 for m in members])
                               for first, members in groups])
    report({"stage": "done", "attempt": last.attempt, "tries": spec.retries + 1,
            "sample": last.sample, "samples": spec.samples})
    out = SolveOut(
        pool=selected.pool, domain=domain, strategy=selected.strategy,
        strategy_used=selected.strategy_used or selected.strategy, why=selected.why,
        model=str(llm.model),
        question=problem.question, passage=problem.passage, ok=last.failure is None,
        ans=last.ans, correct=last.correct, success=last.success, error=last.error,
        code=last.code, renders=last.renders, tries=tries,
        examples=[ExampleUsed(id=e.id, position=i, question=e.question, passage=e.passage,
                              origin=e.origin) for i, e in enumerate(selected.examples)],
        prompt=selected.prompt, prompt_tokens=tries[0].prompt_tokens,
        selection=SelectionSummary(stop_reason=selected.stop_reason, candidates=selected.candidates,
                                   concepts=selected.concepts, rough_answer=selected.rough_answer,
                                   llm_errors=selected.llm_errors, timings_ms=selected.timings_ms),
        steps=steps,
        totals=Totals(llm_calls=sum(s.llm_calls for s in steps),
                      cached_calls=sum(s.cached_calls for s in steps),
                      prompt_tokens=sum(s.prompt_tokens for s in steps),
                      completion_tokens=sum(s.completion_tokens for s in steps),
                      seconds=round(time.perf_counter() - t0, 4)),
        vote=vote,
        job_id=job_id,
    )
    return Solved(out, images)


# --- running a program ------------------------------------------------------------------------

NO_LLM_USAGE = {"llm_calls": 0, "cached_calls": 0, "prompt_tokens": 0, "completion_tokens": 0}
EMPTY_PROGRAM = {"type": "EmptyProgram", "message": "the LLM wrote no program", "line": None}

Runner = Callable[[str, int], tuple[dict[str, Any], dict[str, int], dict[str, bytes]]]


def _math_runner(services: Services, spec: SolveIn, domain: str = "math") -> Runner:
    """PoT programs in the math sandbox (python-domain programs in theirs, app/domains):
    (try fields, LLM usage, images) per program."""
    from app.domains import PYTHON_DOMAIN
    from app.sandbox import SandboxUnavailable
    from app.sandbox.execution import execute_python

    if domain == PYTHON_DOMAIN:
        from app.domains.solving import execute_program as execute_python  # noqa: F811
    sandbox = services.python_sandbox if domain == PYTHON_DOMAIN else services.math_sandbox

    limit = services.settings.sandbox.timeout_max_s
    if spec.timeout_s is not None and spec.timeout_s > limit:
        raise InvalidInput(f"timeout_s: at most {limit:g} s for math (EXEMPLAR_SANDBOX_TIMEOUT_MAX_S)",
                           field="timeout_s")

    def run(code: str, _attempt: int):
        if not code:
            execution = {"ans": None, "stdout": "", "error": EMPTY_PROGRAM}
        else:
            try:
                with telemetry.span("sandbox.run", {"exemplar.sandbox.profile": "math",
                                                    "exemplar.sandbox.timeout_s": spec.timeout_s}) as span:
                    execution = execute_python(sandbox, code, timeout_s=spec.timeout_s,
                                               expected=spec.expected, use_abs=spec.use_abs)
                    telemetry.set_attributes(span, {"exemplar.sandbox.error":
                                                    (execution.get("error") or {}).get("type")})
            except SandboxUnavailable as exc:
                raise Unavailable(f"the sandbox is not available: {exc}") from None
        fields = {"ans": execution.get("ans"), "stdout": execution.get("stdout", ""),
                  "error": execution.get("error"), "failure": core.math_failure(execution)}
        if spec.expected is not None:
            fields["correct"] = bool(execution.get("correct", False))
        return fields, dict(NO_LLM_USAGE), {}

    return run


class _CountingLLM:
    """The process's LLM for an episode's child programs, resolved on the first call, with
    each completion kept for the execution step's accounting."""

    def __init__(self, get_llm: Callable[[], Any]) -> None:
        self._get = get_llm
        self.completions: list[Any] = []

    def complete(self, prompt: str, **kwargs: Any) -> Any:
        done = self._get().complete(prompt, **kwargs)
        self.completions.append(done)
        return done

    def usage(self) -> dict[str, int]:
        return {"llm_calls": sum(not c.cached for c in self.completions),
                "cached_calls": sum(bool(c.cached) for c in self.completions),
                "prompt_tokens": sum(c.usage.prompt_tokens for c in self.completions),
                "completion_tokens": sum(c.usage.completion_tokens for c in self.completions)}


def _episode_runner(services: Services, spec: SolveIn, problem: Problem, tag: str | None) -> Runner:
    """Robot programs in the tabletop sandbox (a worker's); child programs answered by the LLM."""
    from app.sandbox import SandboxUnavailable
    from app.tabletop.execution import host_calls, run_program

    settings = services.settings

    def run(code: str, _attempt: int):
        if not code:
            result = {"success": False if problem.task else None, "error": EMPTY_PROGRAM}
            return _episode_fields(result), dict(NO_LLM_USAGE), {}
        child_llm = _CountingLLM(services.llm.get)
        try:
            episode = run_program(
                services.tabletop_sandbox, code, scene=problem.scene, task=problem.task,
                timeout_s=spec.timeout_s or settings.tabletop.timeout_s,
                max_actions=settings.tabletop.max_actions,
                host_handler=host_calls(lambda: child_llm, tag=tag))
        except SandboxUnavailable as exc:
            raise Unavailable(f"the tabletop sandbox is not available: {exc}") from None
        return _episode_fields(episode.result), child_llm.usage(), episode.images

    return run


def _episode_fields(result: dict[str, Any]) -> dict[str, Any]:
    return {"success": result.get("success"), "error": result.get("error"),
            "stdout": result.get("stdout") or "", "failure": core.episode_failure(result),
            "episode": {k: v for k, v in result.items() if k not in ("stdout",)}}
