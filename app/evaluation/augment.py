"""Table 2 of the paper: does pairing a seed example with its augmentations help two-shot PoT?

Protocol (paper section 4.2): each of the 7 PoT SVAMP examples is a seed. It is augmented by
stage 1, stage 2 and stage 3 with T = 1..5 iterations (one stage-3 chain; its t-th iteration is
the "T = t" row). The LLM then answers SVAMP questions with a two-shot PoT prompt: the seed
followed by the seed itself (baseline) or by one of its augmentations; the program it writes is
run and compared with the gold answer (PoT's rule, ``abs`` for SVAMP). A cell is N/A when that
augmentation failed consistency checking.

    exemplar bench augment --dataset svamp --limit 50

Runs in memory (nothing is stored); the LLM calls are cached, so a rerun is cheap.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from app.core import pot
from app.core.augmentation import DEFAULT_TEMPLATES, AugmentEnv, Item, SeedReport, augment_seed

if TYPE_CHECKING:
    from app.protocols import LanguageModel
    from app.services import Services

ROWS = ["baseline", "stage1", "stage2"] + [f"stage3_t{t}" for t in range(1, 6)]
ROW_LABELS = {
    "baseline": "Given example + Given example (baseline)",
    "stage1": "Given example + Stage 1 augmentation",
    "stage2": "Given example + Stage 2 augmentation",
    **{f"stage3_t{t}": f"Given example + Stage 3 augmentation with {t} iteration"
       + ("s" if t > 1 else "") for t in range(1, 6)},
}


@dataclass
class Question:
    passage: str
    question: str
    answer: float


@dataclass
class BenchResult:
    seeds: list[str]
    questions: int
    accuracy: dict[str, dict[str, float | None]]      # row -> seed id -> accuracy or None
    reports: dict[str, SeedReport]
    augmentation_llm_calls: int
    solve_llm_calls: int
    seconds: float
    examples: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)

    @property
    def accepted(self) -> int:
        return sum(len(r.accepted) for r in self.reports.values())

    @property
    def attempts(self) -> int:
        return sum(r.attempts for r in self.reports.values())


def load_svamp(data_dir: Path, limit: int | None = None) -> tuple[list[tuple[str, Item]], str, list[Question]]:
    """The PoT SVAMP seeds (id, item), the PoT header line, and the SVAMP questions."""
    from app.evaluation.data import data_file

    seeds = []
    for line in data_file(data_dir, "pot/svamp_prompts.jsonl").read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            seeds.append((r["id"], Item(r["question"], r["answer"], r.get("passage"))))
    header = data_file(data_dir, "pot/svamp_header.txt").read_text().strip()
    rows = json.loads(data_file(data_dir, "svamp/SVAMP.json").read_text())
    questions = [Question(r["Body"].strip(), r["Question"].strip(), float(r["Answer"]))
                 for r in rows]
    return seeds, header, questions[:limit] if limit else questions


def augmented_by_row(report: SeedReport) -> dict[str, Item]:
    out: dict[str, Item] = {}
    for c in report.accepted:
        key = f"stage{c.stage}" if c.stage < 3 else f"stage3_t{c.iteration}"
        out.setdefault(key, c.item)
    return out


def _shot(item: Item) -> dict[str, str]:
    return {"context": item.passage or "", "question": item.question, "answer": item.answer}


def two_shot_accuracy(pair: Sequence[Item], questions: Sequence[Question], *, llm: LanguageModel,
                      pool: Any, header: str, tag: str | None = None) -> float:
    """PoT on SVAMP with two examples, by PoT's protocol (`app.core.pot`): greedy, 256 tokens,
    stop at a blank line, 5 s per run."""
    correct = 0
    for q in questions:
        done = llm.run("code_pot_passage", [_shot(i) for i in pair],
                       {"context": q.passage, "question": q.question}, header=header,
                       temperature=0.0, tag=tag)
        result = pool.run(done.text, timeout_s=pot.TIMEOUT_S)
        if result.error is None and pot.is_correct(result.ans, q.answer, use_abs=True):
            correct += 1
    return correct / len(questions) if questions else 0.0


def run_augment_bench(
    *, data_dir: Path, llm: LanguageModel, generator: Any, executor: Any, pool: Any, embed: Any,
    threshold: float, seed: int, limit: int | None = None, iterations: int = 5,
    retries: int = 2, log: Callable[[str], None] = print, templates: dict | None = None,
    demos: dict | None = None,
) -> BenchResult:
    started = time.monotonic()
    seeds, header, questions = load_svamp(data_dir, limit)
    references = [item for _, item in seeds]
    reports: dict[str, SeedReport] = {}
    aug_calls = 0
    for seed_id, item in seeds:
        env = AugmentEnv(generator=generator, executor=executor, embed=embed,
                         references=references, retries=retries, threshold=threshold, seed=seed,
                         templates=templates or dict(DEFAULT_TEMPLATES), demos=demos or {})
        report = augment_seed(env, item, stages=(1, 2, 3), iterations=iterations)
        reports[seed_id] = report
        aug_calls += report.llm_calls
        rows = sorted(augmented_by_row(report))
        log(f"augmented {seed_id}: {len(report.accepted)} accepted of {report.attempts} tries, "
            f"{report.llm_calls} LLM calls ({', '.join(rows) or 'none'})"
            + (f"; skipped: {report.skipped}" if report.skipped else ""))
    accuracy: dict[str, dict[str, float | None]] = {row: {} for row in ROWS}
    examples: dict[str, dict[str, dict[str, Any]]] = {}
    solve_calls = 0
    for seed_id, item in seeds:
        available = {"baseline": item, **augmented_by_row(reports[seed_id])}
        examples[seed_id] = {row: {"passage": it.passage, "question": it.question,
                                   "answer": it.answer} for row, it in available.items()}
        for row in ROWS:
            other = available.get(row)
            if other is None:
                accuracy[row][seed_id] = None
                continue
            accuracy[row][seed_id] = two_shot_accuracy([item, other], questions, llm=llm,
                                                       pool=pool, header=header)
            solve_calls += len(questions)
            log(f"  {seed_id} {row}: {accuracy[row][seed_id]:.2%}")
    return BenchResult([s for s, _ in seeds], len(questions), accuracy, reports, aug_calls,
                       solve_calls, time.monotonic() - started, examples)


def format_table(result: BenchResult) -> str:
    """Table 2 as Markdown, then yield and cost."""
    names = [f"Example S{i + 1}" for i in range(len(result.seeds))]
    lines = [f"Table 2 (SVAMP, {result.questions} questions, two-shot PoT accuracy)", "",
             "| | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for row in ROWS:
        cells = []
        for seed_id in result.seeds:
            value = result.accuracy[row].get(seed_id)
            cells.append("N/A*" if value is None else f"{value:.2%}")
        lines.append(f"| {ROW_LABELS[row]} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("*The augmented example is not available because the augmentation failed "
                 "consistency checking")
    lines.append("")
    by_stage = {1: [0, 0], 2: [0, 0], 3: [0, 0]}
    for report in result.reports.values():
        for c in report.accepted:
            by_stage[c.stage][0] += 1
        for r in report.rejected:
            by_stage[r.stage][1] += 1
    accepted, attempts = result.accepted, result.attempts
    lines.append(f"yield: {accepted}/{attempts} accepted/attempted"
                 + (f" = {accepted / attempts:.1%}" if attempts else ""))
    for stage, (acc, rej) in by_stage.items():
        lines.append(f"  stage {stage}: {acc} accepted, {rej} rejected tries")
    reasons: dict[str, int] = {}
    for report in result.reports.values():
        for r in report.rejected:
            reasons[r.reason] = reasons.get(r.reason, 0) + 1
    if reasons:
        lines.append("  rejections: " + ", ".join(f"{k} {v}" for k, v in
                                                 sorted(reasons.items(), key=lambda kv: -kv[1])))
    per = (f"{result.augmentation_llm_calls / accepted:.1f}" if accepted else "n/a")
    lines.append(f"LLM calls per accepted example: {per} "
                 f"({result.augmentation_llm_calls} augmentation calls); "
                 f"{result.solve_llm_calls} solving calls; {result.seconds:.0f} s")
    return "\n".join(lines)


def augment_result_json(result: BenchResult, meta: dict[str, Any]) -> dict[str, Any]:
    from app.core.stats import wilson_interval

    intervals = {row: {seed: (None if acc is None else
                              [round(x, 4) for x in wilson_interval(round(acc * result.questions),
                                                                   result.questions)])
                       for seed, acc in cells.items()} for row, cells in result.accuracy.items()}
    return {"bench": "augment", "questions": result.questions, "accuracy": result.accuracy,
            "accuracy_ci95": intervals, "accepted": result.accepted, "attempts": result.attempts,
            "augmentation_llm_calls": result.augmentation_llm_calls,
            "solve_llm_calls": result.solve_llm_calls, "seconds": round(result.seconds, 1),
            "examples": result.examples, "meta": meta}


def write_augment_report(path: Path, result: BenchResult, meta: dict[str, Any], table: str) -> None:
    """reports/augment/<llm>/<date>/: result.json, report.md (Table 2) and a plot per row."""
    from app.evaluation.report import plot_grouped_bars, settings_table, write_result

    data = augment_result_json(result, meta)
    write_result(path, data)
    groups = [f"S{i + 1}" for i in range(len(result.seeds))]
    rows = [r for r in ROWS if any(v is not None for v in result.accuracy[r].values())]
    series = {r: [result.accuracy[r].get(s) for s in result.seeds] for r in rows}
    errors = {r: [tuple(data["accuracy_ci95"][r].get(s) or (0, 0)) for s in result.seeds]
              for r in rows}
    plot_grouped_bars(Path(path) / "accuracy_by_seed.png", groups, series,
                      ylabel="two-shot accuracy (95 % interval)",
                      title=f"Table 2, SVAMP, {meta['llm']['model']}", errors=errors)
    lines = [f"# bench augment: Table 2 ({meta['dataset']}, {result.questions} questions)", "",
             f"LLM **{meta['llm']['model']}** at `{meta['llm'].get('base_url')}`; commit "
             f"`{meta['commit']}`; {meta['date']}.", "", table, "",
             "Intervals (Wilson 95 %) per cell are in `result.json`; accepted examples under "
             "`examples`.", "", "![accuracy by seed and row](accuracy_by_seed.png)", "",
             "## Settings", ""] + settings_table(meta["settings"]) + [""]
    (Path(path) / "report.md").write_text("\n".join(lines), encoding="utf-8")


@dataclass(frozen=True)
class AugmentBenchOptions:
    """What `exemplar bench augment` was asked for."""

    dataset: str = "svamp"
    limit: int | None = None
    iterations: int = 5
    retries: int = 2
    data_dir: Path | None = None     # None: settings.paths.data_dir
    reports: Path | None = None      # None: the reports root (report.reports_root)
    out: Path | None = None


@dataclass
class AugmentBenchRun:
    """Table 2 (`result`, its Markdown `table`) and the report's directory."""

    result: BenchResult
    table: str
    path: Path


