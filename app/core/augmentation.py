"""The three augmentation stages of the paper (section 3.1, Figures 2 and 3), over protocols.

Nothing here does I/O: the LLM is a :class:`TextGenerator`, the sandbox an :class:`Executor`,
the embedder a function from texts to unit vectors. ``app.augmentation`` wires the real ones.

- **Stage 1** (:func:`stage1`): the Question Rephraser says the seed's question in other words,
  the Answer Inferrer writes its program from the original pair; consistency against the seed.
- **Stage 2** (:func:`stage2`): the Answer Generator answers the refined question from *other*
  seed examples (not the one it came from); consistency against the refined answer. When every
  try fails, the seed's own question gets the same tries (against the seed's answer).
- **Stage 3** (:func:`stage3`): the answer program itself is extended by one ``+ - * /`` step with
  a sampled operand (so its new output is known), the Question Generator writes the question for
  it, the Answer Inferrer re-derives the program from that question; consistency against the
  modified program. Each of the ``iterations`` builds on the last accepted one.

Every stage tries up to ``1 + retries`` times; each failed try is a :class:`Rejection` naming the
check that failed. :func:`augment_seed` runs the stages for one seed and returns a
:class:`SeedReport`; a seed whose own program fails is reported (``skipped``), not raised.

With the service's generator, executor and embedder (``app.augmentation``):

    env = AugmentEnv(generator=LLMGenerator(llm), executor=SandboxExecutor(pool),
                     embed=embedder.encode, threshold=settings.augment.similarity_threshold)
    report = augment_seed(env, Item("What is 2 + 3?", "ans = 2 + 3"), stages=(1,))
    [(c.stage, c.item.question, c.item.output) for c in report.accepted]
    # [(1, 'What is 2 plus 3?', 5)]

(tests/unit/augmentation/test_stages.py runs the same with scripted stand-ins.)
"""

from __future__ import annotations

import ast
import math
import random
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

from app.core.consistency import (
    ORIGINAL_FAILED,
    RunOutcome,
    Verdict,
    check_program,
    check_robot,
)
from app.core.texts import embedded_text

# Reasons a try is rejected before (or instead of) consistency checking.
EMPTY_OUTPUT = "empty_output"
QUESTION_UNCHANGED = "question_unchanged"
QUESTION_LOST_NUMBERS = "question_lost_numbers"
QUESTION_ADDED_NUMBERS = "question_added_numbers"
NOT_A_QUESTION = "not_a_question"
QUESTION_MISSING_OPERAND = "question_missing_operand"
SAME_AS_SOURCE = "same_as_source"
NOT_MODIFIABLE = "not_modifiable"
NO_OTHER_EXAMPLES = "no_other_examples"

# The prompt template of each step (names of app/llm/prompts; callers may swap in others).
DEFAULT_TEMPLATES = {
    "rephrase": "question_rephraser",     # stage 1: Question Rephraser
    "infer": "answer_inferrer",           # stage 1: Answer Inferrer
    "generate": "answer_generator",       # stage 2: Answer Generator
    "question": "question_generator",     # stage 3: Question Generator
    "extend": "answer_inferrer",          # stage 3: Answer Inferrer on the modified pair
}


@dataclass(frozen=True)
class Item:
    """A question-answer pair. ``passage``: SVAMP's passage (math) or CaP's scene line;
    ``output``: the answer's executed output (math), filled in by the stages."""

    question: str
    answer: str
    passage: str | None = None
    output: Any = None


class TextGenerator(Protocol):
    """The LLM, one prompt template per role: ``template`` is a name of app/llm/prompts,
    ``examples`` and ``query`` fill it; ``attempt`` (0, 1, ...) lets a retry sample anew."""

    def generate(self, template: str, examples: Sequence[Mapping[str, Any]],
                 query: Mapping[str, Any], *, attempt: int) -> str: ...


class Executor(Protocol):
    """Runs a program. Math: one outcome. Robot: one outcome per seeded scene, the same scenes
    for every program of the same ``item`` (``domain`` says which check applies)."""

    domain: str

    def run(self, program: str, item: Item) -> list[RunOutcome]: ...


Embed = Callable[[Sequence[str]], np.ndarray]


