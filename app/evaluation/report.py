"""Bench reports: `reports/<bench>/<llm>/<date>/` with `result.json`, `report.md` and PNG plots.

Every report names the LLM, the git commit and every setting, so a reader can rerun it. Plots
use matplotlib's Agg backend (no display).
"""

from __future__ import annotations

import datetime as dt
import json
import re
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from app.config import PROJECT_ROOT


def git_commit(root: Path = PROJECT_ROOT) -> str:
    """The checkout's commit, with "+dirty" when files differ from it; "unknown" outside git."""
    try:
        sha = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=root, text=True,
                             capture_output=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               text=True, capture_output=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return sha + ("+dirty" if dirty else "")


def redact(url: str) -> str:
    from app.store.db import redact_url

    return redact_url(url)


def slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-") or "unknown"


def report_dir(root: Path, bench: str, llm: str, *, date: str | None = None, tag: str | None = None) -> Path:
    """reports/<bench>/<llm>/<date>[-tag]/ (created)."""
    name = date or dt.date.today().isoformat()
    if tag:
        name = f"{name}-{slug(tag)}"
    path = Path(root) / slug(bench) / slug(llm) / name
    path.mkdir(parents=True, exist_ok=True)
    return path


def write_result(path: Path, result: Mapping[str, Any]) -> Path:
    out = Path(path) / "result.json"
    out.parent.mkdir(parents=True, exist_ok=True)  # `--out` may name a directory not yet made
    out.write_text(json.dumps(result, indent=2, ensure_ascii=False, default=str) + "\n", encoding="utf-8")
    return out


def settings_table(settings: Mapping[str, Any]) -> list[str]:
    lines = ["| setting | value |", "|---|---|"]
    for key, value in settings.items():
        text = json.dumps(value, default=str) if not isinstance(value, str) else value
        lines.append(f"| {key} | `{text}` |")
    return lines


def _bar_axes(plt, fig, ax, path: Path, *, ylabel: str, title: str) -> Path:
    """Label a bar chart's axes and save it."""
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    return _save(plt, fig, path)


