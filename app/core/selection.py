"""Example selection strategies: the paper's Scheme 1 and the baselines it is measured against.

Every strategy is one callable with the same inputs and outputs,

    strategy(inputs: SelectionInput, params: SelectionParams) -> Selection

so a benchmark or the API picks one by name from `STRATEGIES` ("scheme1", "top_k", "mmr",
"fixed", "all"). "fixed" and "all" take every row they are given, in order: the service gives
"fixed" the pool's seed examples (PoT's / CaP's fixed prompt) and "all" the whole pool. Pure numpy and stdlib: no I/O, no embedder, no LLM; the service computes the metric
matrix (see `app.core.metrics.metric_matrix`) and passes it in.

>>> import numpy as np
>>> answers = np.eye(6, dtype=np.float32)          # six unrelated answers
>>> metrics = np.array([[0.9, 0.5, 0.2, 0.6], [0.8, 0.4, 0.4, 0.5], [0.7, 0.6, 0.1, 0.3],
...                     [0.3, 0.1, 0.9, 0.2], [0.2, 0.2, 0.5, 0.1], [0.1, 0.0, 0.0, 0.0]])
>>> sel = scheme1(SelectionInput(metrics=metrics, answer_vectors=answers), SelectionParams())
>>> sel.indices, sel.stop_reason
((0, 1, 2, 3, 4, 5), 'exhausted')

Scheme 1 as built here (section 3.2 of the paper), with the three places where the pseudocode
leaves a choice, and what was chosen:

1. Candidates C' are the top-K pool examples by relevance (K = `params.candidates`).
2. Each iteration moves the best remaining candidate by w . m into C (ties: the lower index,
   i.e. the earlier example in pool order, wins).
3. Redundancy: R is the list of pairwise cosine similarities between the answers in C, sorted
   descending; if R0 - R1 > delta, the pair behind R0 loses the member that is on average more
   similar to the rest of C (the paper's "most similar to the others"; ties: the lower-scored,
   then the later-chosen). R1 is floored at the mean pairwise answer similarity among the
   candidates (what an ordinary pair looks like in this pool), which is also R1 while C holds
   only two examples and there is no second pair. Pairwise rather than per-example averages:
   two near-duplicates have equal averages, so R0 - R1 over averages can never single one of
   them out. A pruned example does not return to C'.
4. The stop test |previous best score - best score| < epsilon runs *after* the redundancy step,
   and a pick that was itself pruned does not count as a step (the previous score stays). The
   pseudocode tests before pruning; in a pool with augmented near-duplicates, whose scores are
   nearly equal, that order stops right after admitting the duplicate. Also stops when C holds
   `max_examples`, when C' is empty, or when nothing left fits the token budget.

`exact_k` switches the epsilon stop off and keeps going until C holds exactly k examples (or C'
runs out). `token_budget` skips any candidate whose token cost no longer fits.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from typing import Literal

import numpy as np

from app.core.metrics import METRIC_NAMES, N_METRICS, Metric

# Relevance leads (the paper's semantic similarity); the LLM-derived metrics back it up, and
# complexity only nudges (Fu et al.). These are the untuned defaults; `exemplar tune` replaces
# them per pool.
DEFAULT_WEIGHTS: tuple[float, float, float, float] = (1.0, 0.5, 0.1, 0.5)

PromptOrder = Literal["best_last", "best_first", "pool"]
_TIE_DECIMALS = 6  # scores equal to 1e-6 are ties, so BLAS rounding cannot reorder duplicates


@dataclass(frozen=True)
class SelectionParams:
    """Knobs of every strategy; each has a default and can be overridden per pool and request.

    >>> SelectionParams().merged({"epsilon": 0.05, "delta": None}).epsilon
    0.05
    """

    weights: tuple[float, ...] = DEFAULT_WEIGHTS
    # calibrated on the PoT GSM8K pool with two augmented copies of each seed, 150 GSM8K test
    # questions, default weights, no LLM features: 4.2 examples on average, no near-duplicates
    epsilon: float = 0.005
    delta: float = 0.3
    candidates: int = 32
    max_examples: int = 8
    exact_k: int | None = None
    token_budget: int | None = None
    mmr_lambda: float = 0.5

    def __post_init__(self) -> None:
        if len(self.weights) != N_METRICS:
            raise ValueError(f"weights must have {N_METRICS} values {METRIC_NAMES}")
        if self.candidates < 1 or self.max_examples < 1:
            raise ValueError("candidates and max_examples must be >= 1")
        if self.exact_k is not None and self.exact_k < 1:
            raise ValueError("exact_k must be >= 1")
        if self.epsilon < 0 or self.delta < 0:
            raise ValueError("epsilon and delta must be >= 0")
        if self.token_budget is not None and self.token_budget < 0:
            raise ValueError("token_budget must be >= 0")

    def merged(self, overrides: dict | None) -> "SelectionParams":
        """A copy with every non-None override applied (unknown keys are ignored)."""
        if not overrides:
            return self
        known = {k: v for k, v in overrides.items() if v is not None and k in self.__dataclass_fields__}
        if "weights" in known:
            known["weights"] = _weights_tuple(known["weights"])
        return replace(self, **known)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["weights"] = dict(zip(METRIC_NAMES, self.weights))
        return d

    @property
    def size_limit(self) -> int:
        return self.exact_k if self.exact_k is not None else self.max_examples


def _weights_tuple(weights) -> tuple[float, ...]:
    if isinstance(weights, dict):
        unknown = set(weights) - set(METRIC_NAMES)
        if unknown:
            raise ValueError(f"unknown weight names {sorted(unknown)}; use {list(METRIC_NAMES)}")
        base = dict(zip(METRIC_NAMES, DEFAULT_WEIGHTS))
        base.update({k: float(v) for k, v in weights.items()})
        return tuple(base[name] for name in METRIC_NAMES)
    return tuple(float(w) for w in weights)


@dataclass(frozen=True)
class SelectionInput:
    """What a strategy sees: the pool (or a slice of it) as arrays, rows in pool order.

    metrics          (n, 4) float32, columns METRIC_NAMES
    answer_vectors   (n, d) L2-normalised answer embeddings (redundancy)
    question_vectors (n, d) L2-normalised question embeddings (MMR diversity); optional
    token_costs      (n,) prompt tokens each example adds when rendered; optional
    """

    metrics: np.ndarray
    answer_vectors: np.ndarray
    question_vectors: np.ndarray | None = None
    token_costs: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.metrics.shape[0])


@dataclass(frozen=True)
class Step:
    """One iteration of a strategy, for the trace the API returns."""

    iteration: int
    chosen: int | None
    score: float | None
    pruned: int | None = None
    redundancy: tuple[float, float] | None = None  # (R0, R1) when computed
    skipped_over_budget: tuple[int, ...] = ()
    stop: str | None = None


@dataclass(frozen=True)
class Selection:
    """The result of a strategy: chosen rows in selection order, with their w . m scores."""

    strategy: str
    indices: tuple[int, ...]
    scores: tuple[float, ...]
    candidates: tuple[int, ...]
    trace: tuple[Step, ...] = field(default=())
    stop_reason: str = "exhausted"
    keep_order: bool = False  # a fixed prompt: the rows go into the prompt as given

    def prompt_order(self, order: PromptOrder = "best_last") -> list[int]:
        """Chosen rows in the order they go into the prompt.

        "best_last" puts the highest-scoring example right before the test question (the
        nearest example in the context window is the one the model leans on most). A fixed
        prompt ("fixed", "all") keeps its own order. "pool" puts the chosen rows in pool order,
        so that two questions that share their first chosen examples share the prompt's opening
        (a server's prefix cache then reuses it).

        >>> s = Selection("scheme1", indices=(5, 1, 3), scores=(0.9, 0.5, 0.7), candidates=(5, 1, 3))
        >>> s.prompt_order(), s.prompt_order("best_first"), s.prompt_order("pool")
        ([1, 3, 5], [5, 3, 1], [1, 3, 5])
        """
        if self.keep_order:
            return list(self.indices)
        if order == "pool":
            return sorted(self.indices)
        ranked = sorted(zip(self.indices, self.scores), key=lambda p: (-_tie(p[1]), p[0]))
        rows = [i for i, _ in ranked]
        return rows[::-1] if order == "best_last" else rows


Strategy = Callable[[SelectionInput, SelectionParams], Selection]


def _tie(x: float) -> float:
    return round(float(x), _TIE_DECIMALS)


def weighted_scores(metrics: np.ndarray, weights) -> np.ndarray:
    """w . m for every row: (n, 4) @ (4,) -> (n,)."""
    return np.asarray(metrics, dtype=np.float32) @ np.asarray(weights, dtype=np.float32)


def rank_desc(values: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
    """Row indices sorted by value descending, ties by row index ascending (deterministic)."""
    vals = np.round(np.asarray(values, dtype=np.float64), _TIE_DECIMALS)
    if rows is None:
        rows = np.arange(len(vals))
    else:
        rows = np.asarray(rows)
        vals = vals[rows]
    order = np.lexsort((rows, -vals))
    return rows[order]


def top_k_rows(values: np.ndarray, k: int) -> np.ndarray:
    """The k rows with the highest value, best first, ties by lower row index.

    O(n) partition first, so a 100k pool is not fully sorted for a top-32.
    """
    n = len(values)
    if k >= n:
        return rank_desc(values)
    vals = np.round(np.asarray(values, dtype=np.float64), _TIE_DECIMALS)
    kth = np.partition(vals, n - k)[n - k]
    # every row strictly above the k-th value, plus the lowest-index rows equal to it
    above = np.flatnonzero(vals > kth)
    equal = np.flatnonzero(vals == kth)[: k - len(above)]
    return rank_desc(vals, np.concatenate([above, equal]))


def redundancy_check(
    chosen: list[int],
    scores: np.ndarray,
    answer_vectors: np.ndarray,
    delta: float,
    baseline: float,
) -> tuple[int | None, tuple[float, float] | None]:
    """The pruning step of Scheme 1 over the chosen rows (in selection order).

    Returns (row to prune or None, (R0, R1)). See the module docstring, point 3.
    """
    if len(chosen) < 2:
        return None, None
    vecs = answer_vectors[chosen]
    sims = vecs @ vecs.T
    n = len(chosen)
    iu, ju = np.triu_indices(n, k=1)
    pair_sims = np.round(sims[iu, ju].astype(np.float64), _TIE_DECIMALS)
    order = np.lexsort((np.arange(len(pair_sims)), -pair_sims))
    r0 = float(pair_sims[order[0]])
    # the next pair, but never below an ordinary pair of this pool: a closest pair that only
    # stands out against unusually dissimilar company is not redundant
    r1 = max(float(pair_sims[order[1]]), float(baseline)) if len(order) > 1 else float(baseline)
    if r0 - r1 <= delta:
        return None, (r0, r1)
    a, b = int(iu[order[0]]), int(ju[order[0]])  # positions in `chosen`, a < b (a chosen first)
    mean_sim = (sims.sum(axis=1) - np.diag(sims)) / (n - 1)

    def prune_key(pos: int) -> tuple:
        # more redundant first, then lower score, then later chosen
        return (-_tie(mean_sim[pos]), _tie(scores[chosen[pos]]), -pos)

    victim = min((a, b), key=prune_key)
    return chosen[victim], (r0, r1)


def _mean_pairwise(vectors: np.ndarray) -> float:
    n = len(vectors)
    if n < 2:
        return 0.0
    total = vectors.sum(axis=0)
    # sum over i != j of v_i . v_j = |sum v|^2 - sum |v_i|^2
    off = float(total @ total) - float(np.einsum("ij,ij->", vectors, vectors))
    return off / (n * (n - 1))


class _TokenBudget:
    """The prompt tokens left for examples; no limit without a budget or without token costs."""

    def __init__(self, inputs: SelectionInput, params: SelectionParams) -> None:
        self.costs = inputs.token_costs
        self.left = params.token_budget if self.costs is not None else None

    def fits(self, row: int) -> bool:
        return self.left is None or self.costs[row] <= self.left

    def take(self, row: int) -> bool:
        """Spend ``row``'s tokens if they fit; whether they did."""
        if not self.fits(row):
            return False
        if self.left is not None:
            self.left -= int(self.costs[row])
        return True

    def give_back(self, row: int) -> None:
        if self.left is not None:
            self.left += int(self.costs[row])


def scheme1(inputs: SelectionInput, params: SelectionParams) -> Selection:
    """The paper's Scheme 1: greedy by w . m over the top-K candidates, epsilon stop, delta pruning.

    >>> import numpy as np
    >>> m = np.array([[0.9, 0, 0, 0], [0.5, 0, 0, 0], [0.49, 0, 0, 0]], dtype=np.float32)
    >>> a = np.eye(3, dtype=np.float32)
    >>> scheme1(SelectionInput(m, a), SelectionParams(epsilon=0.05)).indices
    (0, 1, 2)
    """
    n = len(inputs)
    if n == 0:
        return Selection("scheme1", (), (), (), (), "exhausted")
    scores = weighted_scores(inputs.metrics, params.weights)
    candidates = top_k_rows(inputs.metrics[:, Metric.RELEVANCE], min(params.candidates, n))
    remaining = list(rank_desc(scores, candidates))  # best first; static scores, sort once
    baseline = _mean_pairwise(inputs.answer_vectors[candidates])
    budget = _TokenBudget(inputs, params)
    limit = params.size_limit

    chosen: list[int] = []
    trace: list[Step] = []
    prev_best: float | None = None
    stop = "exhausted"
    iteration = 0
    while remaining:
        iteration += 1
        skipped: list[int] = []
        pick = None
        while remaining:
            row = remaining.pop(0)
            if not budget.fits(row):
                skipped.append(int(row))
                continue
            pick = int(row)
            break
        if pick is None:
            stop = "budget"
            trace.append(Step(iteration, None, None, skipped_over_budget=tuple(skipped), stop=stop))
            break
        best = float(scores[pick])
        chosen.append(pick)
        budget.take(pick)

        pruned, r = redundancy_check(chosen, scores, inputs.answer_vectors, params.delta, baseline)
        if pruned is not None:
            chosen.remove(pruned)
            budget.give_back(pruned)

        step_stop = None
        if pruned != pick:
            if params.exact_k is None and prev_best is not None and abs(prev_best - best) < params.epsilon:
                step_stop = "epsilon"
            prev_best = best
        if step_stop is None and len(chosen) >= limit:
            step_stop = "exact_k" if params.exact_k is not None else "max_examples"
        if step_stop is None and not remaining:
            step_stop = "exhausted"
        trace.append(Step(iteration, pick, best, pruned, r, tuple(skipped), step_stop))
        if step_stop is not None:
            stop = step_stop
            break

    return Selection(
        strategy="scheme1",
        indices=tuple(chosen),
        scores=tuple(float(scores[i]) for i in chosen),
        candidates=tuple(int(c) for c in candidates),
        trace=tuple(trace),
        stop_reason=stop,
    )


def _fill_in_order(
    name: str, order: np.ndarray, scores: np.ndarray, inputs: SelectionInput, params: SelectionParams,
    limit: int | None, *, keep_order: bool = False,
) -> Selection:
    """Take rows in the given order until `limit`, skipping rows over the token budget."""
    budget = _TokenBudget(inputs, params)
    chosen: list[int] = []
    trace: list[Step] = []
    stop = "exhausted"
    for it, row in enumerate(order, start=1):
        row = int(row)
        if not budget.take(row):
            trace.append(Step(it, None, None, skipped_over_budget=(row,)))
            continue
        chosen.append(row)
        trace.append(Step(it, row, float(scores[row])))
        if limit is not None and len(chosen) >= limit:
            stop = "exact_k" if params.exact_k is not None else "max_examples"
            break
    return Selection(name, tuple(chosen), tuple(float(scores[i]) for i in chosen),
                     tuple(int(r) for r in order), tuple(trace), stop, keep_order)


def top_k(inputs: SelectionInput, params: SelectionParams) -> Selection:
    """The k most relevant examples (k = exact_k or max_examples): plain semantic similarity."""
    relevance = inputs.metrics[:, Metric.RELEVANCE]
    k = params.size_limit
    order = top_k_rows(relevance, min(len(inputs), max(k, 1) * 4)) if len(inputs) else np.zeros(0, int)
    return _fill_in_order("top_k", order, relevance, inputs, params, k)


def fixed(inputs: SelectionInput, params: SelectionParams) -> Selection:
    """Every row given, in order, in the prompt's order: the fixed prompt of PoT / CaP (the
    service passes the pool's seed examples). exact_k truncates it; the budget skips rows."""
    return _fill_in_order("fixed", np.arange(len(inputs)), weighted_scores(inputs.metrics, params.weights),
                          inputs, params, params.exact_k, keep_order=True)


def all_examples(inputs: SelectionInput, params: SelectionParams) -> Selection:
    """Every row given, in order (the service passes the whole pool: seeds and augmentations)."""
    return _fill_in_order("all", np.arange(len(inputs)), weighted_scores(inputs.metrics, params.weights),
                          inputs, params, params.exact_k, keep_order=True)


def mmr(inputs: SelectionInput, params: SelectionParams) -> Selection:
    """Maximal marginal relevance over the top-K by relevance (as LangChain's MMR selector).

    score = lambda * relevance - (1 - lambda) * max cosine to the already chosen examples'
    questions (answers when question vectors are absent).
    """
    n = len(inputs)
    relevance = inputs.metrics[:, Metric.RELEVANCE].astype(np.float32)
    candidates = top_k_rows(relevance, min(params.candidates, n)) if n else np.zeros(0, int)
    vectors = inputs.question_vectors if inputs.question_vectors is not None else inputs.answer_vectors
    k = params.size_limit
    lam = params.mmr_lambda
    cand_vecs = vectors[candidates]
    max_sim = np.full(len(candidates), -np.inf, dtype=np.float32)
    alive = np.ones(len(candidates), dtype=bool)
    budget = _TokenBudget(inputs, params)
    chosen: list[int] = []
    picked_scores: list[float] = []
    trace: list[Step] = []
    stop = "exhausted"
    it = 0
    while alive.any() and len(chosen) < k:
        it += 1
        penalty = np.where(np.isfinite(max_sim), max_sim, 0.0)
        mscore = lam * relevance[candidates] - (1 - lam) * penalty
        mscore = np.where(alive, np.round(mscore.astype(np.float64), _TIE_DECIMALS), -np.inf)
        pos = int(np.argmax(mscore))  # argmax returns the first maximum: lower rank wins ties
        alive[pos] = False
        row = int(candidates[pos])
        if not budget.take(row):
            trace.append(Step(it, None, None, skipped_over_budget=(row,)))
            continue
        chosen.append(row)
        picked_scores.append(float(mscore[pos]))
        max_sim = np.maximum(max_sim, cand_vecs @ vectors[row])
        trace.append(Step(it, row, float(mscore[pos])))
    if len(chosen) >= k:
        stop = "exact_k" if params.exact_k is not None else "max_examples"
    return Selection("mmr", tuple(chosen), tuple(picked_scores), tuple(int(c) for c in candidates),
                     tuple(trace), stop)


STRATEGIES: dict[str, Strategy] = {
    "scheme1": scheme1,
    "top_k": top_k,
    "mmr": mmr,
    "fixed": fixed,
    "all": all_examples,
}

# The strategies that read the LLM-derived metrics (concept, similarity); the others never need
# the question's concept list or rough answer, so selection makes no LLM call for them.
USES_LLM_FEATURES = frozenset({"scheme1"})


def get_strategy(name: str) -> Strategy:
    """Look a strategy up by name; raises KeyError naming the valid ones."""
    try:
        return STRATEGIES[name]
    except KeyError:
        raise KeyError(f"unknown strategy {name!r}; choose one of {sorted(STRATEGIES)}") from None
