"""Table 3 of the paper as a benchmark: CaP-style robot code per selection strategy, judged by
each task's success check in the simulator (../shared/TABLETOP.md).

A trial is (instruction template, scene seed): `app.tabletop.tasks.make_task` samples the scene
and attributes (seen or unseen, per split), the query is `objects = [...]` / `# instruction.`,
the LLM writes the program from the examples the strategy selects, the simulator runs it and
the task's check decides; a crash counts as a failure and is also reported apart. Every trial
of every strategy is one `solve` job, so the trials spread over however many workers run.

    exemplar bench tabletop --split ua-ui --trials 20 --strategy all,scheme1

Splits: ua-ui (unseen attributes, the 6 unseen instructions: the paper's Table 3), sa-si (seen
attributes, the 8 seen instructions), ua-si (unseen attributes on the seen instructions).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from app.core.stats import mean, wilson_interval
from app.jobs.states import JobState

SPLITS = {"ua-ui": ("unseen", "unseen"), "sa-si": ("seen", "seen"), "ua-si": ("seen", "unseen")}


def trial_specs(split: str, trials: int, instructions: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """The task specs of a split: every template of its instruction set (or the given ones of
    it) x `trials` seeds."""
    from app.tabletop.tasks import SEEN_TEMPLATES, UNSEEN_TEMPLATES

    if split not in SPLITS:
        raise ValueError(f"split must be one of {list(SPLITS)}")
    kind, attributes = SPLITS[split]
    templates = UNSEEN_TEMPLATES if kind == "unseen" else SEEN_TEMPLATES
    if instructions:
        wrong = [t for t in instructions if t not in templates]
        if wrong:
            raise ValueError(f"{wrong} are not instructions of split {split} ({list(templates)})")
        templates = tuple(t for t in templates if t in instructions)
    return [{"template": t, "seed": s, "split": attributes} for t in templates for s in range(trials)]


@dataclass
class TrialResult:
    strategy: str
    template: str
    seed: int
    job_id: str
    status: str
    success: bool
    crashed: bool
    examples: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    llm_calls: int = 0
    seconds: float = 0.0
    instruction: str | None = None
    error: str | None = None
    code: str | None = None
    example_ids: list[int] = field(default_factory=list)


def trial_from_job(strategy: str, spec: dict[str, Any], job: dict[str, Any]) -> TrialResult:
    """A finished `solve` job as a trial; a failed job (the LLM down, ...) is a crash."""
    out = job.get("result") or {}
    error = out.get("error")
    if job["status"] != JobState.SUCCEEDED:
        error = (job.get("error") or {"message": job["status"]})
    examples = out.get("examples") or []
    totals = out.get("totals") or {}
    tries = out.get("tries") or [{}]
    return TrialResult(
        strategy=strategy, template=spec["template"], seed=spec["seed"], job_id=job["id"],
        status=job["status"], success=bool(out.get("success")), crashed=error is not None,
        examples=len(examples), prompt_tokens=int(out.get("prompt_tokens") or 0),
        completion_tokens=int(tries[0].get("completion_tokens") or 0),
        llm_calls=int(totals.get("llm_calls") or 0), seconds=float(totals.get("seconds") or 0.0),
        instruction=(out.get("question") or "").split("\n# ")[-1] or None,
        error=None if error is None else json.dumps(error)[:300], code=(out.get("code") or "")[:2000],
        example_ids=[int(e["id"]) for e in examples])


class TrialLog:
    """(strategy, template, seed) -> job id, then -> the finished trial, as JSONL."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)

    def load(self) -> tuple[dict[tuple, str], dict[tuple, TrialResult]]:
        jobs: dict[tuple, str] = {}
        done: dict[tuple, TrialResult] = {}
        if not self.path.exists():
            return jobs, done
        names = set(TrialResult.__dataclass_fields__)
        for line in self.path.read_text(encoding="utf-8").splitlines():
            try:
                raw = json.loads(line)
            except ValueError:
                continue
            key = (raw["strategy"], raw["template"], raw["seed"])
            if raw.get("kind") == "queued":
                jobs[key] = raw["job_id"]
            elif raw.get("status") == JobState.SUCCEEDED:  # a failed job (LLM down, ...) runs again
                done[key] = TrialResult(**{k: v for k, v in raw.items() if k in names})
        return jobs, done

    def queued(self, strategy: str, spec: dict[str, Any], job_id: str) -> None:
        self._write({"kind": "queued", "strategy": strategy, "template": spec["template"],
                     "seed": spec["seed"], "job_id": job_id})

    def finished(self, trial: TrialResult) -> None:
        self._write({"kind": "trial", **asdict(trial)})

    def _write(self, record: dict[str, Any]) -> None:
        with self.path.open("a", encoding="utf-8") as fh:
            fh.write(json.dumps(record, ensure_ascii=False, default=str) + "\n")