def _save(plt, fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_accuracy_vs_cost(path: Path, summary: Mapping[str, Mapping[str, Any]], title: str) -> Path:
    """Two panels: accuracy (Wilson 95 %) against mean examples and against mean prompt tokens."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for name, row in summary.items():
        acc = row["accuracy"]
        lo, hi = row["accuracy_ci95"]
        yerr = [[acc - lo], [hi - acc]]
        for ax, key in zip(axes, ("examples", "prompt_tokens")):
            x = row[key]["mean"]
            xl, xh = row[key]["ci95"]
            ax.errorbar([x], [acc], yerr=yerr, xerr=[[x - xl], [xh - x]], fmt="o", capsize=4,
                        label=name)
            ax.annotate(name, (x, acc), textcoords="offset points", xytext=(5, 5), fontsize=8)
    axes[0].set_xlabel("examples in the prompt (mean)")
    axes[1].set_xlabel("prompt tokens (mean)")
    for ax in axes:
        ax.set_ylabel("accuracy (95 % interval)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    return _save(plt, fig, path)


def plot_seconds_by_step(path: Path, summary: Mapping[str, Mapping[str, Any]], title: str) -> Path:
    """Stacked bars: LLM seconds per question, feature calls and generation."""
    plt = _pyplot()
    names = list(summary)
    feats = [summary[n]["llm_seconds"]["features"] for n in names]
    gen = [summary[n]["llm_seconds"]["generation"] for n in names]
    fig, ax = plt.subplots(figsize=(max(5, 1.2 * len(names) + 2), 4))
    ax.bar(names, feats, label="selection features (concepts, rough answer)")
    ax.bar(names, gen, bottom=feats, label="generation")
    return _bar_axes(plt, fig, ax, path, ylabel="LLM seconds per question", title=title)


def plot_grouped_bars(path: Path, groups: Sequence[str], series: Mapping[str, Sequence[float | None]],
                      *, ylabel: str, title: str, errors: Mapping[str, Sequence[tuple[float, float]]] | None = None) -> Path:
    """Bars per group (instruction, seed example) for each series (strategy, row)."""
    import numpy as np

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(max(6, 1.1 * len(groups) + 2), 4))
    width = 0.8 / max(1, len(series))
    x = np.arange(len(groups))
    for i, (name, values) in enumerate(series.items()):
        vals = [np.nan if v is None else v for v in values]
        kw = {}
        if errors and name in errors:
            kw["yerr"] = [[max(0.0, v - lo) if v == v else 0 for v, (lo, _) in zip(vals, errors[name])],
                          [max(0.0, hi - v) if v == v else 0 for v, (_, hi) in zip(vals, errors[name])]]
            kw["capsize"] = 3
        ax.bar(x + i * width - 0.4 + width / 2, vals, width, label=name, **kw)
    ax.set_xticks(x)
    ax.set_xticklabels(groups, rotation=20, ha="right", fontsize=8)
    return _bar_axes(plt, fig, ax, path, ylabel=ylabel, title=title)


def pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100 * x:.1f} %"


def math_markdown(result: Mapping[str, Any]) -> str:
    """report.md of `bench math`."""
    s = result["summary"]
    meta = result["meta"]
    lines = [f"# bench math: {meta['dataset']} ({result['questions']} questions)", "",
             f"LLM **{meta['llm']['model']}** at `{meta['llm'].get('base_url')}`; commit "
             f"`{meta['commit']}`; {meta['date']}; pool `{meta['pool']}` "
             f"({meta['pool_examples']} examples, exported to `pool.jsonl`).", "",
             "| strategy | accuracy (95 % CI) | crash rate | examples | prompt tokens | "
             "LLM s/question (features + generation) | feature calls/q |",
             "|---|---|---|---|---|---|---|"]
    for name, row in s.items():
        lo, hi = row["accuracy_ci95"]
        sec = row["llm_seconds"]
        lines.append(
            f"| {name} | {pct(row['accuracy'])} ({pct(lo)} – {pct(hi)}) | {pct(row['crash_rate'])} "
            f"| {row['examples']['mean']:.2f} | {row['prompt_tokens']['mean']:.0f} | "
            f"{sec['total']:.2f} ({sec['features']:.2f} + {sec['generation']:.2f}) | "
            f"{row['feature_calls_per_question']:.2f} |")
    varying = {name: row["by_examples"] for name, row in s.items() if len(row.get("by_examples") or {}) > 1}
    if varying:
        lines += ["", "## Where the generation seconds go, by examples in the prompt", "",
                  "| strategy | examples | questions | accuracy | prompt tokens | completion tokens | "
                  "generation s |", "|---|---|---|---|---|---|---|"]
        for name, groups in varying.items():
            for k, g in groups.items():
                lines.append(f"| {name} | {k} | {g['questions']} | {pct(g['accuracy'])} | "
                             f"{g['prompt_tokens']:.0f} | {g['completion_tokens']:.1f} | "
                             f"{g['generation_seconds']:.2f} |")
    if result.get("comparison"):
        lines += ["", "## scheme1 against fixed", ""]
        for key, value in result["comparison"].items():
            lines.append(f"- {key}: {value}")
    if result.get("notes"):
        lines += ["", "## Notes", ""] + [f"- {n}" for n in result["notes"]]
    lines += ["", "![accuracy against examples and tokens](accuracy_vs_cost.png)", "",
              "![LLM seconds per question by step](seconds_by_step.png)", "",
              "## Settings", ""] + settings_table(meta["settings"])
    lines += ["", "Per-question results: `results.jsonl` (one line per strategy and question).", ""]
    return "\n".join(lines)


def write_math_report(path: Path, result: Mapping[str, Any]) -> None:
    path = Path(path)
    write_result(path, result)
    title = f"{result['meta']['dataset']}, {result['meta']['llm']['model']}"
    plot_accuracy_vs_cost(path / "accuracy_vs_cost.png", result["summary"], title)
    plot_seconds_by_step(path / "seconds_by_step.png", result["summary"], title)
    (path / "report.md").write_text(math_markdown(result), encoding="utf-8")
