"""The benches' pure parts: intervals, resumable per-question results, data files, calibration
choice, tabletop trial lists."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.core.stats import bootstrap_interval, paired_difference_interval, wilson_interval
from app.evaluation.calibrate import pick_nearest
from app.evaluation.data import DataFileMissing, load_math_questions, load_pot_prompts
from app.evaluation.math import QuestionResult, ResultLog, compare, run_math_bench, summarise

DATA = Path(__file__).resolve().parents[2] / "data" / "bench"


def test_wilson_interval_matches_the_textbook_values():
    lo, hi = wilson_interval(8, 10)
    assert (round(lo, 3), round(hi, 3)) == (0.49, 0.943)
    lo, hi = wilson_interval(0, 20)
    assert lo == 0.0 and 0.16 < hi < 0.17  # not empty at zero successes
    assert wilson_interval(5, 5)[1] == 1.0


def test_bootstrap_interval_brackets_the_mean_and_is_reproducible():
    values = [1, 2, 3, 4, 5, 6, 7, 8]
    lo, hi = bootstrap_interval(values, seed=3)
    assert lo < 4.5 < hi
    assert bootstrap_interval(values, seed=3) == (lo, hi)
    assert paired_difference_interval([1, 1, 1], [0, 0, 0])[0] == 1.0


def _result(strategy: str, index: int, *, correct: bool, examples: int = 3, feat: float = 0.0) -> QuestionResult:
    return QuestionResult(strategy=strategy, index=index, correct=correct, crashed=not correct,
                          answer=1.0 if correct else None, gold=1.0, examples=examples,
                          prompt_tokens=100 * examples, completion_tokens=20, feature_calls=2 if feat else 0,
                          feature_seconds=feat, generation_seconds=1.0)


def test_interrupted_run_resumes_without_asking_again(tmp_path):
    from app.evaluation.data import MathQuestion

    questions = [MathQuestion(i, f"q{i}", 1.0) for i in range(3)]
    asked: list[tuple[int, str]] = []

    def solve(q, strategy):
        asked.append((q.index, strategy))
        if len(asked) == 4:
            raise KeyboardInterrupt  # the run stops half way
        return _result(strategy, q.index, correct=True)

    log = ResultLog(tmp_path / "results.jsonl")
    with pytest.raises(KeyboardInterrupt):
        run_math_bench(questions, ["fixed", "scheme1"], solve, log=log, use_abs=False)
    with (tmp_path / "results.jsonl").open("a") as fh:
        fh.write('{"strategy": "fixed", "ind')  # a line cut off by the interruption
    asked.clear()
    out = run_math_bench(questions, ["fixed", "scheme1"], lambda q, s: (asked.append((q.index, s)),
                         _result(s, q.index, correct=True))[1], log=log, use_abs=False)
    assert asked == [(1, "scheme1"), (2, "fixed"), (2, "scheme1")]
    assert [r.index for r in out["fixed"]] == [0, 1, 2]
    assert all(r.correct for r in out["scheme1"])


def test_score_uses_pot_comparison_and_a_crash_is_wrong(tmp_path):
    from app.evaluation.data import MathQuestion

    def solve(q, strategy):
        r = _result(strategy, q.index, correct=False)
        r.crashed, r.answer, r.gold = False, -5.0, 5.0
        return r

    out = run_math_bench([MathQuestion(0, "q", 5.0)], ["fixed"], solve,
                         log=ResultLog(tmp_path / "r.jsonl"), use_abs=True)
    assert out["fixed"][0].correct  # SVAMP: abs(ans)
    out = run_math_bench([MathQuestion(0, "q", 5.0)], ["fixed"], solve,
                         log=ResultLog(tmp_path / "r2.jsonl"), use_abs=False)
    assert not out["fixed"][0].correct


def test_summary_and_comparison():
    fixed = [_result("fixed", i, correct=i < 2, examples=7) for i in range(4)]
    scheme = [_result("scheme1", i, correct=i < 3, examples=3, feat=2.0) for i in range(4)]
    s = {"fixed": summarise(fixed), "scheme1": summarise(scheme)}
    assert s["fixed"]["accuracy"] == 0.5 and s["fixed"]["crash_rate"] == 0.5
    assert s["scheme1"]["llm_seconds"] == {"features": 2.0, "generation": 1.0, "total": 3.0}
    c = compare(s, "scheme1", "fixed")
    assert c["examples"] == round(3 / 7, 4) and c["llm_seconds"] == 3.0
    assert c["accuracy_difference"] == 0.25


def test_a_missing_data_file_names_the_file_and_its_source(tmp_path):
    with pytest.raises(DataFileMissing) as err:
        load_math_questions("svamp", tmp_path)
    assert "SVAMP.json" in err.value.message and "Program-of-Thoughts" in err.value.message
    with pytest.raises(DataFileMissing, match="run_gsm8k.py"):
        load_pot_prompts("gsm8k", tmp_path)


def test_gsm8k_leaves_out_pots_exemplars():
    questions = load_math_questions("gsm8k", DATA)
    rows = json.loads((DATA / "gsm8k" / "test_pot.json").read_text())
    assert [q.index for q in questions] == [3]  # 0, 1, 2 are PoT's prompts
    assert questions[0].question == rows[3]["question"].strip()
    svamp = load_math_questions("svamp", DATA, limit=2)
    assert len(svamp) == 2 and svamp[0].passage and svamp[0].gold == 51.0
    records, header = load_pot_prompts("svamp", DATA)
    assert header.startswith("Read the following") and records[0]["passage"]


def test_calibration_picks_the_grid_point_nearest_the_target():
    means = {(0.005, 0.3): 6.2, (0.05, 0.3): 3.4, (0.05, 0.1): 3.4, (0.1, 0.3): 1.0}
    assert pick_nearest(means, 3.26) == ((0.05, 0.3), 3.4)  # tie: the larger delta


def test_tabletop_trials_cover_every_instruction_of_the_split():
    from app.evaluation.tabletop import trial_specs
    from app.tabletop.tasks import UNSEEN_TEMPLATES

    specs = trial_specs("ua-ui", 2)
    assert len(specs) == 2 * len(UNSEEN_TEMPLATES) == 12
    assert {s["split"] for s in specs} == {"unseen"}
    assert trial_specs("sa-si", 1)[0]["split"] == "seen"
    assert [s["template"] for s in trial_specs("ua-ui", 1, instructions=["line"])] == ["line"]
    with pytest.raises(ValueError):
        trial_specs("ua-ui", 1, instructions=["pick_place"])


def test_strategy_order_runs_each_strategy_through_every_question_and_keeps_question_order(tmp_path):
    from app.evaluation.data import MathQuestion
    from app.evaluation.math import QuestionResult, ResultLog, run_math_bench

    calls = []

    def solve(q, s):
        calls.append((s, q.index))
        return QuestionResult(strategy=s, index=q.index, correct=False, crashed=False, answer=q.index,
                              gold=q.index, examples=1, prompt_tokens=1, completion_tokens=1,
                              feature_calls=0, feature_seconds=0.0, generation_seconds=0.0)

    questions = [MathQuestion(i, f"q{i}", float(i)) for i in range(3)]
    out = run_math_bench(questions, ["a", "b"], solve, log=ResultLog(tmp_path / "r.jsonl"),
                         use_abs=False, order="strategy")
    assert calls == [("a", 0), ("a", 1), ("a", 2), ("b", 0), ("b", 1), ("b", 2)]
    assert [r.index for r in out["b"]] == [0, 1, 2] and all(r.correct for r in out["a"])
    with pytest.raises(ValueError):
        run_math_bench(questions, ["a"], solve, log=ResultLog(tmp_path / "r.jsonl"), use_abs=False,
                       order="random")


def test_a_pool_file_reads_back_without_the_exporting_pools_ids(tmp_path):
    import json

    from app.evaluation.bench_pool import read_pool_file

    path = tmp_path / "pool.jsonl"
    path.write_text(json.dumps({"question": "q", "answer": "ans = 1", "origin": "augmented", "stage": 1,
                                "metadata": {"exported_id": 4, "exported_parent_id": 2, "source": "x"}})
                    + "\n\n")
    assert read_pool_file(path) == [{"question": "q", "answer": "ans = 1", "origin": "augmented",
                                     "stage": 1, "metadata": {"source": "x"}}]
    with pytest.raises(FileNotFoundError, match="pool.jsonl"):
        read_pool_file(tmp_path / "missing" / "pool.jsonl")


def test_tabletop_trials_run_strategy_by_strategy_skipping_done_ones():
    from app.evaluation.tabletop import pending

    specs = [{"template": "line", "seed": 0}, {"template": "line", "seed": 1}]
    todo = pending(specs, ["fixed", "scheme1"], {("fixed", "line", 1): object()})
    assert [(s, spec["seed"]) for s, spec in todo] == [("fixed", 0), ("scheme1", 0), ("scheme1", 1)]
