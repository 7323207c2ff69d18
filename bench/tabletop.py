"""Tabletop simulator speed: one pick-and-place, a scene reset against a reload, and the
simulation of the 120 UA-UI trials (6 unseen templates x 20 seeds, unseen attributes) with the
hand-written correct programs (no LLM, no renders).

    .venv/bin/python bench/tabletop.py               # all three
    .venv/bin/python bench/tabletop.py --trials 0    # skip the 120 trials
    .venv/bin/python bench/tabletop.py --workers 2   # also the trials on 2 processes

Goals (issue 5): <= 0.4 s a pick-and-place, <= 20 ms a reset.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import argparse  # noqa: E402
import multiprocessing  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

from app.tabletop.runner import get_env, run_episode  # noqa: E402
from app.tabletop.tasks import UNSEEN_TEMPLATES, fill_program, make_task  # noqa: E402

PROGRAMS = ROOT / "tests" / "data" / "tabletop_programs"
SCENE = [{"name": "red block", "position": [0.0, -0.4]},
         {"name": "green block", "position": [-0.15, -0.6]},
         {"name": "blue block", "position": [0.15, -0.45]},
         {"name": "yellow block", "position": [-0.12, -0.35]},
         {"name": "blue bowl", "position": [0.15, -0.65]},
         {"name": "red bowl", "position": [-0.05, -0.7]},
         {"name": "green bowl", "position": [0.12, -0.3]}]


def bench_pick_place(repeats: int) -> float:
    env = get_env()
    env.set_scene(SCENE)
    times = []
    for i in range(repeats):
        env.reset()
        start = time.perf_counter()
        env.pick_place(env.object_xy("red block"), env.object_xy("blue bowl"))
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def bench_reset(repeats: int) -> tuple[float, float]:
    env = get_env()
    env.set_scene(SCENE)
    env.pick_place(env.object_xy("red block"), env.object_xy("blue bowl"))
    start = time.perf_counter()
    for _ in range(repeats):
        env.reset()
    reset_s = (time.perf_counter() - start) / repeats
    reloads = max(1, repeats // 100)
    start = time.perf_counter()
    for _ in range(reloads):
        env.reload()
    reload_s = (time.perf_counter() - start) / reloads
    return reset_s, reload_s


def trial_specs(n_seeds: int) -> list[tuple[str, int]]:
    return [(tid, seed) for tid in UNSEEN_TEMPLATES for seed in range(n_seeds)]


def run_trial(spec: tuple[str, int]) -> bool:
    tid, seed = spec
    task = make_task(tid, seed=seed, split="unseen")
    code = fill_program((PROGRAMS / f"{tid}.py").read_text(), task)
    return bool(run_episode(code, task=task, render_images=False)["success"])


def bench_trials(n_seeds: int, workers: int) -> tuple[float, int, int]:
    specs = trial_specs(n_seeds)
    start = time.perf_counter()
    if workers <= 1:
        results = [run_trial(s) for s in specs]
    else:
        with multiprocessing.get_context("fork").Pool(workers) as pool:
            results = pool.map(run_trial, specs, chunksize=1)
    return time.perf_counter() - start, sum(results), len(specs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5, help="pick-and-places to time")
    parser.add_argument("--trials", type=int, default=20, help="seeds per unseen template")
    parser.add_argument("--workers", type=int, default=1, help="processes for the trials")
    args = parser.parse_args()

    get_env()  # build once, outside the timings
    pick_place_s = bench_pick_place(args.repeats)
    print(f"pick-and-place: {pick_place_s:.3f} s (median of {args.repeats}; goal <= 0.4 s)")
    reset_s, reload_s = bench_reset(1000)
    print(f"scene reset (restoreState): {reset_s * 1e3:.3f} ms; reload (resetSimulation + "
          f"rebuild): {reload_s * 1e3:.1f} ms; reload/reset = {reload_s / reset_s:.0f}x "
          f"(goal <= 20 ms a reset)")
    if args.trials:
        wall, ok, n = bench_trials(args.trials, 1)
        print(f"UA-UI trials, simulation only: {n} trials in {wall:.1f} s "
              f"({wall / n:.2f} s a trial), {ok}/{n} succeeded with the correct programs")
        if args.workers > 1:
            wall_n, ok_n, _ = bench_trials(args.trials, args.workers)
            print(f"  on {args.workers} processes: {wall_n:.1f} s, speed-up {wall / wall_n:.2f}x "
                  f"over one ({ok_n}/{n} succeeded)")


if __name__ == "__main__":
    main()