@dataclass
class AugmentEnv:
    """What the stages run against, and their knobs."""

    generator: TextGenerator
    executor: Executor
    embed: Embed
    threshold: float                      # consistency: least cosine of the answers' steps
    references: Sequence[Item] = ()       # other seed examples, shown as examples in prompts
    retries: int = 2
    use_abs: bool = False
    max_references: int = 3
    seed: int = 0
    checkpoint: Callable[[], None] = lambda: None   # raises to stop (cancellation)
    templates: Mapping[str, str] = field(default_factory=lambda: dict(DEFAULT_TEMPLATES))
    # Built-in demos of the templates that have them (template name -> demos): a step whose
    # template is here is shown the demos most similar to its query, not the references.
    demos: Mapping[str, Sequence[Mapping[str, Any]]] = field(default_factory=dict)
    max_demos: int = 2
    llm_calls: int = 0
    _runs: dict[tuple[str, str | None, str], list[RunOutcome]] = field(default_factory=dict)
    _vectors: dict[str, np.ndarray] = field(default_factory=dict)

    def vectors(self, texts: Sequence[str]) -> np.ndarray:
        """``embed(texts)``, each text embedded once per env (references and demos recur)."""
        missing = list(dict.fromkeys(t for t in texts if t not in self._vectors))
        if missing:
            for text, vector in zip(missing, self.embed(missing)):
                self._vectors[text] = np.asarray(vector, dtype=np.float32)
        return np.stack([self._vectors[t] for t in texts]) if texts else np.zeros((0, 0))

    def ask(self, template: str, examples: Sequence[Mapping[str, Any]],
            query: Mapping[str, Any], attempt: int) -> str:
        self.checkpoint()
        self.llm_calls += 1
        return self.generator.generate(template, examples, query, attempt=attempt)

    def run(self, program: str, item: Item) -> list[RunOutcome]:
        key = (program, item.passage, item.question if self.executor.domain != "math" else "")
        if key not in self._runs:
            self.checkpoint()
            self._runs[key] = self.executor.run(program, item)
        return self._runs[key]

    def judge(self, reference: Item, candidate_answer: str, scene_item: Item) -> tuple[Verdict, Any]:
        """Consistency of ``candidate_answer`` with ``reference.answer``; also the output."""
        ref_runs = self.run(reference.answer, scene_item)
        cand_runs = self.run(candidate_answer, scene_item)
        vectors = self.embed([reference.answer, candidate_answer])
        if self.executor.domain == "math":
            verdict = check_program(ref_runs[0], cand_runs[0], vectors[0], vectors[1],
                                    threshold=self.threshold, use_abs=self.use_abs)
            return verdict, cand_runs[0].ans
        verdict = check_robot(ref_runs, cand_runs, vectors[0], vectors[1], threshold=self.threshold)
        return verdict, None


@dataclass
class Candidate:
    """An accepted example. ``source``: index in the seed's accepted list it was derived
    from, or None for the seed itself."""

    stage: int
    iteration: int
    item: Item
    source: int | None
    attempt: int
    similarity: float | None
    operation: dict[str, Any] | None = None


@dataclass
class Rejection:
    stage: int
    iteration: int
    attempt: int
    reason: str
    detail: str = ""
    question: str | None = None
    answer: str | None = None         # the rejected candidate's program
    inferred: str | None = None       # stage 3: what the Answer Inferrer re-derived

    def as_dict(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if v is not None and v != ""}


@dataclass
class SeedReport:
    accepted: list[Candidate] = field(default_factory=list)
    rejected: list[Rejection] = field(default_factory=list)
    skipped: str | None = None        # why the seed was not augmented at all
    attempts: int = 0                 # tries over all stages
    llm_calls: int = 0


# --- text helpers ----------------------------------------------------------------------------

_NUMBER = re.compile(r"(?<![\w.])-?\d+(?:,\d{3})*(?:\.\d+)?")


def numbers_in(text: str) -> set[float]:
    """The numbers written in ``text`` as digits ("1,200" and "1200.0" are the same)."""
    out = set()
    for match in _NUMBER.findall(text or ""):
        try:
            out.add(float(match.replace(",", "")))
        except ValueError:
            pass
    return out


def problem_text(item: Item, domain: str = "math") -> str:
    """The whole word problem the LLM sees and stages compare: a math passage belongs to the
    question (`embedded_text`); a robot example's scene line stays out of it."""
    return embedded_text(item.question.strip(), item.passage if domain == "math" else None)


def split_problem(text: str, had_passage: bool) -> tuple[str | None, str]:
    """Back to (passage, question) for pools that keep them apart (SVAMP): the last sentence
    is the question when there is something before it."""
    text = " ".join(text.split())
    if not had_passage:
        return None, text
    sentences = re.split(r"(?<=[.!?])\s+", text)
    if len(sentences) >= 2:
        return " ".join(sentences[:-1]), sentences[-1]
    return None, text


