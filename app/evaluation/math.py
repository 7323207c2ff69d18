"""Table 1 of the paper as a benchmark: PoT accuracy on GSM8K / SVAMP per selection strategy.

PoT's protocol (`app.core.pot`): greedy decoding, stop at a blank line, 256 tokens, the
program run with a 5 s limit, PoT's answer comparison (abs for SVAMP).
Every strategy answers every question in one run, side by side; each (strategy, question)
result is appended to a JSONL file as soon as it is known, so an interrupted run resumes where
it stopped (and the LLM cache answers any call that was made before the interruption).

    exemplar bench math --dataset svamp --limit 100 --strategy fixed,all,top_k,mmr,scheme1

The question -> answer path is one `Solver` call (the /v1/solve service); this module only
feeds it questions, scores its answers and sums what it reports.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

from app.core import pot
from app.core.stats import bootstrap_interval, mean, wilson_interval
from app.evaluation.data import MathQuestion

STRATEGIES = ("fixed", "all", "top_k", "mmr", "scheme1")
ORDERS = ("question", "strategy")
# Ablations of Scheme 1 (what each LLM-derived metric adds, and what it costs): a variant is a
# strategy and the selection knobs it overrides; a weight of 0 means the feature is not computed.
VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "scheme1-nollm": ("scheme1", {"weights": {"concept": 0.0, "similarity": 0.0}}),
    "scheme1-noconcept": ("scheme1", {"weights": {"concept": 0.0}}),
    "scheme1-nosimilarity": ("scheme1", {"weights": {"similarity": 0.0}}),
}


def strategy_spec(name: str) -> tuple[str, dict[str, Any]]:
    """(selection strategy, select overrides) for a bench strategy name."""
    if name in VARIANTS:
        return VARIANTS[name]
    return name, {}


@dataclass
class QuestionResult:
    """One strategy on one question: the verdict and what it cost."""

    strategy: str
    index: int
    correct: bool
    crashed: bool               # the program raised, timed out or set no `ans`
    answer: Any
    gold: float
    examples: int
    prompt_tokens: int          # the generation prompt, as the server counted it
    completion_tokens: int
    feature_calls: int          # LLM calls for selection features (0 when cached or unused)
    feature_seconds: float
    generation_seconds: float
    execution_seconds: float = 0.0
    cached_calls: int = 0       # LLM calls answered by the LLM cache
    error: str | None = None
    code: str | None = None
    example_ids: list[int] = field(default_factory=list)
    finish_reason: str | None = None  # the generation's: stop, length, cut (a loop, cut short)
    strategy_used: str | None = None  # auto: the strategy the pool's calibration chose
    total_tokens: int = 0       # every call's prompt + completion tokens (features, retries, samples)
    tries: int = 1              # programs generated (retries and samples included)
    failed: bool | None = None  # the reported answer's program did not run to an answer

    @property
    def llm_seconds(self) -> float:
        return self.feature_seconds + self.generation_seconds


class Solver(Protocol):
    """Answers one question with one strategy; fills everything but `correct`."""

    def __call__(self, question: MathQuestion, strategy: str) -> QuestionResult: ...


def score(result: QuestionResult, *, use_abs: bool) -> QuestionResult:
    """PoT's verdict on the reported answer (SVAMP: abs): the first program's in PoT's
    protocol, the last try's with retries, the vote's winner with samples."""
    failed = result.crashed if result.failed is None else result.failed
    result.correct = not failed and pot.is_correct(result.answer, result.gold, use_abs=use_abs)
    return result


class ResultLog:
    """Per-question results as JSONL, appended and flushed one line at a time.

    A line that an interrupted run left half-written is ignored on load.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)

    def load(self) -> dict[tuple[str, int], QuestionResult]:
        done: dict[tuple[str, int], QuestionResult] = {}
        if not self.path.exists():
            return done
        names = set(QuestionResult.__dataclass_fields__)
        for line in self.path.read_text(encoding="utf-8").splitlines():
            try:
                raw = json.loads(line)
            except ValueError:
                continue
            r = QuestionResult(**{k: v for k, v in raw.items() if k in names})
            done[(r.strategy, r.index)] = r
        return done

    def append(self, result: QuestionResult) -> None:
        with self.path.open("a", encoding="utf-8") as fh:
            fh.write(json.dumps(asdict(result), default=str, ensure_ascii=False) + "\n")
            fh.flush()


