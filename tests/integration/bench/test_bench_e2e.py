"""Each bench end to end on a tiny slice, the way a user runs it: the CLI, the real embedded LLM,
the sandbox and simulator, a fresh SQLite database and the small data files in tests/data/bench
(2 SVAMP questions, 3 PoT prompts, 6 GSM8K train questions; one tabletop trial)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.cli import main
from app.config import get_settings

DATA = Path(__file__).resolve().parents[2] / "data" / "bench"


@pytest.fixture
def bench_env(embedded_llm_env, tmp_path, monkeypatch):
    monkeypatch.setenv("EXEMPLAR_DATABASE_URL", f"sqlite:///{tmp_path / 'bench.db'}")
    monkeypatch.setenv("EXEMPLAR_DATA_DIR", str(DATA))
    get_settings.cache_clear()
    yield tmp_path
    get_settings.cache_clear()


def _llm_misses(db: Path) -> int:
    import sqlite3

    with sqlite3.connect(db) as conn:
        return conn.execute("select count(*) from llm_calls where cached = 0 and role != "
                            "'bench.flush'").fetchone()[0]


def _only_dir(root: Path) -> Path:
    found = [p.parent for p in root.rglob("report.md")]
    assert len(found) == 1, found
    return found[0]


def test_bench_math_writes_a_report_and_a_rerun_costs_nothing(bench_env, capsys):
    reports = bench_env / "reports"
    args = ["bench", "math", "--dataset", "svamp", "--limit", "2", "--strategy", "fixed,auto,scheme1",
            "--no-augment", "--calibration-questions", "2", "--reports", str(reports), "--allow-dirty"]
    assert main(args) == 0
    found = sorted(p.parent for p in reports.rglob("report.md"))
    calibration_dir = next(p for p in found if p.name.startswith("calibration-"))
    out = next(p for p in found if p != calibration_dir)
    assert out.parts[-3:-1] == ("math", get_settings().llm.model or out.parts[-2])
    result = json.loads((out / "result.json").read_text())
    assert set(result["summary"]) == {"fixed", "auto", "scheme1"}
    fixed, auto = result["summary"]["fixed"], result["summary"]["auto"]
    assert fixed["questions"] == auto["questions"] == 2
    assert fixed["examples"]["mean"] == 3.0 and fixed["feature_calls_per_question"] == 0
    # 2 dev questions cannot show anything cheaper is not worse: auto keeps fixed, and says so
    chosen = result["meta"]["auto"]
    assert chosen["setting"] == "fixed" and "too few for a paired test" in chosen["why"]
    assert auto["examples"]["mean"] == 3.0
    calibration = json.loads((calibration_dir / "result.json").read_text())
    # fixed answered first; with too few right, the rest of the grid could not change the choice
    assert calibration["choice"]["chosen"] == "fixed" and list(calibration["settings"]) == ["fixed"]
    assert "were not run" in chosen["why"]
    assert len((calibration_dir / "results.jsonl").read_text().splitlines()) == 2
    assert set(result["paired"]) == {"auto", "scheme1"}
    assert result["paired"]["auto"]["difference_points"] == 0.0 and result["paired"]["auto"]["mcnemar_p"] == 1.0
    report_md = (out / "report.md").read_text()
    assert report_md.startswith("**Use `") and "McNemar" in report_md and "/work/" not in report_md
    lo, hi = fixed["accuracy_ci95"]
    assert 0 <= lo <= fixed["accuracy"] <= hi <= 1
    assert result["meta"]["commit"] and result["meta"]["llm"]["model"]
    assert "base_url" not in result["meta"]["llm"]
    for name in ("report.md", "accuracy_vs_tokens.png", "seconds_by_step.png", "pool.jsonl"):
        assert (out / name).stat().st_size > 0, name
    assert len((out / "pool.jsonl").read_text().splitlines()) == 3
    lines = (out / "results.jsonl").read_text().splitlines()
    assert len(lines) == 6

    misses = _llm_misses(bench_env / "bench.db")
    assert main(args + ["--order", "strategy"]) == 0  # resumes: every answer is in results.jsonl
    assert len((out / "results.jsonl").read_text().splitlines()) == 6
    assert _llm_misses(bench_env / "bench.db") == misses
    assert "| scheme1 |" in capsys.readouterr().out

    # bench/solve_cost.py on the pool this run calibrated: scheme1 against fixed, the loop cut
    # off and on, each call reaching the server
    figures = bench_env / "solve_cost.json"
    solve_cost = _bench_script("solve_cost")
    assert solve_cost.main(["--pool", "bench-svamp", "--questions", "1", "--output", str(figures),
                            "--modes", "prefix_off/plain,prefix_off/cut"]) == 0
    cost = json.loads(figures.read_text())
    assert cost["llm"]["cut_loops"] in (True, False) and cost["questions"] == 1
    for mode in ("prefix_off/plain", "prefix_off/cut"):
        fixed, scheme1 = cost[mode]["fixed"], cost[mode]["scheme1"]
        assert fixed["examples"] == 3 and 1 <= scheme1["examples"] <= 3
        assert fixed["llm_s"] > 0 and scheme1["generation_s"] > 0 and fixed["feature_s"] == 0
        assert cost[mode]["ratio_scheme1_to_fixed"]["examples"] == pytest.approx(scheme1["examples"] / 3, abs=1e-3)
    assert _llm_misses(bench_env / "bench.db") > misses  # the LLM cache was not used


def _bench_script(name: str):
    import importlib.util

    path = Path(__file__).resolve().parents[3] / "bench" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"bench_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_bench_math_names_a_missing_data_file(bench_env, monkeypatch, capsys):
    monkeypatch.setenv("EXEMPLAR_DATA_DIR", str(bench_env / "nothing-here"))
    get_settings.cache_clear()
    assert main(["bench", "math", "--dataset", "gsm8k", "--limit", "1", "--allow-dirty",
                 "--reports", str(bench_env / "reports")]) == 1
    err = capsys.readouterr().err
    assert "test_pot.json" in err and "Program-of-Thoughts" in err


def test_bench_tabletop_runs_a_trial_as_a_solve_job(bench_env, capsys):
    reports = bench_env / "reports"
    assert main(["bench", "tabletop", "--split", "ua-ui", "--trials", "1", "--instructions", "UI6",
                 "--strategy", "scheme1", "--no-augment", "--reports", str(reports),
                 "--allow-dirty"]) == 0
    out = _only_dir(reports)
    trials = [json.loads(l) for l in (out / "trials.jsonl").read_text().splitlines()]
    done = [t for t in trials if t["kind"] == "trial"]
    assert len(done) == 1 and done[0]["status"] == "succeeded" and done[0]["template"] == "line"
    assert 1 <= done[0]["examples"] <= 13 and done[0]["prompt_tokens"] > 0
    result = json.loads((out / "result.json").read_text())
    overall = result["summary"]["scheme1"]["overall"]
    assert overall["trials"] == 1 and set(result["summary"]["scheme1"]["by_instruction"]) == {"line"}
    assert (out / "success_by_instruction.png").stat().st_size > 0
    assert len((out / "pool.jsonl").read_text().splitlines()) == 13


def test_bench_augment_writes_table_2_in_the_report_format(bench_env, capsys):
    reports = bench_env / "reports"
    assert main(["bench", "augment", "--limit", "1", "--iterations", "1", "--retries", "0",
                 "--out", str(reports / "not" / "made" / "yet")]) == 0
    out = _only_dir(reports)
    assert out == reports / "not" / "made" / "yet"
    result = json.loads((out / "result.json").read_text())
    assert result["bench"] == "augment" and result["questions"] == 1
    assert set(result["accuracy"]["baseline"]) == {"pot-svamp-1", "pot-svamp-2", "pot-svamp-3"}
    assert result["meta"]["llm"]["model"] and result["meta"]["commit"]
    assert "Table 2" in (out / "report.md").read_text()
    assert (out / "accuracy_by_seed.png").stat().st_size > 0
