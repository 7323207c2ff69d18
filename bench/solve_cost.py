"""Does selection pay for its feature calls? scheme1 against fixed, per question, end to end.

    .venv/bin/python bench/solve_cost.py --pool bench-svamp --dataset svamp --questions 20

For N test questions, each strategy answers all of them in a row (strategy-major, so the fixed
prompt's prefix is what the server saw last, as in a fixed-prompt deployment), through the
/v1/solve service with the LLM cache off, twice:
  prefix off   every call is preceded by an untimed one-token prompt that shares nothing with
               it, so the server evaluates each prompt in full (the paper's setting: an API
               without prefix caching); llama-cpp-python ignores `cache_prompt: false`
  prefix on    the server reuses the previous prompt's longest common prefix (llama.cpp, vLLM)
each with the LLM's loop cut (EXEMPLAR_LLM_CUT_LOOPS: a greedy answer that starts repeating
itself is stopped there, as the service does by default) or without it (PoT's plain protocol,
every loop running to max_tokens); `--modes` picks the passes. Each pass prints, against the
fixed baseline of the same pass: examples, prompt tokens and LLM seconds per question (scheme1's
concept and rough-answer calls included) as ratios, and how many answers were right. The pool's stored selection_params (its calibrated epsilon, delta and
weights) apply. With the prefix on, scheme1 runs a second time with its examples in pool order
(`order: pool`), so that questions sharing their first examples share the prompt's opening.
When the pool's calibration turned the LLM metrics off, scheme1 with them (the paper's
setting, with the epsilon and delta calibrated for them) is measured too, in the passes with
the prefix off and the loop cut: what they cost.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from app.evaluation.data import load_math_questions  # noqa: E402
from app.evaluation.math import score  # noqa: E402
from app.evaluation.solvers import MeteredLLM, math_solver  # noqa: E402


class Uncached(MeteredLLM):
    """Every call reaches the server (the comparison is of server time, not of the cache)."""

    def complete(self, prompt, **kwargs):
        return super().complete(prompt, **{**kwargs, "cache": False})


def measure(services, llm, pool, questions, strategy, *, reuse_prefix, use_abs, extra=None):
    metered = Uncached(llm, sessions=services.sessions, reuse_prefix=reuse_prefix)
    solve = math_solver(services, pool, metered, use_abs=use_abs, tag="bench:solve_cost")
    rows = []
    for q in questions:
        rows.append(solve(q, strategy, extra))
    n = len(rows)
    return {"examples": sum(r.examples for r in rows) / n,
            "prompt_tokens": sum(r.prompt_tokens for r in rows) / n,
            "completion_tokens": sum(r.completion_tokens for r in rows) / n,
            "cut": sum(r.finish_reason == "cut" for r in rows),
            "feature_s": sum(r.feature_seconds for r in rows) / n,
            "generation_s": sum(r.generation_seconds for r in rows) / n,
            "llm_s": sum(r.llm_seconds for r in rows) / n,
            "crashes": sum(r.crashed for r in rows), "n": n,
            "correct": sum(bool(score(r, use_abs=use_abs).correct) for r in rows)}


def ratios(s: dict, f: dict) -> dict:
    return {"examples": round(s["examples"] / f["examples"], 3),
            "prompt_tokens": round(s["prompt_tokens"] / f["prompt_tokens"], 3),
            "llm_seconds": round(s["llm_s"] / f["llm_s"], 3),
            "llm_seconds_without_features": round(s["generation_s"] / f["generation_s"], 3)}


def paper_metrics_variant(services, pool: str) -> dict | None:
    """The selection knobs of Scheme 1 with the LLM metrics on, as the pool's calibration found
    them (None when the pool keeps those metrics anyway, or was not calibrated)."""
    with services.sessions() as session:
        params = services.selection.pool_info(session, pool).selection_params
    note = params.get("calibration") or {}
    cand = (note.get("candidates") or {}).get("with_llm_metrics")
    if not cand or note.get("chosen") == "with_llm_metrics":
        return None
    return {"weights": cand["weights"], "epsilon": cand["epsilon"], "delta": cand["delta"]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pool", default="bench-svamp")
    ap.add_argument("--dataset", default="svamp", choices=["svamp", "gsm8k"])
    ap.add_argument("--questions", type=int, default=20)
    ap.add_argument("--offset", type=int, default=0, help="skip the first questions")
    ap.add_argument("--output", type=Path, help="also write the figures here (JSON), and beside "
                    "them the same as a Markdown table (.md)")
    ap.add_argument("--modes", default="prefix_off/plain,prefix_off/cut,prefix_on/cut",
                    help="passes, comma-separated: prefix_off|prefix_on / plain|cut")
    args = ap.parse_args(argv)
    modes = [tuple(m.strip().split("/")) for m in args.modes.split(",") if m.strip()]
    for mode in modes:
        if len(mode) != 2 or mode[0] not in ("prefix_off", "prefix_on") or mode[1] not in ("plain", "cut"):
            ap.error(f"--modes: {'/'.join(mode)} is not prefix_off|prefix_on / plain|cut")

    from app.services import build_services

    with build_services() as services:
        folder = Path(services.settings.paths.data_dir)
        questions = load_math_questions(args.dataset, folder, args.offset + args.questions)[args.offset:]
        llm = services.llm.get()
        if not hasattr(llm, "cut_loops") or (llm.dialect != "llama_cpp" and any(c == "cut" for _, c in modes)):
            print("the loop cut needs EXEMPLAR_LLM_DIALECT=llama_cpp", file=sys.stderr)
            return 2
        out = {"llm": llm.describe(), "pool": args.pool, "questions": len(questions),
               "dataset": args.dataset, "offset": args.offset, "commit": _commit()}
        llm_metrics = paper_metrics_variant(services, args.pool)
        for prefix, cut in modes:
            reuse = prefix == "prefix_on"
            llm.cut_loops = cut == "cut"
            # fixed, scheme1 as the pool is calibrated, scheme1 with the paper's LLM metrics (its
            # concept and rough-answer calls) and, where the server reuses prefixes, scheme1 with
            # its examples in pool order (prompts that share examples then open alike)
            variants = {"fixed": ("fixed", None), "scheme1": ("scheme1", None)}
            if llm_metrics and not reuse and llm.cut_loops:
                variants["scheme1_llm_metrics"] = ("scheme1", llm_metrics)
            if reuse:
                variants["scheme1_pool_order"] = ("scheme1", {"order": "pool"})
            figures = {}
            for name, (strategy, extra) in variants.items():
                t0 = time.monotonic()
                figures[name] = measure(services, llm, args.pool, questions, strategy,
                                        reuse_prefix=reuse, use_abs=args.dataset == "svamp",
                                        extra=extra)
                figures[name]["wall_s"] = round(time.monotonic() - t0, 1)
            f = figures["fixed"]
            for name in variants:
                if name != "fixed":
                    figures[f"ratio_{name}_to_fixed"] = ratios(figures[name], f)
            mode = f"{prefix}/{cut}"
            out[mode] = figures
            for name in variants:
                s = figures[name]
                print(f"{mode} {name}: {s['examples']:.2f} examples, {s['prompt_tokens']:.0f} prompt "
                      f"tokens, {s['completion_tokens']:.0f} completion tokens, {s['llm_s']:.2f} LLM s/q "
                      f"({s['feature_s']:.2f} features + {s['generation_s']:.2f} generation), "
                      f"{s['cut']} cut, {s['correct']}/{s['n']} right"
                      + (f"; /fixed: {figures[f'ratio_{name}_to_fixed']}" if name != "fixed" else ""),
                      flush=True)
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(json.dumps(out, indent=2))
        args.output.with_suffix(".md").write_text(render(out))
    return 0


def _commit() -> str | None:
    import subprocess

    try:
        return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, timeout=10).stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def render(out: dict) -> str:
    """The figures as a report: one table per pass, ratios against that pass's fixed."""
    llm = out["llm"]
    lines = [f"# scheme1 against fixed: LLM cost per question ({out['dataset']}, first "
             f"{out['questions']} test questions)", "",
             f"LLM **{llm['model']}** at `{llm['base_url']}`; commit `{out.get('commit')}`; pool "
             f"`{out['pool']}`; every call "
             "reached the server (LLM cache off). `bench/solve_cost.py` documents the passes.", ""]
    for mode, figures in out.items():
        if not isinstance(figures, dict) or "fixed" not in figures:
            continue
        prefix, cut = mode.split("/")
        lines += [f"## prefix cache {prefix.removeprefix('prefix_')}, loops {'cut' if cut == 'cut' else 'not cut'}", "",
                  "| variant | examples | prompt tokens | completion tokens | LLM s/q (features + generation) "
                  "| loops cut | right | LLM s / fixed |", "|---|---|---|---|---|---|---|---|"]
        for name, s in figures.items():
            if name.startswith("ratio_"):
                continue
            ratio = figures.get(f"ratio_{name}_to_fixed", {}).get("llm_seconds", 1.0)
            lines.append(f"| {name} | {s['examples']:.2f} | {s['prompt_tokens']:.0f} | "
                         f"{s.get('completion_tokens', 0):.0f} | {s['llm_s']:.2f} ({s['feature_s']:.2f} + "
                         f"{s['generation_s']:.2f}) | {s.get('cut', 0)} | {s['correct']}/{s['n']} | {ratio:.3f} |")
        lines.append("")
    lines += [f"- {note}" for note in out.get("notes", [])]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