def run_bench_augment(services: Services, options: AugmentBenchOptions, *,
                      log: Callable[[str], None] = print) -> AugmentBenchRun:
    """Table 2: each SVAMP seed augmented (three stages), then two-shot PoT accuracy with the
    seed and each stage's augmentation; the report in reports/augment/<llm>/<date>-<tag>/."""
    import datetime as dt

    from app.augmentation.adapters import AUGMENT_TEMPLATES, SandboxExecutor, template_demos
    from app.augmentation.run import llm_generator
    from app.evaluation import report as reporting
    from app.services import migrate_database

    o = options
    settings = services.settings
    # The bench reads its seeds from the data set, not from pools; the database only keeps
    # the LLM cache and call accounting, so a fresh checkout's database is migrated.
    migrate_database(settings)
    llm = services.llm.get()
    started = time.monotonic()
    folder = o.data_dir or Path(settings.paths.data_dir)
    result = run_augment_bench(
        data_dir=folder, llm=llm, pool=services.math_sandbox,
        embed=services.embedder.encode,
        generator=llm_generator(llm, settings, "bench:augment"),
        executor=SandboxExecutor(services.math_sandbox), limit=o.limit, iterations=o.iterations,
        retries=o.retries, threshold=settings.augment.similarity_threshold,
        seed=settings.augment.seed, log=log,
        templates=AUGMENT_TEMPLATES, demos=template_demos(AUGMENT_TEMPLATES))
    meta = {"dataset": o.dataset, "llm": llm.describe(), "commit": reporting.git_commit(),
            "date": dt.datetime.now().isoformat(timespec="seconds"),
            "seconds": round(time.monotonic() - started, 1),
            "settings": {"dataset": o.dataset, "limit": o.limit, "iterations": o.iterations,
                         "retries": o.retries, "data_dir": str(folder),
                         "similarity_threshold": settings.augment.similarity_threshold,
                         "temperature_of_retries": settings.augment.temperature,
                         "seed": settings.augment.seed,
                         "decoding": f"greedy two-shot PoT, {pot.GENERATION}",
                         "database": reporting.redact(settings.database.url)}}
    path = o.out or reporting.report_dir(o.reports or reporting.reports_root(settings), "augment",
                                         llm.model, tag=f"{o.dataset}" + (f"-limit{o.limit}" if o.limit else ""))
    table = format_table(result)
    write_augment_report(path, result, meta, table)
    return AugmentBenchRun(result, table, path)


def figures(result: BenchResult) -> dict[str, Any]:
    """The bench's figures as `exemplar bench augment --output` writes them."""
    return {"questions": result.questions, "accuracy": result.accuracy,
            "accepted": result.accepted, "attempts": result.attempts,
            "augmentation_llm_calls": result.augmentation_llm_calls,
            "examples": result.examples}
