"""Bayesian optimisation of a pool's selection parameters (paper section 4: TPE over the metric
weights, scored by PoT accuracy on 200 GSM8K train questions).

Each trial proposes weights w, epsilon and delta; every dev question is answered with the
few-shot prompt that Scheme 1 selects under those parameters, the program runs in the sandbox,
and the trial's value is the fraction answered right (PoT's comparison rule). The study lives in
an Optuna RDB storage, so a stopped run resumes where it left off; identical prompts across
trials cost nothing the second time because the LLM cache answers them.

    report = tune(service, "gsm8k-pot", load_dev_set(n=200), solve=solve, run=run,
                  trials=30, storage="sqlite:///exemplar-optuna.sqlite3")
    report.best_value, report.best_params["weights"]
    # (0.41, {'relevance': 0.83, 'concept': 0.12, 'complexity': 0.31, 'similarity': 0.55})

Why the study is not in our own tables' schema: Optuna's storage keeps its schema revision in
an `alembic_version` table, the same name our migrations use, so the two cannot share one schema.
`default_storage_url` puts it beside ours: a sibling SQLite file, or schema `optuna` of the same
PostgreSQL database.
"""

from __future__ import annotations

import json
import random
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.core import pot
from app.core.metrics import METRIC_NAMES

if TYPE_CHECKING:
    from app.services import Services

DEFAULT_DEV_SIZE = 200
SEARCH_SPACE = {
    "weight": (0.0, 1.0),
    "epsilon": (1e-4, 0.1),  # log scale
    "delta": (0.05, 0.8),
}
_GOLD = re.compile(r"####\s*([-+0-9.,]+)")


@dataclass(frozen=True)
class DevItem:
    question: str
    gold: Any
    passage: str | None = None


def parse_gsm8k_gold(answer: str) -> float | None:
    """The number after '####' in a GSM8K answer.

    >>> parse_gsm8k_gold("Natalia sold 48+24 = 72 clips.\\n#### 72")
    72.0
    >>> parse_gsm8k_gold("#### 1,000")
    1000.0
    """
    m = _GOLD.search(answer)
    if not m:
        return None
    try:
        return float(m.group(1).replace(",", "").rstrip("."))
    except ValueError:
        return None


def load_dev_set(path: str | Path | None = None, *, n: int = DEFAULT_DEV_SIZE, seed: int = 0) -> list[DevItem]:
    """Dev questions with gold answers: GSM8K JSONL (gold after ####), a JSON list of
    {question, answer: number} (PoT's gsm8K.json) or SVAMP's JSON; `n` drawn with `seed`
    (all of them when n >= the file's size). Default: GSM8K train from the shared data."""
    if path is None:
        from app.config import get_settings

        path = Path(get_settings().paths.data_dir) / "gsm8k" / "train.jsonl"
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    items: list[DevItem] = []
    stripped = text.lstrip()
    records = json.loads(text) if stripped.startswith("[") else [json.loads(l) for l in text.splitlines() if l.strip()]
    for rec in records:
        if "Body" in rec and "Question" in rec:  # SVAMP
            items.append(DevItem(rec["Question"], float(rec["Answer"]), rec["Body"]))
            continue
        gold = rec.get("answer")
        if isinstance(gold, str):
            gold = parse_gsm8k_gold(gold)
        if gold is None or "question" not in rec:
            continue
        items.append(DevItem(rec["question"], gold, rec.get("passage")))
    if not items:
        raise ValueError(f"{path}: no questions with gold answers found")
    if n < len(items):
        items = random.Random(seed).sample(items, n)
    return items


@dataclass
class TrialOutcome:
    accuracy: float
    correct: int
    total: int
    mean_examples: float
    llm_calls: int


@dataclass
class TuneReport:
    study: str
    best_value: float
    best_params: dict[str, Any]
    trials: int
    history: list[dict[str, Any]] = field(default_factory=list)
    holdout: dict[str, Any] | None = None
    saved: bool = False

    def as_dict(self) -> dict[str, Any]:
        return {"study": self.study, "best_value": self.best_value, "best_params": self.best_params,
                "trials": self.trials, "history": self.history, "holdout": self.holdout,
                "saved": self.saved}


