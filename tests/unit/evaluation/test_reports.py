"""Reports a reader can act on: a dirty tree is refused unless allowed, no machine paths, the
conclusion names the strategy with its paired figure, the README table reads the reports."""

from __future__ import annotations

import json
import subprocess

import pytest

from app.evaluation import report
from app.evaluation.math import QuestionResult, conclusion, paired_against, summarise


def _git(root, *args):
    subprocess.run(["git", *args], cwd=root, check=True, capture_output=True,
                   env={"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
                        "GIT_COMMITTER_EMAIL": "t@t", "PATH": "/usr/bin:/bin"})


def test_a_dirty_tree_is_refused_unless_allowed_and_an_export_names_its_commit(tmp_path):
    repo = tmp_path / "repo"
    repo.mkdir()
    _git(repo, "init", "-q")
    (repo / "a.txt").write_text("1")
    _git(repo, "add", "a.txt")
    _git(repo, "commit", "-qm", "one")
    sha = report.report_commit(False, repo)
    assert len(sha) == 12 and "+dirty" not in sha
    (repo / "a.txt").write_text("2")
    with pytest.raises(report.DirtyTree, match="--allow-dirty"):
        report.report_commit(False, repo)
    assert report.report_commit(True, repo) == sha + "+dirty"
    export = repo / "var" / "run-x"  # inside a dirty checkout, as the bench script puts it
    export.mkdir(parents=True)
    (export / ".commit").write_text(sha + "\n")
    assert report.report_commit(False, export) == sha


def test_llm_description_and_paths_carry_no_machine_details(tmp_path):
    described = report.portable_llm({"model": "m", "base_url": "http://127.0.0.1:8931/v1", "cut_loops": True})
    assert "base_url" not in described and "8931" not in json.dumps(described)
    assert described["server"].startswith("loopback")
    assert report.relative(tmp_path / "proj" / "reports" / "x.jsonl", tmp_path / "proj") == "reports/x.jsonl"
    assert not report.relative("/abs/elsewhere/data/pool.jsonl", tmp_path).startswith("/")


def _rows(strategy, right):
    return [QuestionResult(strategy, i, ok, False, 1.0, 1.0, 3, 300, 50, 0, 0.0, 2.0, total_tokens=350)
            for i, ok in enumerate(right)]


def test_the_conclusion_keeps_fixed_when_the_other_is_worse_and_says_by_how_much(tmp_path):
    results = {"fixed": _rows("fixed", [i < 30 for i in range(100)]),
               "auto": _rows("auto", [i < 10 for i in range(100)])}
    summary = {k: summarise(v) for k, v in results.items()}
    paired = paired_against(results, "fixed")
    assert paired["auto"]["verdict"] == "worse" and paired["auto"]["difference_points"] == -20.0
    line = conclusion(summary, paired, baseline="fixed", pool="p", model="m")
    assert line.startswith("**Use `fixed`**") and "-20.0 points" in line and "McNemar p" in line

    better = {"fixed": results["fixed"], "auto": _rows("auto", [i < 50 for i in range(100)])}
    paired = paired_against(better, "fixed")
    line = conclusion({k: summarise(v) for k, v in better.items()}, paired, baseline="fixed",
                      pool="p", model="m")
    assert line.startswith("**Use `auto`**") and "+20.0 points" in line and "1.00x its tokens" in line

    path = tmp_path / "reports" / "math" / "m" / "accuracy-x"
    result = {"bench": "math", "questions": 100, "summary": {k: summarise(v) for k, v in better.items()},
              "paired": paired, "conclusion": line, "recommended": "auto", "partial": None,
              "meta": {"dataset": "svamp", "protocol": {"name": "retries=2"}, "pool": "p",
                       "pool_examples": 3, "llm": {"model": "m", "server": "loopback", "cut_loops": True},
                       "commit": "abc", "date": "d", "settings": {"prefix_cache": "on"}}}
    report.write_math_report(path, result)
    md = (path / "report.md").read_text()
    assert md.splitlines()[0] == line and "+20.0 points" in md and "retries=2" in md
    assert (path / "accuracy_vs_tokens.png").stat().st_size > 0
    table = report.results_table(tmp_path / "reports")
    assert "| math svamp, 100 questions | retries=2 | fixed | 30.0 %" in table
    assert "+20.0 points" in table and "reports/math/m/accuracy-x/report.md" in table


def test_too_few_right_answers_for_the_test_keeps_fixed_however_cheap_the_other():
    results = {"fixed": _rows("fixed", [i < 4 for i in range(100)]),
               "cheap": [QuestionResult("cheap", i, i < 4, False, 1.0, 1.0, 2, 100, 50, 0, 0.0, 1.0,
                                        total_tokens=150) for i in range(100)]}
    summary = {k: summarise(v) for k, v in results.items()}
    paired = paired_against(results, "fixed")
    assert paired["cheap"]["verdict"] == "not worse" and paired["cheap"]["tokens_ratio"] < 0.5
    line = conclusion(summary, paired, baseline="fixed", pool="p", model="m")
    assert line.startswith("**Use `fixed`**") and "only 4 of 100 questions right" in line


def test_results_table_passes_over_calibrations_and_rewrites_links_for_the_checkout(tmp_path):
    import json

    from app.evaluation.report import results_table

    root = tmp_path / "reports"
    run = root / "math" / "m" / "accuracy-svamp-oneshot"
    cal = root / "math" / "m" / "calibration-bench-svamp-n100"
    run.mkdir(parents=True)
    cal.mkdir(parents=True)
    row = {"accuracy": 0.1, "accuracy_ci95": [0.05, 0.2], "tokens_per_question": 800,
           "llm_seconds": {"total": 3.0}}
    (run / "result.json").write_text(json.dumps({
        "bench": "math", "meta": {"dataset": "svamp"}, "questions": 100,
        "summary": {"fixed": row, "auto": row}, "paired": {},
        "conclusion": "Use fixed ([calibration](../calibration-bench-svamp-n100/report.md))."}))
    (cal / "result.json").write_text(json.dumps({
        "pool": "bench-svamp", "choice": {"chosen": "fixed", "why": "too few right"}}))
    table = results_table(root, glob="*")
    assert table.count("| math svamp, 100 questions |") == 1
    assert "([calibration](reports/math/m/calibration-bench-svamp-n100/report.md))." in table
    assert "`auto` for pool `bench-svamp`: `fixed`" in table