def clean_question(text: str) -> str:
    text = text.strip()
    if text.lower().startswith("question:"):
        text = text[len("question:"):]
    return " ".join(text.split())


def clean_program(text: str) -> str:
    """The code a completion holds: no fences, no trailing blank lines or prose after them."""
    text = text.replace("```python", "").replace("```", "")
    lines = text.strip("\n").split("\n")
    while lines and not lines[-1].strip():
        lines.pop()
    return "\n".join(line.rstrip() for line in lines).strip("\n")


def _norm(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", " ", text.lower()).strip()


def most_similar(query: np.ndarray, candidates: np.ndarray, k: int) -> list[int]:
    """Indices of the ``k`` candidate rows most similar to ``query`` (cosine of unit vectors),
    least similar first: in a prompt the closest example then sits right before the query,
    where a small model copies from.

    >>> most_similar(np.array([1.0, 0.0]), np.array([[0.0, 1.0], [1.0, 0.0], [0.6, 0.8]]), 2)
    [2, 1]
    """
    if k <= 0 or len(candidates) == 0:
        return []
    scores = np.asarray(candidates, dtype=np.float64) @ np.asarray(query, dtype=np.float64)
    order = sorted(range(len(scores)), key=lambda i: (-scores[i], i))[:k]
    return order[::-1]


def _shots(env: AugmentEnv, exclude: Item | None, domain: str, *, start: int = 0) -> list[dict]:
    pool = [r for r in env.references if exclude is None or r.answer != exclude.answer]
    if not pool:
        return []
    k = min(env.max_references, len(pool))
    return [{"question": problem_text(pool[(start + i) % len(pool)], domain),
             "answer": pool[(start + i) % len(pool)].answer} for i in range(k)]


def _similar_shots(env: AugmentEnv, text: str, exclude: Item, domain: str) -> list[dict]:
    """The references (other than ``exclude``) whose problems are most similar to ``text``."""
    pool = [r for r in env.references if r.answer != exclude.answer]
    if not pool:
        return []
    problems = [problem_text(r, domain) for r in pool]
    vectors = env.vectors([text, *problems])
    chosen = most_similar(vectors[0], vectors[1:], min(env.max_references, len(pool)))
    return [{"question": problems[i], "answer": pool[i].answer} for i in chosen]


def _demos_for(env: AugmentEnv, template: str, text: str, key: str) -> list[dict] | None:
    """The ``max_demos`` built-in demos of ``template`` whose ``key`` field is most similar to
    ``text``; None when ``env.demos`` has none for it (the generator then uses its default)."""
    demos = [d for d in env.demos.get(template, ()) if d.get(key)]
    if not demos:
        return None
    vectors = env.vectors([text, *(str(d[key]) for d in demos)])
    return [dict(demos[i]) for i in most_similar(vectors[0], vectors[1:], env.max_demos)]


def _with_problem(item: Item, text: str, **changes: Any) -> Item:
    passage, question = split_problem(text, item.passage is not None)
    return replace(item, question=question, passage=passage, **changes)


def rewording_fault(text: str, asked: str, original: str) -> tuple[str, str] | None:
    """Why stage 1 refuses the rewording ``text`` of ``asked`` (the whole problem:
    ``original``) before asking for its answer, as (reason, detail); None when it may go on.

    >>> rewording_fault("How many pens are left?", "How many pens remain of 5?", "")
    ('question_lost_numbers', "missing ['5']")
    """
    if not text:
        return EMPTY_OUTPUT, "no question"
    if _norm(text) == _norm(asked):
        return QUESTION_UNCHANGED, ""
    lost = numbers_in(asked) - numbers_in(text)
    if lost:
        return QUESTION_LOST_NUMBERS, f"missing {sorted(_fmt(n) for n in lost)}"
    added = numbers_in(text) - numbers_in(original)
    if added:
        return QUESTION_ADDED_NUMBERS, f"new numbers {sorted(_fmt(n) for n in added)}"
    if "?" in asked and "?" not in text:
        return NOT_A_QUESTION, "the rewording asks nothing"
    return None


# --- stages ----------------------------------------------------------------------------------

def stage1(env: AugmentEnv, seed: Item, report: SeedReport) -> Candidate | None:
    """Question Rephraser, then Answer Inferrer, then consistency with the seed. With a
    passage (SVAMP) the question sentence is reworded and the passage kept as it is."""
    domain = env.executor.domain
    original = problem_text(seed, domain)
    keep_passage = bool(seed.passage) and domain == "math"
    asked = seed.question.strip() if keep_passage else original
    shots = _shots(env, seed, domain)
    rephrase_shots = _demos_for(env, env.templates["rephrase"], asked, "question") or shots
    infer_shots = _demos_for(env, env.templates["infer"], original, "original_question") or shots
    for attempt in range(env.retries + 1):
        report.attempts += 1
        text = clean_question(env.ask(env.templates["rephrase"], rephrase_shots,
                                      {"question": asked, "answer": seed.answer}, attempt))
        fault = rewording_fault(text, asked, original)
        if fault is not None:
            report.rejected.append(Rejection(1, 0, attempt, *fault, question=text or None))
            continue
        candidate = replace(seed, question=text) if keep_passage else _with_problem(seed, text)
        answer = clean_program(env.ask(env.templates["infer"], infer_shots, {
            "original_question": original, "original_answer": seed.answer,
            "question": problem_text(candidate, domain)}, attempt))
        found = _accept_or_reject(env, report, 1, 0, attempt, seed, seed,
                                  replace(candidate, answer=answer))
        if found is not None:
            return found
    return None


def stage2(env: AugmentEnv, refined: Item, origin: Item, report: SeedReport,
           source: int | None) -> Candidate | None:
    """Answer Generator from seed examples other than ``origin``; consistency with ``refined``."""
    domain = env.executor.domain
    others = [r for r in env.references if r.answer != origin.answer]
    if not others:
        report.rejected.append(Rejection(2, 0, 0, NO_OTHER_EXAMPLES,
                                         "stage 2 needs another seed example"))
        return None
    question = problem_text(refined, domain)
    # The seeds most like the question (a structurally similar solved problem is what a
    # small model can follow); retries sample anew from the same prompt.
    shots = _similar_shots(env, question, origin, domain)
    for attempt in range(env.retries + 1):
        report.attempts += 1
        answer = clean_program(env.ask(env.templates["generate"], shots, {"question": question}, attempt))
        if answer.strip() == refined.answer.strip():
            report.rejected.append(Rejection(2, 0, attempt, SAME_AS_SOURCE,
                                             "the answer repeats the refined one",
                                             question=question, answer=answer))
            continue
        candidate = _accept_or_reject(env, report, 2, 0, attempt, refined, refined,
                                      replace(refined, answer=answer), source=source)
        if candidate is not None:
            return candidate
    return None


def stage3(env: AugmentEnv, base: Item, iterations: int, report: SeedReport,
           source: int | None, *, first_index: int = 0) -> list[Candidate]:
    """Modify the program, write its question, re-derive it; ``iterations`` times, each on the
    last accepted one. Stops at the first iteration that fails every try.

    The Question Generator has two forms (paper Fig. 3d, "the prompt to modify question"):
    with a ``"question_extend"`` template it *modifies* the current problem: it is shown the
    current problem, the added program lines and the new number, and writes only the sentences
    that add the new step (one stating the new number, then the new question); the problem keeps its
    other sentences as they were. Reading the figure as taking the refined pair as context is
    ours: the paper gives the Question Generator the modified answer and names its prompt the
    one "to modify question". A small model copies a shown problem well and writes a new one
    from a bare program badly. Without that template (``"question"`` only) it writes the whole
    problem from the modified program, as before. Either way the Answer Inferrer then derives
    the program from the whole new problem and consistency with the modified program decides.
    """
    domain = env.executor.domain
    accepted: list[Candidate] = []
    if domain != "math":
        report.rejected.append(Rejection(3, 1, 0, NOT_MODIFIABLE,
                                         "stage 3 modifies numeric answers only"))
        return accepted
    rng = random.Random(env.seed * 7919 + len(base.answer))
    extend_template = env.templates.get("question_extend")
    current, current_source = base, source
    for iteration in range(1, iterations + 1):
        found = None
        for attempt in range(env.retries + 1):
            report.attempts += 1
            modified = modify_program(current.answer, current.output, rng, step=iteration)
            if modified is None:
                report.rejected.append(Rejection(
                    3, iteration, attempt, NOT_MODIFIABLE,
                    f"output {current.output!r} is not a number this can extend"))
                return accepted
            program, expected, operation = modified
            runs = env.run(program, current)
            if not runs[0].ok or not _same_number(runs[0].ans, expected):
                report.rejected.append(Rejection(3, iteration, attempt, NOT_MODIFIABLE,
                                                 f"modified program gave {runs[0].ans!r}: "
                                                 f"{runs[0].error}", answer=program))
                continue
            target = replace(current, answer=program, output=runs[0].ans)
            current_text = problem_text(current, domain)
            if extend_template:
                step = added_lines(current.answer, program)
                demos = _demos_for(env, extend_template, step, "step")
                written = clean_question(env.ask(extend_template, demos or [], {
                    "original_question": current_text, "original_answer": current.answer,
                    "answer": program, "step": step, "operand": operation["operand"]}, attempt))
                context = problem_context(current, domain)
                text = f"{context} {written}".strip() if written else ""
            else:
                shots = _shots(env, None, domain, start=attempt)
                written = text = clean_question(env.ask(env.templates["question"], shots,
                                                        {"answer": program}, attempt))
            if not written:
                report.rejected.append(Rejection(3, iteration, attempt, EMPTY_OUTPUT,
                                                 "no question", answer=program))
                continue
            if float(operation["operand"]) not in numbers_in(written):
                report.rejected.append(Rejection(
                    3, iteration, attempt, QUESTION_MISSING_OPERAND,
                    f"the question does not state {operation['operand']}", question=text,
                    answer=program))
                continue
            if extend_template and "?" not in written:
                report.rejected.append(Rejection(3, iteration, attempt, NOT_A_QUESTION,
                                                 "the added sentences ask nothing",
                                                 question=text, answer=program))
                continue
            infer_template = env.templates["extend"]
            examples = _demos_for(env, infer_template, written, "added")
            if examples is None:
                examples = _shots(env, None, domain, start=attempt)
            inferred = clean_program(env.ask(infer_template, examples, {
                "original_question": current_text,
                "original_answer": current.answer, "question": text}, attempt))
            verdict, _ = env.judge(target, inferred, current)
            if not verdict.consistent:
                report.rejected.append(Rejection(3, iteration, attempt, verdict.reason,
                                                 verdict.detail, question=text, answer=program,
                                                 inferred=inferred))
                continue
            found = Candidate(3, iteration, _with_problem(target, text), current_source, attempt,
                              verdict.similarity, operation)
            break
        if found is None:
            return accepted
        accepted.append(found)
        current = found.item
        current_source = first_index + len(accepted) - 1
    return accepted


def added_lines(program: str, modified: str) -> str:
    r"""The lines of ``modified`` from the first one that differs from ``program``: the step
    stage 3 added (what the paper's Figure 3 highlights in the modified answer).

    >>> print(added_lines("a = 2\nans = a * 3",
    ...                   "a = 2\nsubtotal = a * 3\nextra = 4\nans = subtotal + extra"))
    subtotal = a * 3
    extra = 4
    ans = subtotal + extra
    """
    old, new = program.rstrip("\n").split("\n"), modified.rstrip("\n").split("\n")
    same = 0
    while same < min(len(old), len(new)) and old[same] == new[same]:
        same += 1
    return "\n".join(new[same:])


def problem_context(item: Item, domain: str = "math") -> str:
    """The problem without its question: a math passage (SVAMP), else every sentence of the
    question but the last; "" when the problem is a single sentence.

    >>> problem_context(Item("Tom has 3 pens. He buys 2 more. How many pens does he have?", ""))
    'Tom has 3 pens. He buys 2 more.'
    """
    if item.passage and domain == "math":
        return item.passage.strip()
    return split_problem(item.question, True)[0] or ""


def _accept_or_reject(env: AugmentEnv, report: SeedReport, stage: int, iteration: int,
                      attempt: int, reference: Item, scene_item: Item, candidate: Item,
                      source: int | None = None) -> Candidate | None:
    question = problem_text(candidate, env.executor.domain)
    if not candidate.answer.strip():
        report.rejected.append(Rejection(stage, iteration, attempt, EMPTY_OUTPUT, "no program",
                                         question=question))
        return None
    verdict, output = env.judge(reference, candidate.answer, scene_item)
    if not verdict.consistent:
        report.rejected.append(Rejection(stage, iteration, attempt, verdict.reason,
                                         verdict.detail, question=question,
                                         answer=candidate.answer))
        return None
    return Candidate(stage, iteration, replace(candidate, output=output), source, attempt,
                     verdict.similarity)


def augment_seed(env: AugmentEnv, seed: Item, *, stages: Sequence[int] = (1, 2, 3),
                 iterations: int = 1) -> SeedReport:
    """All requested stages for one seed. Stage 2 answers stage 1's refined question (the
    seed's own when stage 1 is not run, failed, or no answer to the refined one passed);
    stage 3 builds on the latest accepted example (stage 2, else stage 1, else the seed)."""
    report = SeedReport()
    calls_before = env.llm_calls
    seed_runs = env.run(seed.answer, seed)
    failed = [r for r in seed_runs if not r.ok]
    if env.executor.domain == "math" and failed:
        report.skipped = f"{ORIGINAL_FAILED}: {failed[0].error}"
        return report
    if env.executor.domain != "math" and len(failed) == len(seed_runs):
        report.skipped = f"{ORIGINAL_FAILED}: in every scene ({failed[0].error})"
        return report
    seed = replace(seed, output=seed_runs[0].ans if env.executor.domain == "math" else None)
    latest, latest_index = seed, None
    refined, refined_index = seed, None
    if 1 in stages:
        found = stage1(env, seed, report)
        if found is not None:
            report.accepted.append(found)
            refined, refined_index = found.item, len(report.accepted) - 1
            latest, latest_index = refined, refined_index
    if 2 in stages:
        found = stage2(env, refined, seed, report, refined_index)
        if found is None and refined_index is not None:
            # Ours: when no answer to the refined question passes, the seed's own question is
            # answered (the paper's stage 2 takes the refined one only). It is the same problem,
            # so the check is as strict; a small model may solve one wording and not the other.
            found = stage2(env, seed, seed, report, None)
        if found is not None:
            report.accepted.append(found)
            latest, latest_index = found.item, len(report.accepted) - 1
    if 3 in stages and iterations > 0:
        report.accepted.extend(stage3(env, latest, iterations, report, latest_index,
                                      first_index=len(report.accepted)))
    report.llm_calls = env.llm_calls - calls_before
    return report


# --- stage 3's program modification ------------------------------------------------------

_OPERAND_NAMES = {"+": "extra", "-": "removed", "*": "multiplier", "/": "groups"}


def modify_program(program: str, output: Any, rng: random.Random, *,
                   step: int = 1) -> tuple[str, float, dict[str, Any]] | None:
    """Extend ``program`` by one ``+ - * /`` step on a sampled operand; returns the new program,
    its output (computed here, not guessed) and ``{"op", "operand", "name"}``, or None when the
    output is not a finite number.

    >>> p, out, op = modify_program("ans = 6 * 7", 42, random.Random(1))
    >>> exec_ns = {}; exec(p, exec_ns); exec_ns["ans"] == out
    True
    """
    if isinstance(output, bool) or not isinstance(output, (int, float)) or not math.isfinite(output):
        return None
    try:
        tree = ast.parse(program)
    except SyntaxError:
        return None
    used = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    integral = float(output).is_integer()
    whole = int(round(output)) if integral else None
    choices: list[tuple[str, int]] = []
    choices.append(("+", rng.randint(2, 20)))
    if integral and whole is not None and whole > 2:
        choices.append(("-", rng.randint(1, min(20, whole - 1))))
    choices.append(("*", rng.randint(2, 5)))
    if integral and whole:
        divisors = [d for d in range(2, 11) if whole % d == 0]
        if divisors:
            choices.append(("/", rng.choice(divisors)))
    op, operand = rng.choice(choices)

    def fresh(name: str) -> str:
        return name if name not in used else f"{name}_{step}"

    operand_name = fresh(_OPERAND_NAMES[op])
    lines = program.rstrip("\n").split("\n")
    last = tree.body[-1] if tree.body else None
    if (isinstance(last, ast.Assign) and len(last.targets) == 1
            and isinstance(last.targets[0], ast.Name) and last.targets[0].id == "ans"
            and last.lineno == last.end_lineno):
        subtotal = fresh("subtotal")
        expr = ast.get_source_segment(program, last.value)
        lines[last.lineno - 1] = f"{subtotal} = {expr}"
        lines += [f"{operand_name} = {operand}", f"ans = {subtotal} {op} {operand_name}"]
    else:
        lines += [f"{operand_name} = {operand}", f"ans = ans {op} {operand_name}"]
    value = float(output)
    expected = {"+": value + operand, "-": value - operand, "*": value * operand,
                "/": value / operand}[op]
    return "\n".join(lines), expected, {"op": op, "operand": operand, "name": operand_name}


def _same_number(a: Any, b: float) -> bool:
    try:
        return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-9)
    except (TypeError, ValueError):
        return False


def _fmt(n: float) -> str:
    return str(int(n)) if float(n).is_integer() else str(n)
