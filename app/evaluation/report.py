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
from typing import TYPE_CHECKING, Any

from app.config import PROJECT_ROOT

if TYPE_CHECKING:
    from app.config import Settings


def reports_root(settings: Settings) -> Path:
    """Where the benches write their reports and the console reads them (EXEMPLAR_REPORTS_DIR:
    the checkout's reports/ when run from one, else ./reports). Every reader and writer of
    reports takes its root from here."""
    return Path(settings.paths.reports_dir)


def git_state(root: Path = PROJECT_ROOT) -> tuple[str, bool]:
    """(short commit, whether tracked files differ from it). An exported tree that runs a long
    bench (`git archive`, no .git of its own) names its commit in a `.commit` file: that wins
    over any checkout the export happens to sit in."""
    marker = Path(root) / ".commit"
    if marker.is_file():
        return marker.read_text(encoding="utf-8").strip()[:12] or "unknown", False
    try:
        sha = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=root, text=True,
                             capture_output=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               text=True, capture_output=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown", False
    return sha, bool(dirty)


def git_commit(root: Path = PROJECT_ROOT) -> str:
    """The checkout's commit, with "+dirty" when files differ from it; "unknown" outside git."""
    sha, dirty = git_state(root)
    return sha + ("+dirty" if dirty else "")


class DirtyTree(RuntimeError):
    """A committed report must name a commit that produced it."""


def report_commit(allow_dirty: bool, root: Path = PROJECT_ROOT) -> str:
    """The commit a report records; refuses a tree with uncommitted changes unless allowed
    (then the commit is recorded with "+dirty")."""
    sha, dirty = git_state(root)
    if dirty and not allow_dirty:
        raise DirtyTree(f"the checkout at commit {sha} has uncommitted changes: commit them (a "
                        "report names the commit that produced it) or pass --allow-dirty")
    return sha + ("+dirty" if dirty else "")


def relative(path: Path | str | None, root: Path = PROJECT_ROOT) -> str | None:
    """A path as a committed report may show it: relative to the project, else its last two
    parts (no machine paths).

    >>> relative("/somewhere/else/shared/data", Path("/proj"))
    'shared/data'
    """
    if path is None:
        return None
    p = Path(path)
    try:
        return str(p.resolve().relative_to(Path(root).resolve()))
    except ValueError:
        return str(Path(*p.parts[-2:])) if len(p.parts) >= 2 else p.name


def portable_llm(described: Mapping[str, Any]) -> dict[str, Any]:
    """The LLM's description without its host and port: which model, which API, whether the
    loop cut is on, and whether the server is on this machine."""
    from urllib.parse import urlparse

    host = urlparse(str(described.get("base_url") or "")).hostname or ""
    where = "loopback (the embedded llama.cpp server)" if host in ("127.0.0.1", "localhost", "::1") \
        else "remote"
    return {**{k: v for k, v in described.items() if k != "base_url"}, "server": where}


def ratio_text(x: float | None) -> str:
    """A ratio as a ratio.

    >>> ratio_text(1.6), ratio_text(None)
    ('1.60x', 'n/a')
    """
    return "n/a" if x is None else f"{x:.2f}x"


def points_text(d: float | None) -> str:
    """A difference of two accuracies, in points.

    >>> points_text(-6.0), points_text(0.0)
    ('-6.0 points', '+0.0 points')
    """
    return "n/a" if d is None else f"{d:+.1f} points"


def pareto_front(points: Mapping[str, tuple[float, float]]) -> list[str]:
    """The names no other point beats on both cost (x, lower is better) and accuracy (y,
    higher is better), by cost.

    >>> pareto_front({"a": (100, 0.1), "b": (200, 0.1), "c": (300, 0.2), "d": (50, 0.0)})
    ['d', 'a', 'c']
    """
    front = []
    for name, (x, y) in points.items():
        if not any((x2 <= x and y2 >= y) and (x2 < x or y2 > y) for n2, (x2, y2) in points.items()
                   if n2 != name):
            front.append(name)
    return sorted(front, key=lambda n: points[n])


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