def params_from_trial(trial) -> dict[str, Any]:
    """The search space: the four metric weights, epsilon (log scale) and delta."""
    lo, hi = SEARCH_SPACE["weight"]
    weights = {name: trial.suggest_float(f"w_{name}", lo, hi) for name in METRIC_NAMES}
    return {
        "weights": weights,
        "epsilon": trial.suggest_float("epsilon", *SEARCH_SPACE["epsilon"], log=True),
        "delta": trial.suggest_float("delta", *SEARCH_SPACE["delta"]),
    }


def overrides_from_optuna_params(p: dict[str, Any]) -> dict[str, Any]:
    return {
        "weights": {name: float(p[f"w_{name}"]) for name in METRIC_NAMES},
        "epsilon": float(p["epsilon"]),
        "delta": float(p["delta"]),
    }


def pot_accuracy(
    service,
    pool: str,
    dev: list[DevItem],
    overrides: dict[str, Any],
    *,
    solve: Callable[[str], str],
    run: Callable[[str], Any],
    use_abs: bool = False,
    on_item: Callable[[], None] | None = None,
) -> TrialOutcome:
    """PoT accuracy of `solve` (prompt -> program) on `dev`, with prompts Scheme 1 selects.

    `run(code)` returns the program's `ans` (or raises); failures count as wrong.
    """
    correct = 0
    examples = 0
    calls = 0
    for item in dev:
        result = service.select(pool, item.question, passage=item.passage, overrides=overrides,
                                strategy="scheme1")
        examples += len(result.examples)
        calls += result.llm_calls
        program = solve(result.prompt)
        try:
            ans = run(program)
        except Exception:  # noqa: BLE001 - a failing program is a wrong answer
            ans = None
        if pot.is_correct(ans, item.gold, use_abs=use_abs):
            correct += 1
        if on_item:
            on_item()
    total = len(dev)
    return TrialOutcome(correct / total if total else 0.0, correct, total,
                        examples / total if total else 0.0, calls)


def default_storage_url(database_url: str) -> str:
    """Where the study goes, next to the app's database (see the module docstring)."""
    if database_url.startswith("sqlite"):
        if ":memory:" in database_url or database_url.rstrip("/") in ("sqlite:", "sqlite://"):
            return "sqlite:///:memory:"
        base, _, query = database_url.partition("?")
        stem = re.sub(r"\.(db|sqlite3?|sqlite)$", "", base)
        return f"{stem}-optuna.sqlite3" + (f"?{query}" if query else "")
    return database_url


def make_storage(storage_url: str):
    """An Optuna RDBStorage; on PostgreSQL in schema `optuna` (created if missing)."""
    import optuna

    if storage_url.startswith("postgresql"):
        from sqlalchemy import create_engine, text

        engine = create_engine(storage_url)
        with engine.begin() as conn:
            conn.execute(text("CREATE SCHEMA IF NOT EXISTS optuna"))
        engine.dispose()
        return optuna.storages.RDBStorage(
            storage_url, engine_kwargs={"connect_args": {"options": "-csearch_path=optuna"}})
    return optuna.storages.RDBStorage(storage_url)