def summarise(trials: Iterable[TrialResult]) -> dict[str, Any]:
    rows = list(trials)
    n = len(rows)
    ok = sum(t.success for t in rows)
    lo, hi = wilson_interval(ok, n)
    return {"trials": n, "successes": ok, "success_rate": round(ok / n, 4) if n else 0.0,
            "success_ci95": [round(lo, 4), round(hi, 4)],
            "crash_rate": round(sum(t.crashed for t in rows) / n, 4) if n else 0.0,
            "examples": round(mean([t.examples for t in rows]), 3),
            "prompt_tokens": round(mean([t.prompt_tokens for t in rows]), 1),
            "llm_calls": round(mean([t.llm_calls for t in rows]), 2),
            "seconds": round(mean([t.seconds for t in rows]), 2)}


def summarise_all(results: dict[str, list[TrialResult]]) -> dict[str, Any]:
    """Per strategy: overall and per instruction template."""
    out: dict[str, Any] = {}
    for strategy, trials in results.items():
        templates = list(dict.fromkeys(t.template for t in trials))
        out[strategy] = {"overall": summarise(trials),
                         "by_instruction": {tpl: summarise([t for t in trials if t.template == tpl])
                                            for tpl in templates}}
    return out


def paired_against(results: dict[str, list[TrialResult]], baseline: str = "fixed") -> dict[str, dict[str, Any]]:
    """Each strategy against `baseline` on the same trials (template, seed): the success
    difference in points (paired bootstrap 95 % CI), the exact McNemar p-values, the verdict."""
    from app.core.stats import mcnemar_worse, paired_comparison
    from app.evaluation.math import verdict

    if baseline not in results:
        return {}
    base = {(t.template, t.seed): t for t in results[baseline]}
    out: dict[str, dict[str, Any]] = {}
    for name, trials in results.items():
        if name == baseline:
            continue
        pairs = [(t, base[(t.template, t.seed)]) for t in trials if (t.template, t.seed) in base]
        if not pairs:
            continue
        a = [t.success for t, _ in pairs]
        b = [f.success for _, f in pairs]
        comp = paired_comparison(a, b)
        comp["mcnemar_p_worse"] = round(mcnemar_worse(a, b), 4)
        tok_a = mean([t.prompt_tokens for t, _ in pairs])
        tok_b = mean([f.prompt_tokens for _, f in pairs])
        comp["tokens_ratio"] = round(tok_a / tok_b, 4) if tok_b else None
        comp["verdict"] = verdict(comp)
        out[name] = comp
    return out


def conclusion(summary: dict[str, Any], paired: dict[str, dict[str, Any]], *, pool: str, model: str) -> str:
    """The report's first line (the math bench's rule, on the trials' successes)."""
    from app.evaluation.math import conclusion as math_conclusion

    flat = {name: {"accuracy": row["overall"]["success_rate"], "correct": row["overall"]["successes"],
                   "questions": row["overall"]["trials"],
                   "tokens_per_question": row["overall"]["prompt_tokens"]} for name, row in summary.items()}
    return math_conclusion(flat, paired, baseline="fixed", pool=pool, model=model, unit="trials")