def plot_pareto(path: Path, points: Mapping[str, Mapping[str, Any]], title: str, *,
                chosen: str | None = None, xlabel: str = "prompt tokens per question (mean)") -> Path:
    """Accuracy (Wilson 95 %) against cost, the Pareto front drawn as a step line and the
    chosen point ringed; labels staggered so they do not overlap. `points`: name ->
    {x, accuracy, accuracy_ci95}."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(11, 5))
    xy = {n: (float(p["x"]), 100 * float(p["accuracy"])) for n, p in points.items()}
    front = pareto_front(xy)
    for name, p in points.items():
        x, y = xy[name]
        lo, hi = (100 * v for v in p["accuracy_ci95"])
        on = name in front
        ax.errorbar([x], [y], yerr=[[y - lo], [hi - y]], fmt="o", capsize=3,
                    color="tab:blue" if on else "tab:gray", alpha=1.0 if on else 0.6)
    if len({xy[n] for n in front}) > 1:  # one point draws no line: no legend entry for it
        fx = [xy[n][0] for n in front]
        fy = [xy[n][1] for n in front]
        ax.step(fx, fy, where="post", color="tab:blue", lw=1, label="Pareto front (fewer tokens, "
                "more right)")
    if chosen in xy:
        ax.scatter([xy[chosen][0]], [xy[chosen][1]], s=260, facecolors="none", edgecolors="tab:red",
                   linewidths=2, label=f"chosen: {chosen}", zorder=5)
    # labels: points at the same place share one number; numbers sit beside their points,
    # staggered, and a key on the right names them (long names never overlap)
    groups: dict[tuple[float, float], list[str]] = {}
    for name in sorted(xy, key=lambda n: xy[n]):
        groups.setdefault((round(xy[name][0]), round(xy[name][1], 1)), []).append(name)
    key_lines = []
    for i, (_, names) in enumerate(groups.items(), start=1):
        x, y = xy[names[0]]
        ax.annotate(str(i), (x, y), textcoords="offset points",
                    xytext=(7, 9 if i % 2 else -14), fontsize=8, fontweight="bold")
        mark = " (chosen)" if chosen in names else ""
        key_lines.append(f"{i}: " + ", ".join(names) + mark)
    fig.text(0.70, 0.5, "\n".join(_wrap(line, 44) for line in key_lines), fontsize=7, va="center",
             family="monospace")
    fig.subplots_adjust(right=0.68)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("accuracy, % (95 % interval)")
    ax.set_ylim(bottom=min(-2.0, ax.get_ylim()[0]))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _wrap(line: str, width: int) -> str:
    import textwrap

    return "\n   ".join(textwrap.wrap(line, width)) or line


def plot_seconds_by_step(path: Path, summary: Mapping[str, Mapping[str, Any]], title: str) -> Path:
    """Stacked bars: LLM seconds per question, feature calls and generation (a series that is
    zero for every strategy is left out)."""
    plt = _pyplot()
    names = list(summary)
    feats = [summary[n]["llm_seconds"]["features"] for n in names]
    gen = [summary[n]["llm_seconds"]["generation"] for n in names]
    fig, ax = plt.subplots(figsize=(max(5, 1.2 * len(names) + 2), 4))
    bottom = [0.0] * len(names)
    if any(feats):
        ax.bar(names, feats, label="selection features (concepts, rough answer)")
        bottom = feats
    ax.bar(names, gen, bottom=bottom, label="generation (every try and sample)")
    return _bar_axes(plt, fig, ax, path, ylabel="LLM seconds per question", title=title)


def plot_grouped_bars(path: Path, groups: Sequence[str], series: Mapping[str, Sequence[float | None]],
                      *, ylabel: str, title: str, errors: Mapping[str, Sequence[tuple[float, float]]] | None = None,
                      labels: Mapping[str, Sequence[str]] | None = None) -> Path:
    """Bars per group (instruction, seed example) for each series (strategy, row); `labels`
    (e.g. "0/5") are written on each bar, so a bar at zero still shows."""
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
        bars = ax.bar(x + i * width - 0.4 + width / 2, vals, width, label=name, edgecolor="0.3",
                      linewidth=0.6, **kw)
        if labels and name in labels:
            ax.bar_label(bars, labels=list(labels[name]), padding=2, fontsize=7)
    ax.set_ylim(bottom=0)
    ax.margins(y=0.15)
    ax.set_xticks(x)
    ax.set_xticklabels(groups, rotation=20, ha="right", fontsize=8)
    return _bar_axes(plt, fig, ax, path, ylabel=ylabel, title=title)


def pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100 * x:.1f} %"


def math_markdown(result: Mapping[str, Any]) -> str:
    """report.md of `bench math`: the conclusion first, then the table, the paired comparisons
    against fixed, and the settings."""
    s = result["summary"]
    meta = result["meta"]
    llm = meta["llm"]
    protocol = meta.get("protocol") or {}
    lines = [result.get("conclusion") or "", "",
             f"# bench math: {meta['dataset']}, {result['questions']} questions, "
             f"{protocol.get('name', 'one shot')}", "",
             f"LLM **{llm['model']}** ({llm.get('server', 'server')}; LLM prefix cache "
             f"{meta['settings'].get('prefix_cache', 'on')}, loop cut "
             f"{'on' if llm.get('cut_loops') else 'off'}); commit `{meta['commit']}`; "
             f"{meta['date']}; pool `{meta['pool']}` ({meta['pool_examples']} examples, exported "
             "to `pool.jsonl`).", ""]
    if result.get("partial"):
        lines += [f"**Partial**: {result['partial']}", ""]
    lines += ["| strategy | accuracy (95 % CI) | failures | examples | prompt tokens | "
              "tokens/question (all calls) | tries/question | LLM s/question (features + generation) |",
              "|---|---|---|---|---|---|---|---|"]
    for name, row in s.items():
        lo, hi = row["accuracy_ci95"]
        sec = row["llm_seconds"]
        lines.append(
            f"| {name} | {pct(row['accuracy'])} ({pct(lo)} – {pct(hi)}) | "
            f"{pct(row.get('failure_rate', row['crash_rate']))} "
            f"| {row['examples']['mean']:.2f} | {row['prompt_tokens']['mean']:.0f} | "
            f"{row.get('tokens_per_question', 0):.0f} | {row.get('tries_per_question', 1):.2f} | "
            f"{sec['total']:.2f} ({sec['features']:.2f} + {sec['generation']:.2f}) |")
    paired = result.get("paired") or {}
    if paired:
        base = result.get("baseline", "fixed")
        lines += ["", f"## Against {base}, question by question", "",
                  "Same questions both sides: the accuracy difference in points with its paired "
                  "bootstrap 95 % interval, questions only one side answers right, the exact "
                  "McNemar p-value (two-sided; one-sided for 'worse'), and the cost as a ratio "
                  f"of {base}'s.", "",
                  "| strategy | difference | paired 95 % CI | only it right | only "
                  f"{base} right | McNemar p | p (worse) | verdict | tokens | LLM seconds |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for name, c in paired.items():
            lo, hi = c["ci95_points"]
            lines.append(f"| {name} | {points_text(c['difference_points'])} | {lo:+.1f} to {hi:+.1f} "
                         f"| {c['only_a']} | {c['only_b']} | {c['mcnemar_p']:.3f} | "
                         f"{c['mcnemar_p_worse']:.3f} | {c['verdict']} | "
                         f"{ratio_text(c.get('tokens_ratio'))} | {ratio_text(c.get('llm_seconds_ratio'))} |")
    auto = meta.get("auto")
    if auto:
        lines += ["", "## What auto used", "", f"- strategy used: `{auto.get('setting')}` "
                  f"({auto.get('strategy')}, knobs `{json.dumps(auto.get('overrides') or {})}`)",
                  f"- why: {auto.get('why')}",
                  f"- calibrated on: {auto.get('on')}"]
        if auto.get("report"):
            lines.append(f"- the calibration's report: [{auto['report']}]({auto['report']})")
    varying = {name: row["by_examples"] for name, row in s.items() if len(row.get("by_examples") or {}) > 1}
    if varying:
        lines += ["", "## By examples in the prompt", "",
                  "| strategy | examples | questions | accuracy | prompt tokens | completion tokens | "
                  "generation s |", "|---|---|---|---|---|---|---|"]
        for name, groups in varying.items():
            for k, g in groups.items():
                lines.append(f"| {name} | {k} | {g['questions']} | {pct(g['accuracy'])} | "
                             f"{g['prompt_tokens']:.0f} | {g['completion_tokens']:.1f} | "
                             f"{g['generation_seconds']:.2f} |")
    if result.get("notes"):
        lines += ["", "## Notes", ""] + [f"- {n}" for n in result["notes"]]
    lines += ["", "![accuracy against tokens: the Pareto front](accuracy_vs_tokens.png)", "",
              "![LLM seconds per question by step](seconds_by_step.png)", "",
              "## Settings", ""] + settings_table(meta["settings"])
    lines += ["", "Per-question results: `results.jsonl` (one line per strategy and question).", ""]
    return "\n".join(lines)


def write_math_report(path: Path, result: Mapping[str, Any]) -> None:
    path = Path(path)
    write_result(path, result)
    title = f"{result['meta']['dataset']}, {result['meta']['llm']['model']}"
    summary = result["summary"]
    points = {n: {"x": r.get("tokens_per_question") or r["prompt_tokens"]["mean"],
                  "accuracy": r["accuracy"], "accuracy_ci95": r["accuracy_ci95"]}
              for n, r in summary.items() if r["questions"]}
    if points:
        chosen = (result.get("recommended") if result.get("recommended") in points else None)
        plot_pareto(path / "accuracy_vs_tokens.png", points, title, chosen=chosen,
                    xlabel="LLM tokens per question (mean, every call)")
        plot_seconds_by_step(path / "seconds_by_step.png", summary, title)
    stale = path / "accuracy_vs_cost.png"
    if stale.exists():
        stale.unlink()
    (path / "report.md").write_text(math_markdown(result), encoding="utf-8")


def results_table(root: Path, *, glob: str = "accuracy-*") -> str:
    """The README's results table from the committed reports under `root` (reports/): each
    math and tabletop report matching `glob`, a row per strategy with its paired figure against
    fixed, and each report's conclusion. Links are relative to the checkout."""
    root = Path(root)
    lines = ["| bench | protocol | strategy | accuracy / success (95 % CI) | against fixed (paired 95 % CI, McNemar p) "
             "| tokens/question | LLM s/question | report |", "|---|---|---|---|---|---|---|---|"]
    conclusions = []
    for path in sorted(root.glob(f"math/*/{glob}/result.json")) + sorted(root.glob(f"tabletop/*/{glob}/result.json")):
        result = json.loads(path.read_text(encoding="utf-8"))
        if result.get("bench") not in ("math", "tabletop"):  # a calibration's, listed below
            continue
        meta = result["meta"]
        link = f"[report]({relative(path.parent / 'report.md', root.parent)})"
        partial = " (partial)" if result.get("partial") else ""
        if result["bench"] == "math":
            bench = f"math {meta['dataset']}, {result['questions']} questions{partial}"
            protocol = (meta.get("protocol") or {}).get("name", "one shot")
            rows = [(n, r["accuracy"], r["accuracy_ci95"], r.get("tokens_per_question"),
                     r["llm_seconds"]["total"]) for n, r in result["summary"].items()]
        else:
            bench = f"tabletop {meta['split']}, {meta['trials_per_instruction']} trials x instruction{partial}"
            retries = meta.get("retries", 0)
            protocol = f"retries={retries}" if retries else "one shot"
            rows = [(n, r["overall"]["success_rate"], r["overall"]["success_ci95"],
                     r["overall"]["prompt_tokens"], None) for n, r in result["summary"].items()]
        paired = result.get("paired") or {}
        for i, (name, acc, (lo, hi), tokens, seconds) in enumerate(rows):
            c = paired.get(name)
            vs = "" if c is None else (f"{points_text(c['difference_points'])} ({c['ci95_points'][0]:+.1f} to "
                                       f"{c['ci95_points'][1]:+.1f}, p {c['mcnemar_p']:.2f})")
            lines.append(f"| {bench if i == 0 else ''} | {protocol if i == 0 else ''} | {name} | "
                         f"{pct(acc)} ({pct(lo)} – {pct(hi)}) | {vs} | "
                         f"{'' if tokens is None else f'{tokens:.0f}'} | "
                         f"{'' if seconds is None else f'{seconds:.1f}'} | {link if i == 0 else ''} |")
        if result.get("conclusion"):
            # its links are relative to its report's directory; the table's, to the checkout
            text = re.sub(r"\]\((?!https?:|/)([^)]+)\)",
                          lambda m, here=path.parent: f"]({relative((here / m.group(1)).resolve(), root.parent.resolve())})",
                          result["conclusion"])
            conclusions.append(f"- {bench}, {protocol}: {text}")
    calibrations = []
    for path in sorted(root.glob("math/*/calibration-*/result.json")):
        cal = json.loads(path.read_text(encoding="utf-8"))
        link = relative(path.parent / "report.md", root.parent)
        state = " (partial)" if cal.get("partial") else ""
        calibrations.append(f"- `auto` for pool `{cal['pool']}`{state}: `{cal['choice']['chosen']}`; "
                            f"{cal['choice']['why']} ([calibration]({link}))")
    return "\n".join(lines + [""] + conclusions + [""] + calibrations) + "\n"
