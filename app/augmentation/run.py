"""Augmenting a pool: seeds in, accepted examples stored (origin ``augmented``), a report out.

Each seed is augmented and its accepted examples committed before the next seed starts, so a
cancelled or crashed run keeps what it finished. A rerun is safe: the LLM calls are cached
(same prompts, same seeds, same answers) and `add_examples` refuses what the pool already holds,
so the same examples are reported again (``stored: "existing"``) rather than written twice.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from app.augmentation.adapters import (
    AUGMENT_TEMPLATES,
    LLMGenerator,
    PythonExecutor,
    SandboxExecutor,
    TabletopExecutor,
    template_demos,
)
from app.augmentation.schemas import (
    AcceptedOut,
    AugmentCounts,
    AugmentIn,
    AugmentResult,
    RejectedOut,
    SkippedOut,
)
from app.core.augmentation import AugmentEnv, Candidate, Item, Rejection, augment_seed
from app.domains import PYTHON_DOMAIN
from app.domains.checks import TESTS_KEY, CanonicalAnswer
from app.errors import InvalidInput
from app.examples.schemas import ExampleIn
from app.examples.store import add_examples, get_pool
from app.store.models import Example

if TYPE_CHECKING:
    from app.config import Settings
    from app.protocols import Encoder, LanguageModel
    from app.services import Services

MAX_TEXT_IN_RESULT = 600


@dataclass
class Seed:
    id: int
    item: Item
    tests: str | None = None  # the python domain's metadata.tests


def load_seeds(session: Session, request: AugmentIn) -> tuple[Any, list[Seed], list[Item]]:
    """The pool, the examples to augment (``example_ids``, else every seed example) and the
    references shown in prompts (the pool's seed examples); rejected examples are neither."""
    pool = get_pool(session, request.pool)
    rows = session.scalars(select(Example).where(Example.pool_id == pool.id,
                                                 Example.review_state != "rejected")
                           .order_by(Example.id)).all()
    by_id = {r.id: r for r in rows}
    if request.example_ids:
        missing = [i for i in request.example_ids if i not in by_id]
        if missing:
            raise InvalidInput(f"example_ids: {missing[0]} is not an example of pool "
                               f"{pool.name!r} (or it was rejected in review)",
                               field="example_ids")
        chosen = [by_id[i] for i in dict.fromkeys(request.example_ids)]
    else:
        chosen = [r for r in rows if r.origin == "seed"]
    references = [_item(r) for r in rows if r.origin == "seed"]
    return pool, [Seed(r.id, _item(r), (r.meta or {}).get(TESTS_KEY)) for r in chosen], references


def _item(row: Example) -> Item:
    return Item(row.question, row.answer, row.passage, row.expected_output)


def check_limits(request: AugmentIn, settings: Settings) -> None:
    """The request's iterations and retries within the service's limits (InvalidInput)."""
    if request.iterations > settings.augment.max_iterations:
        raise InvalidInput(f"iterations: at most {settings.augment.max_iterations} "
                           "(EXEMPLAR_AUGMENT_MAX_ITERATIONS)", field="iterations")
    if request.retries > settings.augment.max_retries:
        raise InvalidInput(f"retries: at most {settings.augment.max_retries} "
                           "(EXEMPLAR_AUGMENT_MAX_RETRIES)", field="retries")


def llm_generator(llm: LanguageModel, settings: Settings, tag: str | None) -> LLMGenerator:
    """The LLM as the stages' generator, sampling retries as the settings say."""
    return LLMGenerator(llm, temperature=settings.augment.temperature, seed=settings.augment.seed,
                        tag=tag)


def build_executor(domain: str, services: Services, tag: str | None = None,
                   answer_check: str | None = None) -> Any:
    """The executor that checks a candidate's program: the math sandbox, the python domain's
    (with the pool's answer_check), or the tabletop."""
    if domain == "math":
        return SandboxExecutor(services.math_sandbox)
    if domain == PYTHON_DOMAIN:
        return PythonExecutor(services.python_sandbox, answer_check=answer_check or "ans")
    settings = services.settings
    return TabletopExecutor(services.tabletop_sandbox, services.llm.get,
                            timeout_s=settings.tabletop.timeout_s,
                            max_actions=settings.tabletop.max_actions, tag=tag)


def run_augment(
    services: Services,
    request: AugmentIn,
    *,
    tag: str,
    progress: Callable[[Mapping[str, Any]], None] = lambda p: None,
    checkpoint: Callable[[], None] = lambda: None,
) -> AugmentResult:
    """`augment_pool` with a process's `Services` (the job and `exemplar augment`): its LLM,
    the sandbox of the pool's domain, its embedder, and the settings' threshold and seed."""
    settings = services.settings
    with services.sessions() as session:
        pool = get_pool(session, request.pool)
        domain, answer_check = pool.domain, pool.answer_check
    return augment_pool(
        services.sessions, request, generator=llm_generator(services.llm.get(), settings, tag),
        executor=build_executor(domain, services, tag, answer_check), embedder=services.embedder,
        threshold=settings.augment.similarity_threshold, seed=settings.augment.seed,
        progress=progress, checkpoint=checkpoint, actor=f"augmentation {tag}")


def augment_pool(
    sessions: sessionmaker,
    request: AugmentIn,
    *,
    generator: Any,
    executor: Any,
    embedder: Encoder,
    threshold: float,
    seed: int,
    progress: Callable[[Mapping[str, Any]], None] = lambda p: None,
    checkpoint: Callable[[], None] = lambda: None,
    templates: Mapping[str, str] | None = None,
    actor: str | None = None,
) -> AugmentResult:
    """Run the requested stages over the pool's seeds and store what passes (review state
    ``pending``, recorded as `actor`'s); the job result."""
    with sessions() as session:
        pool, seeds, references = load_seeds(session, request)
        pool_id, domain = pool.id, pool.domain
    templates = templates or AUGMENT_TEMPLATES
    env = AugmentEnv(generator=generator, executor=executor, embed=embedder.encode,
                     references=references, retries=request.retries, threshold=threshold,
                     seed=seed, checkpoint=checkpoint, use_abs=False, templates=templates,
                     demos=template_demos(templates))
    accepted: list[AcceptedOut] = []
    rejected: list[RejectedOut] = []
    skipped: list[SkippedOut] = []
    attempts = 0

    def report_progress(done: int) -> None:
        progress({"examples_done": done, "examples_total": len(seeds),
                  "accepted": len(accepted), "rejected": len(rejected), "skipped": len(skipped),
                  "llm_calls": env.llm_calls})

    report_progress(0)
    for done, seed_example in enumerate(seeds, start=1):
        checkpoint()
        bind_seed = getattr(executor, "bind_seed", None)
        if bind_seed is not None:
            # the python domain's tests are the seed's: runs of another seed's tests do not count
            bind_seed(seed_example.tests)
            env = replace(env, _runs={})
        report = augment_seed(env, seed_example.item, stages=tuple(request.stages),
                              iterations=request.iterations)
        stored = store_accepted(sessions, pool_id, seed_example.id, report.accepted, embedder,
                                actor=actor)
        accepted.extend(stored)
        rejected.extend(rejected_out(seed_example.id, r) for r in report.rejected)
        if report.skipped:
            skipped.append(SkippedOut(seed_id=seed_example.id, reason=report.skipped))
        attempts += report.attempts
        report_progress(done)
    created = sum(1 for a in accepted if a.stored == "created")
    return AugmentResult(
        pool=request.pool, domain=domain, stages=list(request.stages),
        iterations=request.iterations, retries=request.retries,
        counts=AugmentCounts(seeds=len(seeds), accepted=len(accepted), created=created,
                             already_stored=len(accepted) - created, rejected=len(rejected),
                             skipped=len(skipped), attempts=attempts, llm_calls=env.llm_calls),
        yield_=round(len(accepted) / attempts, 4) if attempts else None,
        llm_calls_per_accepted=round(env.llm_calls / len(accepted), 2) if accepted else None,
        accepted=accepted, rejected=rejected, skipped=skipped)


def rejected_out(seed_id: int, rejection: Rejection) -> RejectedOut:
    """core's Rejection -> the result's record: long texts clipped, empty fields left out."""
    fields = {k: (v[:MAX_TEXT_IN_RESULT] if isinstance(v, str) else v)
              for k, v in vars(rejection).items()}
    return RejectedOut(seed_id=seed_id, **{k: (None if v == "" else v) for k, v in fields.items()})


def store_accepted(sessions: sessionmaker, pool_id: int, seed_id: int,
                   accepted: Sequence[Candidate], embedder: Encoder,
                   actor: str | None = None) -> list[AcceptedOut]:
    """Write one seed's accepted examples in order (a parent before its children), each with
    origin ``augmented`` (so review state ``pending``), parent, stage and iteration; one
    transaction per seed."""
    from app.store.models import Pool

    ids: list[int] = []
    out: list[AcceptedOut] = []
    if not accepted:
        return out
    with sessions() as session:
        pool = session.get(Pool, pool_id)
        for candidate in accepted:
            parent_id = seed_id if candidate.source is None else ids[candidate.source]
            meta = {"augmentation": {"seed_id": seed_id, "attempt": candidate.attempt,
                                     "similarity": candidate.similarity}}
            if candidate.operation:
                meta["augmentation"]["operation"] = candidate.operation
            expected = _jsonable(candidate.item.output)
            draft = ExampleIn(question=candidate.item.question, answer=candidate.item.answer,
                              passage=candidate.item.passage, metadata=meta, origin="augmented",
                              parent_id=parent_id, stage=candidate.stage,
                              iteration=candidate.iteration,
                              expected_output=expected)
            result = add_examples(session, pool, [draft], embedder, actor=actor)
            if result.created:
                example_id, state = result.created[0].id, "created"
            else:
                example_id, state = result.duplicates[0][1], "existing"
            ids.append(example_id)
            out.append(AcceptedOut(
                id=example_id, parent_id=parent_id, seed_id=seed_id, stage=candidate.stage,
                iteration=candidate.iteration, question=candidate.item.question,
                passage=candidate.item.passage, answer=candidate.item.answer,
                expected_output=expected, stored=state))
        session.commit()
    return out


def _jsonable(value: Any) -> Any:
    from app.sandbox.execution import jsonable_answer

    if isinstance(value, CanonicalAnswer):  # the python domain's: the value itself
        return jsonable_answer(value.value)
    return jsonable_answer(value)