def tune(
    service,
    pool: str,
    dev: list[DevItem],
    *,
    solve: Callable[[str], str],
    run: Callable[[str], Any],
    trials: int,
    storage: Any,
    study_name: str | None = None,
    seed: int = 0,
    use_abs: bool = False,
    save: Callable[[dict[str, Any], float], None] | None = None,
    progress: bool = True,
    enqueue_current: dict[str, Any] | None = None,
    holdout: list[DevItem] | None = None,
) -> TuneReport:
    """Run (or resume) a TPE study of `trials` more trials; returns the best and the history.

    `enqueue_current` (the pool's current parameters) is tried first in a new study, so the
    study never ends worse than what the pool already had. `save(best_overrides, value)` is
    called at the end with the best parameters, but with `holdout` (train questions the study
    never saw) only when they beat `enqueue_current` there: the study's best is chosen on the
    dev questions, so its dev score flatters it.
    """
    import optuna
    from tqdm import tqdm

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    name = study_name or f"select-{pool}"
    study = optuna.create_study(study_name=name, storage=storage, direction="maximize",
                                sampler=optuna.samplers.TPESampler(seed=seed), load_if_exists=True)
    if enqueue_current and not study.trials:
        w = enqueue_current["weights"]
        study.enqueue_trial({**{f"w_{k}": float(w[k]) for k in METRIC_NAMES},
                             "epsilon": min(max(float(enqueue_current["epsilon"]), SEARCH_SPACE["epsilon"][0]),
                                            SEARCH_SPACE["epsilon"][1]),
                             "delta": min(max(float(enqueue_current["delta"]), SEARCH_SPACE["delta"][0]),
                                          SEARCH_SPACE["delta"][1])})
    bar = tqdm(total=trials * len(dev), desc=f"tune {pool}", unit="q", disable=not progress, dynamic_ncols=True)

    def objective(trial) -> float:
        overrides = params_from_trial(trial)
        out = pot_accuracy(service, pool, dev, overrides, solve=solve, run=run, use_abs=use_abs,
                           on_item=lambda: bar.update(1))
        trial.set_user_attr("correct", out.correct)
        trial.set_user_attr("total", out.total)
        trial.set_user_attr("mean_examples", round(out.mean_examples, 3))
        best = max(out.accuracy, study.best_value if _has_best(study) else 0.0)
        bar.set_postfix(trial=trial.number, acc=f"{out.accuracy:.3f}", best=f"{best:.3f}")
        return out.accuracy

    try:
        study.optimize(objective, n_trials=trials, gc_after_trial=False)
    finally:
        bar.close()
    history = [
        {"trial": t.number, "value": t.value, "state": t.state.name,
         **overrides_from_optuna_params(t.params), **t.user_attrs}
        for t in study.trials if t.params
    ]
    best = study.best_trial
    best_params = overrides_from_optuna_params(best.params)
    report = TuneReport(name, float(best.value), best_params, len(study.trials), history)
    if holdout and enqueue_current is not None:
        report.holdout = holdout_verdict(service, pool, holdout, best_params, enqueue_current,
                                         solve=solve, run=run, use_abs=use_abs)
        report.saved = report.holdout["best_wins"]
    else:
        report.saved = save is not None
    if save is not None and report.saved:
        save(best_params, float(best.value))
    return report


def holdout_verdict(service, pool: str, holdout: list[DevItem], best: dict[str, Any],
                    current: dict[str, Any], *, solve, run, use_abs: bool) -> dict[str, Any]:
    """PoT accuracy of the study's best and of the pool's current parameters on held-out train
    questions; the best wins only when strictly more accurate there."""
    a = pot_accuracy(service, pool, holdout, best, solve=solve, run=run, use_abs=use_abs)
    b = pot_accuracy(service, pool, holdout, current, solve=solve, run=run, use_abs=use_abs)
    return {"questions": len(holdout), "best_accuracy": round(a.accuracy, 4),
            "current_accuracy": round(b.accuracy, 4), "best_mean_examples": round(a.mean_examples, 3),
            "current_mean_examples": round(b.mean_examples, 3), "best_wins": a.accuracy > b.accuracy}


TEST_FILES = ("test.jsonl", "test_pot.json", "SVAMP.json")


def refuse_test_questions(path: str | Path | None) -> None:
    """Tuning must not see test questions: refuse the benchmarks' test files."""
    if path is not None and Path(path).name in TEST_FILES:
        from app.errors import InvalidInput

        raise InvalidInput(f"{path} holds test questions (the benchmarks score on them); tune "
                           "on train questions, e.g. GSM8K train.jsonl (the default)", field="dev")


def split_holdout(items: list[DevItem], holdout: int) -> tuple[list[DevItem], list[DevItem]]:
    """(dev, held-out): the last `holdout` items are held out (the sample is already shuffled).

    >>> split_holdout([DevItem(str(i), i) for i in range(5)], 2)[1]
    [DevItem(question='3', gold=3, passage=None), DevItem(question='4', gold=4, passage=None)]
    """
    if holdout <= 0:
        return items, []
    if holdout >= len(items):
        raise ValueError(f"holdout {holdout} leaves no dev questions of {len(items)}")
    return items[:-holdout], items[-holdout:]