def run_math_bench(
    questions: Sequence[MathQuestion],
    strategies: Sequence[str],
    solve: Solver,
    *,
    log: ResultLog,
    use_abs: bool,
    progress: Callable[[int, int], None] | None = None,
    on_result: Callable[[QuestionResult], None] | None = None,
    order: str = "question",
) -> dict[str, list[QuestionResult]]:
    """Every strategy on every question; results already in `log` are reused, not recomputed.

    order "question": each question by every strategy in turn (a partial run covers all
    strategies evenly); "strategy": each strategy through every question in turn, so with a
    server's prefix cache a strategy whose prompt opens the same way each time (fixed, all)
    pays for that opening once, as in a deployment that sends one prompt.
    """
    if order not in ORDERS:
        raise ValueError(f"order is one of {ORDERS}")
    done = log.load()
    by_strategy: dict[str, list[QuestionResult]] = {s: [None] * len(questions) for s in strategies}
    total = len(questions) * len(strategies)
    count = 0
    pairs = ([(i, s) for i in range(len(questions)) for s in strategies] if order == "question"
             else [(i, s) for s in strategies for i in range(len(questions))])
    for i, s in pairs:
        q = questions[i]
        result = done.get((s, q.index))
        if result is None:
            result = score(solve(q, s), use_abs=use_abs)
            log.append(result)
            if on_result:
                on_result(result)
        by_strategy[s][i] = result
        count += 1
        if progress:
            progress(count, total)
    return by_strategy


def summarise(results: Iterable[QuestionResult]) -> dict[str, Any]:
    """One strategy's row: accuracy with its Wilson 95 % interval, means with bootstrap
    intervals, crash rate, LLM seconds per question by step."""
    rows = list(results)
    n = len(rows)
    correct = sum(r.correct for r in rows)
    lo, hi = wilson_interval(correct, n)

    def stat(values: list[float]) -> dict[str, float]:
        a, b = bootstrap_interval(values)
        return {"mean": round(mean(values), 4), "ci95": [round(a, 4), round(b, 4)]}

    return {
        "questions": n,
        "correct": correct,
        "accuracy": round(correct / n, 4) if n else 0.0,
        "accuracy_ci95": [round(lo, 4), round(hi, 4)],
        "crash_rate": round(sum(r.crashed for r in rows) / n, 4) if n else 0.0,
        "examples": stat([r.examples for r in rows]),
        "prompt_tokens": stat([r.prompt_tokens for r in rows]),
        "completion_tokens": stat([r.completion_tokens for r in rows]),
        "feature_calls_per_question": round(mean([r.feature_calls for r in rows]), 3),
        "llm_seconds": {
            "features": round(mean([r.feature_seconds for r in rows]), 3),
            "generation": round(mean([r.generation_seconds for r in rows]), 3),
            "total": round(mean([r.llm_seconds for r in rows]), 3),
        },
        "execution_seconds": round(mean([r.execution_seconds for r in rows]), 4),
        "tokens_per_question": round(mean([question_tokens(r) for r in rows]), 1),
        "tries_per_question": round(mean([r.tries for r in rows]), 2),
        "failure_rate": round(sum(bool(r.crashed if r.failed is None else r.failed)
                                  for r in rows) / n, 4) if n else 0.0,
        "cached_calls": sum(r.cached_calls for r in rows),
        "by_examples": by_examples(rows),
    }


def by_examples(rows: list[QuestionResult]) -> dict[str, dict[str, float]]:
    """Per number of examples in the prompt: questions, accuracy, prompt and completion tokens,
    generation seconds (where a strategy's cost goes: a small model given fewer examples can
    write longer programs).

    >>> r = QuestionResult("scheme1", 0, True, False, 1.0, 1.0, 2, 300, 120, 0, 0.0, 6.0, 0.0, 0)
    >>> by_examples([r])["2"]["completion_tokens"]
    120.0
    """
    groups: dict[int, list[QuestionResult]] = {}
    for r in rows:
        groups.setdefault(r.examples, []).append(r)
    return {str(k): {"questions": len(g), "accuracy": round(sum(r.correct for r in g) / len(g), 4),
                     "prompt_tokens": round(mean([r.prompt_tokens for r in g]), 1),
                     "completion_tokens": round(mean([r.completion_tokens for r in g]), 1),
                     "generation_seconds": round(mean([r.generation_seconds for r in g]), 3)}
            for k, g in sorted(groups.items())}


def question_tokens(r: QuestionResult) -> int:
    """Every LLM token a question cost (features, each try and sample); older results that
    have no total count their first generation."""
    return r.total_tokens or (r.prompt_tokens + r.completion_tokens)


NOT_WORSE_ALPHA = 0.05
NOT_WORSE_MARGIN_POINTS = 2.0


def paired_against(results: dict[str, list[QuestionResult]], baseline: str = "fixed"
                   ) -> dict[str, dict[str, Any]]:
    """Each strategy against `baseline` on the questions both answered: the accuracy difference
    in points with its paired bootstrap 95 % interval, the exact McNemar p-values (two-sided,
    and one-sided for "worse"), the cost ratios and the verdict (better / not worse / worse)."""
    from app.core.stats import mcnemar_worse, paired_comparison

    if baseline not in results:
        return {}
    base = {r.index: r for r in results[baseline] if r is not None}
    out: dict[str, dict[str, Any]] = {}
    for name, rows in results.items():
        if name == baseline:
            continue
        pairs = [(r, base[r.index]) for r in rows if r is not None and r.index in base]
        if not pairs:
            continue
        a = [bool(r.correct) for r, _ in pairs]
        b = [bool(f.correct) for _, f in pairs]
        comp = paired_comparison(a, b)
        comp["mcnemar_p_worse"] = round(mcnemar_worse(a, b), 4)
        tok_a, tok_b = mean([question_tokens(r) for r, _ in pairs]), mean([question_tokens(f) for _, f in pairs])
        sec_a, sec_b = mean([r.llm_seconds for r, _ in pairs]), mean([f.llm_seconds for _, f in pairs])
        comp["tokens_ratio"] = round(tok_a / tok_b, 4) if tok_b else None
        comp["llm_seconds_ratio"] = round(sec_a / sec_b, 4) if sec_b else None
        comp["verdict"] = verdict(comp)
        out[name] = comp
    return out