def tabletop_markdown(result: dict[str, Any]) -> str:
    from app.evaluation.report import pct, settings_table

    meta, summary = result["meta"], result["summary"]
    from app.evaluation.report import points_text, ratio_text

    llm = meta["llm"]
    settings = meta.get("settings", {})
    retries = meta.get("retries", settings.get("retries", 0))
    lines = [result.get("conclusion") or "", "",
             f"# bench tabletop: {meta['split']} ({meta['trials_per_instruction']} trials per "
             f"instruction, {'retries=' + str(retries) if retries else 'one shot'})", "",
             f"LLM **{llm['model']}** ({llm.get('server', llm.get('base_url'))}; LLM prefix cache "
             f"on, loop cut {'on' if llm.get('cut_loops') else 'off'}); commit "
             f"`{meta['commit']}`; {meta['date']}; pool `{meta['pool']}` "
             f"({meta['pool_examples']} examples, exported to `pool.jsonl`).", "",
             "| strategy | success (95 % CI) | successes | crash rate | examples | prompt tokens | LLM calls/trial |",
             "|---|---|---|---|---|---|---|"]
    for name, row in summary.items():
        o = row["overall"]
        lo, hi = o["success_ci95"]
        lines.append(f"| {name} | {pct(o['success_rate'])} ({pct(lo)} – {pct(hi)}) | "
                     f"{o['successes']}/{o['trials']} | "
                     f"{pct(o['crash_rate'])} | {o['examples']:.2f} | {o['prompt_tokens']:.0f} | "
                     f"{o['llm_calls']:.1f} |")
    paired = result.get("paired") or {}
    if paired:
        lines += ["", "## Against fixed, trial by trial", "",
                  "Same trials (instruction, scene seed) both sides: the success difference in "
                  "points with its paired bootstrap 95 % interval, the exact McNemar p-value.", "",
                  "| strategy | difference | paired 95 % CI | only it succeeds | only fixed succeeds "
                  "| McNemar p | verdict | prompt tokens |", "|---|---|---|---|---|---|---|---|"]
        for name, c in paired.items():
            lo, hi = c["ci95_points"]
            lines.append(f"| {name} | {points_text(c['difference_points'])} | {lo:+.1f} to {hi:+.1f} | "
                         f"{c['only_a']} | {c['only_b']} | {c['mcnemar_p']:.3f} | {c['verdict']} | "
                         f"{ratio_text(c.get('tokens_ratio'))} |")
    lines += ["", "## Per instruction", "", "| instruction | " +
              " | ".join(f"{s} success / crash" for s in summary) + " |",
              "|---|" + "---|" * len(summary)]
    templates = list(next(iter(summary.values()))["by_instruction"]) if summary else []
    for tpl in templates:
        cells = []
        for s in summary:
            r = summary[s]["by_instruction"].get(tpl)
            cells.append("n/a" if r is None else
                         f"{r['successes']}/{r['trials']} / {pct(r['crash_rate'])}")
        lines.append(f"| {tpl} | " + " | ".join(cells) + " |")
    if result.get("notes"):
        lines += ["", "## Notes", ""] + [f"- {n}" for n in result["notes"]]
    lines += ["", "![success per instruction](success_by_instruction.png)", "", "## Settings", ""]
    lines += settings_table(meta["settings"])
    lines += ["", "Per-trial results: `trials.jsonl`.", ""]
    return "\n".join(lines)


def write_tabletop_report(path: Path, result: dict[str, Any]) -> None:
    from app.evaluation.report import plot_grouped_bars, write_result

    write_result(path, result)
    summary = result["summary"]
    templates = list(next(iter(summary.values()))["by_instruction"]) if summary else []
    series = {s: [summary[s]["by_instruction"].get(t, {}).get("success_rate") for t in templates]
              for s in summary}
    errors = {s: [tuple(summary[s]["by_instruction"].get(t, {}).get("success_ci95", (0, 0)))
                  for t in templates] for s in summary}
    labels = {s: [(lambda r: f"{r['successes']}/{r['trials']}" if r else "")(
        summary[s]["by_instruction"].get(t)) for t in templates] for s in summary}
    plot_grouped_bars(Path(path) / "success_by_instruction.png", templates, series,
                      ylabel="success rate (95 % interval)",
                      title=f"tabletop {result['meta']['split']}, {result['meta']['llm']['model']}",
                      errors=errors, labels=labels)
    (Path(path) / "report.md").write_text(tabletop_markdown(result), encoding="utf-8")


def pending(specs: Sequence[dict[str, Any]], strategies: Sequence[str],
            done: dict[tuple, TrialResult]) -> list[tuple[str, dict[str, Any]]]:
    """The trials still to run, strategy by strategy: a strategy whose prompt opens the same way
    every time (fixed, all) then has the server's prefix cache reuse that opening from one trial
    to the next, as a deployment with one prompt does."""
    return [(s, spec) for s in strategies for spec in specs
            if (s, spec["template"], spec["seed"]) not in done]
