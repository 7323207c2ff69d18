"""The real implementations of the protocols `app.core.augmentation` runs over: the LLM layer
as a `TextGenerator`, the sandbox as an `Executor` (math programs; robot programs in seeded
tabletop scenes)."""

from __future__ import annotations

import ast
import re
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from app import telemetry
from app.core import pot
from app.core.augmentation import Item
from app.core.consistency import RunOutcome

if TYPE_CHECKING:
    from app.protocols import LanguageModel

# Templates with built-in demos of each step: a small model (the embedded Gemma 3 270M) follows
# a shown rewording far better than an instruction (see app/llm/prompts/augment_*.toml).
AUGMENT_TEMPLATES = {
    "rephrase": "augment_rephrase",
    "infer": "augment_answer_reworded",
    "generate": "answer_generator",
    "question": "augment_question_from_program",
    "question_extend": "augment_question_extend",
    "extend": "augment_answer_extend",
}


def template_demos(templates: Mapping[str, str]) -> dict[str, list[dict[str, Any]]]:
    """The built-in demos of each template that has some (`AugmentEnv.demos`): the stages show
    a step the demos most similar to its query rather than all of them."""
    from app.llm import prompts

    out = {}
    for name in dict.fromkeys(templates.values()):
        demos = prompts.load(name).demos
        if demos:
            out[name] = [dict(d) for d in demos]
    return out

ROBOT_SCENE_SEEDS = (0, 1)


class LLMGenerator:
    """`TextGenerator` over `app.llm.LLM`: the first try is greedy, retries sample at
    ``temperature`` with a seed derived from the try, and every call is cached (a rerun of the
    same augmentation costs no LLM call and gives the same examples). A template with built-in
    demos is shown its demos rather than the caller's examples, unless those examples are some
    of its demos (the stages pick the demos closest to the query)."""

    def __init__(self, llm: LanguageModel, *, temperature: float, seed: int, tag: str | None = None):
        self.llm = llm
        self.temperature = temperature
        self.seed = seed
        self.tag = tag
        self.calls = 0
        self.failures = 0

    def generate(self, template: str, examples: Sequence[Mapping[str, Any]],
                 query: Mapping[str, Any], *, attempt: int) -> str:
        from app.llm import prompts

        self.calls += 1
        demos = prompts.load(template).demos
        if demos and not (examples and all(dict(e) in demos for e in examples)):
            examples = []
        sampled = attempt > 0 and self.temperature > 0
        from app.llm.errors import LLMBadResponse, LLMTimeout

        try:
            done = self.llm.run(
                template, list(examples), dict(query), tag=self.tag, cache=True,
                temperature=self.temperature if sampled else 0.0,
                seed=self.seed * 1009 + attempt if sampled else None)
        except (LLMTimeout, LLMBadResponse):
            # One slow or garbled completion is one failed try (recorded as empty output), not
            # the end of the run; an LLM that is down (LLMUnavailable) still stops it.
            self.failures += 1
            return ""
        return done.text


class SandboxExecutor:
    """Math programs in the sandbox pool (profile MATH): one outcome with PoT's ``ans``."""

    domain = "math"

    def __init__(self, pool: Any, *, timeout_s: float = pot.TIMEOUT_S):
        self.pool = pool
        self.timeout_s = timeout_s

    def run(self, program: str, item: Item) -> list[RunOutcome]:
        with telemetry.span("sandbox.run", {"exemplar.sandbox.profile": "math",
                                            "exemplar.sandbox.timeout_s": self.timeout_s}) as span:
            result = self.pool.run(program, timeout_s=self.timeout_s)
            telemetry.set_attributes(span, {"exemplar.sandbox.error":
                                            result.error.type if result.error else None})
        if result.error is not None:
            return [RunOutcome(error=f"{result.error.type}: {result.error.message}"[:300])]
        if result.ans is None:
            return [RunOutcome(error="NoAnswer: the program did not set ans")]
        return [RunOutcome(ans=result.ans)]