def _has_best(study) -> bool:
    try:
        study.best_value
    except ValueError:
        return False
    return True


def save_best_on_pool(sessions, pool: str, *, study: str, dev_size: int) -> Callable[[dict[str, Any], float], None]:
    """A `save` callback: the best weights/epsilon/delta become the pool's selection_params."""
    from sqlalchemy import select, update

    from app.store.models import Pool

    def save(best: dict[str, Any], value: float) -> None:
        with sessions() as session:
            current = session.scalar(select(Pool.selection_params).where(Pool.name == pool)) or {}
            params = {**current, **best,
                      "tuned": {"study": study, "pot_accuracy": round(value, 4), "dev_size": dev_size}}
            session.execute(update(Pool).where(Pool.name == pool).values(selection_params=params))
            session.commit()

    return save


@dataclass(frozen=True)
class TuneOptions:
    """What `exemplar tune` was asked for."""

    pool: str
    dev: Path | None = None          # None: GSM8K train from the shared data
    n: int = 200
    trials: int = 30
    seed: int = 0
    study: str | None = None         # None: select-<pool>
    storage: str | None = None       # None: `default_storage_url`
    save: bool = True
    use_abs: bool = False
    holdout: int = 50


def run_tune(services: Services, options: TuneOptions, *, say: Callable[[str], None] = print) -> TuneReport:
    """`exemplar tune`: the pool's examples' concepts filled in, every dev question's features
    computed once, then `tune` with PoT programs from the process's LLM run in the math sandbox;
    the best parameters stored on the pool when they beat its current ones on the held-out
    questions (unless `options.save` is off)."""
    from tqdm import tqdm

    from app.llm import prompts
    from app.selection.concepts import fill_example_concepts
    from app.selection.llm_features import LlmFeatureSource
    from app.selection.selector import FORMAT_TEMPLATES, SelectionService, params_from_settings, resolve_params
    from app.store.db import redact_url

    o = options
    settings, sessions, embedder = services.settings, services.sessions, services.embedder
    refuse_test_questions(o.dev)
    dev_set, held_out = split_holdout(
        load_dev_set(str(o.dev) if o.dev else None, n=o.n + o.holdout, seed=o.seed), o.holdout)
    storage_url = o.storage or default_storage_url(settings.database.url)
    study_name = o.study or f"select-{o.pool}"
    llm = services.llm.get()
    features = LlmFeatureSource(llm, tag=f"tune:{study_name}")
    service = SelectionService(sessions, embedder, features, defaults=params_from_settings(settings))
    with sessions() as session:
        info = service.pool_info(session, o.pool)
        filled = fill_example_concepts(session, info.id, features, embedder)
        session.commit()
    if filled:
        say(f"concepts computed for {filled} examples of {o.pool}")
    template = prompts.load(FORMAT_TEMPLATES.get(info.prompt_format, info.prompt_format))
    current = resolve_params(service.defaults, info.selection_params, None)

    def solve(prompt: str) -> str:
        return llm.complete(prompt, role="code_generation", stop=template.stop,
                            max_tokens=template.max_tokens, repeat_penalty=template.repeat_penalty,
                            tag=f"tune:{study_name}").text

    def run(code: str) -> Any:
        result = services.math_sandbox.run(code)
        return None if result.error else result.ans

    for item in tqdm(dev_set, desc="question features", unit="q"):
        service.select(o.pool, item.question, passage=item.passage, strategy="scheme1")
    say(f"study {study_name} in {redact_url(storage_url)}; {len(dev_set)} dev questions, "
        f"LLM {llm.model}")
    return tune(
        service, o.pool, dev_set, solve=solve, run=run, trials=o.trials,
        storage=make_storage(storage_url), study_name=study_name, seed=o.seed, use_abs=o.use_abs,
        save=save_best_on_pool(sessions, o.pool, study=study_name, dev_size=len(dev_set))
        if o.save else None,
        enqueue_current={"weights": dict(zip(("relevance", "concept", "complexity", "similarity"),
                                             current.weights)),
                         "epsilon": current.epsilon, "delta": current.delta},
        holdout=held_out,
    )