def verdict(comp: dict[str, Any]) -> str:
    """better: McNemar p < 0.05 and ahead; worse: the one-sided test finds it worse or it loses
    more than 2 points; else not worse (the calibration's rule).

    >>> verdict({"difference_points": -6.0, "mcnemar_p": 0.11, "mcnemar_p_worse": 0.06})
    'worse'
    >>> verdict({"difference_points": 1.0, "mcnemar_p": 1.0, "mcnemar_p_worse": 0.8})
    'not worse'
    """
    if comp["difference_points"] > 0 and comp["mcnemar_p"] < NOT_WORSE_ALPHA:
        return "better"
    if comp["mcnemar_p_worse"] < NOT_WORSE_ALPHA or comp["difference_points"] < -NOT_WORSE_MARGIN_POINTS:
        return "worse"
    return "not worse"


def conclusion(summary: dict[str, dict[str, Any]], paired: dict[str, dict[str, Any]], *,
               baseline: str, pool: str, model: str, unit: str = "questions") -> str:
    """The report's first line: which strategy to use for this pool and model, and why, with
    the paired figure. A strategy significantly better than the baseline wins (the most
    accurate of those); else the cheapest one not worse; else the baseline. When the baseline
    has too few right answers for the paired test to detect a loss (`stats.detectable`),
    "not worse" means nothing, and the baseline is kept."""
    from app.core.stats import detectable

    def figure(name: str) -> str:
        c = paired[name]
        lo, hi = c["ci95_points"]
        return (f"{name} against {baseline}: {c['difference_points']:+.1f} points (paired 95 % CI "
                f"{lo:+.1f} to {hi:+.1f}, McNemar p {c['mcnemar_p']:.2f}, {c['questions']} "
                f"{unit}), {c['tokens_ratio']:.2f}x its tokens" if c.get("tokens_ratio") is not None
                else f"{name} against {baseline}: {c['difference_points']:+.1f} points")

    base = summary.get(baseline, {})
    right = base.get("correct")
    better = [n for n, c in paired.items() if c["verdict"] == "better"]
    if not better and right is not None and not detectable(int(right), NOT_WORSE_ALPHA):
        others = "; ".join(figure(n) for n in paired) or "nothing to compare"
        return (f"**Use `{baseline}`** for pool `{pool}` with {model}: it gets only {right} of "
                f"{base.get('questions', '?')} {unit} right, too few for a paired test to show that "
                f"anything cheaper is not worse, and nothing is better ({others}).")
    if better:
        best = max(better, key=lambda n: (summary[n]["accuracy"], -summary[n]["tokens_per_question"]))
        return (f"**Use `{best}`** for pool `{pool}` with {model}: it answers more questions right "
                f"than {baseline} beyond the paired test's noise ({figure(best)}).")
    cheaper = [n for n, c in paired.items() if c["verdict"] == "not worse"
               and (c.get("tokens_ratio") or 1.0) < 1.0]
    if cheaper:
        pick = min(cheaper, key=lambda n: paired[n]["tokens_ratio"])
        return (f"**Use `{pick}`** for pool `{pool}` with {model}: no strategy beats {baseline}, "
                f"and `{pick}` is the cheapest that is not worse ({figure(pick)}).")
    others = "; ".join(figure(n) for n in paired) or "nothing to compare"
    return (f"**Use `{baseline}`** for pool `{pool}` with {model}: no strategy answers more "
            f"questions right beyond the paired test's noise, and none cheaper is not worse "
            f"({others}).")


def compare(summary: dict[str, dict[str, Any]], a: str, b: str) -> dict[str, float | None]:
    """Ratios of strategy a to strategy b: examples, prompt tokens, LLM seconds per question."""
    if a not in summary or b not in summary:
        return {}

    def r(x: float, y: float) -> float | None:
        return round(x / y, 4) if y else None

    sa, sb = summary[a], summary[b]
    return {
        "examples": r(sa["examples"]["mean"], sb["examples"]["mean"]),
        "prompt_tokens": r(sa["prompt_tokens"]["mean"], sb["prompt_tokens"]["mean"]),
        "llm_seconds": r(sa["llm_seconds"]["total"], sb["llm_seconds"]["total"]),
        "accuracy_difference": round(sa["accuracy"] - sb["accuracy"], 4),
    }


def elapsed_since(start: float) -> float:
    return round(time.monotonic() - start, 1)
