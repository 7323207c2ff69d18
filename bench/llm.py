"""LLM speed: prompt tokens/s, generated tokens/s and latency of a 9-example PoT prompt versus
a 3-example one, on the configured LLM (by default the embedded Gemma 3 270M).

    .venv/bin/python bench/llm.py [--questions 4] [--max-tokens 256]

For each of N GSM8K test questions (not among the 9 PoT examples) and each prompt size:
  prompt rate     a call with max_tokens=1 on a prompt no earlier call shares a prefix with
                  (a unique first line), so the server evaluates all of it: prompt_tokens / time
  generation rate the same prompt again with the full max_tokens: its prompt is now held by
                  the server (llama.cpp keeps the last prompt's tokens), so the time is generation
  cold latency    a full call on a fresh prompt, end to end: what a call costs when the
                  selected examples differ from the previous call's (the selection case)
  warm latency    9 examples only: consecutive questions behind the same fixed 9-example prefix,
                  which llama.cpp reuses (the fixed-prompt PoT baseline at its best)
The ratios at the end are the 3-example figures against the 9-example baseline of this run.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
import uuid
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from app.config import get_settings  # noqa: E402
from app.core import pot  # noqa: E402
from app.llm import LLM, LLMProvider, MemoryLLMStore, prompts  # noqa: E402

DATA = get_settings().paths.data_dir
# test_pot.json indices of the 9 PoT examples (see shared/data/README.md): never benchmark on them
PROMPT_INDICES = {0, 1, 2, 4, 5, 12, 19, 97, 1001}
THREE_OF_NINE = (0, 3, 6)


def load(data_dir: Path, n_questions: int) -> tuple[list[dict], list[str]]:
    lines = (data_dir / "pot" / "gsm8k_prompts.jsonl").read_text().splitlines()
    examples = [json.loads(line) for line in lines if line.strip()]
    tests = json.loads((data_dir / "gsm8k" / "test_pot.json").read_text())
    questions = [t["question"] for i, t in enumerate(tests) if i not in PROMPT_INDICES][:n_questions]
    return examples, questions


def timed(llm: LLM, prompt: str, max_tokens: int, stop: list[str]):
    started = time.perf_counter()
    done = llm.complete(prompt, role="bench", stop=stop, max_tokens=max_tokens, cache=False, tag="bench-llm")
    return done, time.perf_counter() - started


def measure(llm: LLM, shots: list[dict], questions: list[str], max_tokens: int) -> dict:
    tpl = prompts.load("code_pot")
    p_rates, g_rates, latencies, p_tokens, c_tokens = [], [], [], [], []
    for question in questions:
        body = tpl.render(shots, {"question": question})
        fresh = f"# {uuid.uuid4().hex}\n" + body.text
        one, t_prompt = timed(llm, fresh, 1, body.stop)
        p_rates.append(one.usage.prompt_tokens / t_prompt)
        full, t_gen = timed(llm, fresh, max_tokens, body.stop)
        if full.usage.completion_tokens > 1:
            g_rates.append(full.usage.completion_tokens / t_gen)
        cold, t_cold = timed(llm, f"# {uuid.uuid4().hex}\n" + body.text, max_tokens, body.stop)
        latencies.append(t_cold)
        print(f"  {len(shots)} examples: prompt {one.usage.prompt_tokens} tok in {t_prompt:.1f}s, "
              f"{full.usage.completion_tokens} generated in {t_gen:.1f}s, cold call {t_cold:.1f}s",
              file=sys.stderr, flush=True)  # fmt: skip
        p_tokens.append(cold.usage.prompt_tokens)
        c_tokens.append(cold.usage.completion_tokens)
    return {
        "prompt_tokens": statistics.mean(p_tokens),
        "completion_tokens": statistics.mean(c_tokens),
        "prompt_tok_s": statistics.median(p_rates),
        "gen_tok_s": statistics.median(g_rates) if g_rates else float("nan"),
        "latency_s": statistics.mean(latencies),
    }


def warm_latency(llm: LLM, shots: list[dict], questions: list[str], max_tokens: int) -> float:
    tpl = prompts.load("code_pot")
    first = tpl.render(shots, {"question": "How many legs do 3 cats have?"})
    timed(llm, first.text, 1, first.stop)  # put the shared prefix in the server's context
    times = []
    for question in questions:
        body = tpl.render(shots, {"question": question})
        times.append(timed(llm, body.text, max_tokens, body.stop)[1])
    return statistics.mean(times)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--questions", type=int, default=4, help="GSM8K test questions per prompt size")
    parser.add_argument("--max-tokens", type=int, default=pot.MAX_TOKENS)
    parser.add_argument("--data", type=Path, default=DATA, help="the shared data folder")
    parser.add_argument("--timeout-s", type=float, default=900.0, help="budget of one call")
    args = parser.parse_args()
    examples, questions = load(args.data, args.questions)
    nine = examples[:9]
    three = [examples[i] for i in THREE_OF_NINE]

    # A cold 9-example call on a loaded 2-core machine can take minutes: give calls room.
    settings = get_settings().override(llm={"timeout_s": args.timeout_s})
    started = time.perf_counter()
    load_before = os.getloadavg()[0]
    with LLMProvider(settings.llm, store=MemoryLLMStore()) as provider:
        llm = provider.get()
        print(f"LLM: {llm.model} at {provider.endpoint} (ready in {time.perf_counter() - started:.1f}s)")
        print(f"{len(questions)} GSM8K test questions, code_pot template, greedy, max_tokens {args.max_tokens}\n")
        timed(llm, "Question: 1 + 1?\n# Python code, return ans\n", 8, ["\n\n"])  # warm-up
        r9 = measure(llm, nine, questions, args.max_tokens)
        r3 = measure(llm, three, questions, args.max_tokens)
        w9 = warm_latency(llm, nine, questions, args.max_tokens)

    print(f"machine load average (1 min): {load_before:.1f} at start, {os.getloadavg()[0]:.1f} at end "
          f"on {os.cpu_count()} cores\n")
    print(f"{'prompt':<12}{'prompt tok':>11}{'gen tok':>9}{'prompt tok/s':>14}{'gen tok/s':>11}{'latency s':>11}")
    for name, r in (("9 examples", r9), ("3 examples", r3)):
        print(f"{name:<12}{r['prompt_tokens']:>11.0f}{r['completion_tokens']:>9.1f}{r['prompt_tok_s']:>14.1f}"
              f"{r['gen_tok_s']:>11.1f}{r['latency_s']:>11.2f}")  # fmt: skip
    print(f"{'9, warm':<12}{'':>11}{'':>9}{'':>14}{'':>11}{w9:>11.2f}   (shared 9-example prefix kept by the server)")
    print()
    print(f"prompt tokens   3/9 = {r3['prompt_tokens'] / r9['prompt_tokens']:.2f}")
    print(f"latency (cold)  3/9 = {r3['latency_s'] / r9['latency_s']:.2f}")
    print(f"latency 3 cold / 9 warm = {r3['latency_s'] / w9:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