_OBJECTS_LINE = re.compile(r"objects\s*=\s*(\[.*?\])", re.S)


def scene_objects(item: Item) -> list[str]:
    """The object names of a CaP example's ``objects = [...]`` line (passage or question)."""
    for text in (item.passage or "", item.question):
        match = _OBJECTS_LINE.search(text)
        if match:
            try:
                names = ast.literal_eval(match.group(1))
            except (ValueError, SyntaxError):
                continue
            return [str(n) for n in names]
    return []


class TabletopExecutor:
    """Robot programs in the tabletop sandbox (`app.tabletop.execution`), once per seeded
    scene of the example's objects; the outcome holds the final object positions. `child_llm`
    returns the LLM that answers child programs (called on a program's first child call)."""

    domain = "tabletop"

    def __init__(self, pool: Any, child_llm: Any, *, timeout_s: float, max_actions: int,
                 scene_seeds: Sequence[int] = ROBOT_SCENE_SEEDS, tag: str | None = None):
        self.pool = pool
        self.child_llm = child_llm
        self.timeout_s = timeout_s
        self.max_actions = max_actions
        self.scene_seeds = tuple(scene_seeds)
        self.tag = tag

    def run(self, program: str, item: Item) -> list[RunOutcome]:
        from app.tabletop.execution import host_calls, run_program

        objects = scene_objects(item)
        handler = host_calls(self.child_llm, tag=self.tag)
        outcomes = []
        for seed in self.scene_seeds:
            episode = run_program(self.pool, program, scene={"objects": objects, "seed": seed},
                                  timeout_s=self.timeout_s, max_actions=self.max_actions,
                                  host_handler=handler).result
            if episode.get("error"):
                err = episode["error"]
                outcomes.append(RunOutcome(error=f"{err.get('type')}: {err.get('message')}"[:300]))
                continue
            positions = {name: pose["position"] for name, pose in
                         (episode.get("final_poses") or {}).items()}
            outcomes.append(RunOutcome(final_positions=positions, success=episode.get("success")))
        return outcomes


class PythonExecutor:
    """Python-domain programs in their sandbox (app/domains/python_profile.py): one outcome
    whose ``ans`` is the whole value as canonical JSON (`CanonicalAnswer`), so the consistency
    check compares the whole list or dict. With answer_check "tests" the seed's tests (bound
    per seed by the service, `bind_seed`) run after the program, and a failing test fails the
    run. Its ``domain`` is "math" for `app.core.augmentation`: the check is on the program's
    output, as for PoT."""

    domain = "math"

    def __init__(self, pool: Any, *, answer_check: str = "ans", timeout_s: float = pot.TIMEOUT_S):
        self.pool = pool
        self.answer_check = answer_check
        self.timeout_s = timeout_s
        self.tests: str | None = None

    def bind_seed(self, tests: str | None) -> None:
        self.tests = tests

    def run(self, program: str, item: Item) -> list[RunOutcome]:
        from app.domains.checks import CanonicalAnswer, parse_reason, run_python

        if self.answer_check == "tests":
            verdict = run_python(self.pool, program, answer_check="tests", expected=None,
                                 tests=self.tests, timeout_s=self.timeout_s)
            if not verdict.ok:
                return [RunOutcome(error=verdict.reason)]
            ans = verdict.ans
        else:
            reason = parse_reason(program)
            if reason:
                return [RunOutcome(error=reason)]
            result = self.pool.run(program, timeout_s=self.timeout_s)
            if result.error is not None:
                return [RunOutcome(error=f"{result.error.type}: {result.error.message}"[:300])]
            ans = result.ans
        if ans is None:
            return [RunOutcome(error="NoAnswer: the program did not set ans")]
        return [RunOutcome(ans=CanonicalAnswer.of(ans))]
