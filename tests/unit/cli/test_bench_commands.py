"""`exemplar bench math | tabletop | augment | table`, `tune` and `calibrate` check their options
and print; the work is app/evaluation's. Here the evaluation functions are replaced, so these
tests see what each command hands over and what it prints."""

from __future__ import annotations

import contextlib
from pathlib import Path
from types import SimpleNamespace

import pytest

from app.cli import main
from app.config import get_settings


@pytest.fixture
def no_services(monkeypatch, tmp_path):
    """`build_services` as a stand-in that holds only settings (its reports root in tmp)."""
    monkeypatch.setenv("EXEMPLAR_REPORTS_DIR", str(tmp_path / "reports"))
    get_settings.cache_clear()
    built = []

    @contextlib.contextmanager
    def build_services(settings=None):
        services = SimpleNamespace(settings=settings or get_settings())
        built.append(services)
        yield services

    monkeypatch.setattr("app.services.build_services", build_services)
    yield built
    get_settings.cache_clear()


def _capture(monkeypatch, target: str, returns):
    calls = []

    def fake(services, options, **kwargs):
        calls.append(options)
        return returns

    monkeypatch.setattr(target, fake)
    return calls


MATH_RESULT = {"conclusion": "**Use `fixed`** here.", "questions": 1, "summary": {}, "meta": {
    "dataset": "svamp", "llm": {"model": "m"}, "settings": {"prefix_cache": "on"}, "commit": "c",
    "date": "d", "pool": "bench-svamp", "pool_examples": 3}}


def test_bench_math_hands_its_options_over_and_prints_the_report_head(no_services, monkeypatch, capsys):
    from app.evaluation.bench_math import MathBenchRun

    calls = _capture(monkeypatch, "app.evaluation.bench_math.run_bench_math",
                     MathBenchRun(MATH_RESULT, Path("/r/math/m/x")))
    assert main(["bench", "math", "--dataset", "gsm8k", "--limit", "3", "--strategy",
                 "fixed,scheme1-nollm,fixed", "--samples", "3", "--augment-stages", "1,2",
                 "--prefix-cache", "off", "--order", "strategy", "--allow-dirty"]) == 0
    (options,) = calls
    assert options.dataset == "gsm8k" and options.limit == 3 and options.samples == 3
    assert list(options.strategies) == ["fixed", "scheme1-nollm"]
    assert list(options.augment_stages) == [1, 2] and options.prefix_cache == "off"
    assert options.order == "strategy" and options.reports is None and options.commit
    out = capsys.readouterr().out
    assert out.startswith("**Use `fixed`** here.\n") and "## Settings" not in out
    assert out.endswith("\nreport: /r/math/m/x/report.md\n")


@pytest.mark.parametrize("args, option", [
    (["--dataset", "mnist"], "--dataset"),
    (["--strategy", "fixed,best"], "--strategy"),
    (["--order", "random"], "--order"),
    (["--prefix-cache", "maybe"], "--prefix-cache"),
    (["--samples", "2", "--temperature", "0"], "--temperature"),
])
def test_bench_math_refuses_bad_options_before_it_starts(no_services, args, option, capsys):
    assert main(["bench", "math", "--allow-dirty", *args]) == 2
    assert option in capsys.readouterr().err
    assert not no_services


def test_bench_tabletop_checks_the_instructions_and_sizes_the_worker(no_services, monkeypatch, capsys):
    from app.evaluation.bench_tabletop import TabletopBenchRun

    result = {"conclusion": "", "summary": {}, "meta": {
        "split": "ua-ui", "trials_per_instruction": 1, "llm": {"model": "m"}, "commit": "c",
        "date": "d", "pool": "bench-tabletop", "pool_examples": 13, "settings": {}}}
    calls = _capture(monkeypatch, "app.evaluation.bench_tabletop.run_bench_tabletop",
                     TabletopBenchRun(result, Path("/r/tabletop/m/x")))
    assert main(["bench", "tabletop", "--instructions", "SI1", "--allow-dirty"]) == 2
    assert "--instructions" in capsys.readouterr().err and not calls
    assert main(["bench", "tabletop", "--trials", "2", "--instructions", "UI6", "--workers", "3",
                 "--strategy", "scheme1", "--allow-dirty"]) == 0
    (options,) = calls
    assert options.templates == ["line"] and options.instructions == "UI6"
    assert len(options.specs()) == 2 and list(options.strategies) == ["scheme1"]
    assert no_services[-1].settings.worker.concurrency == 3
    assert capsys.readouterr().out.endswith("\nreport: /r/tabletop/m/x/report.md\n")


def test_bench_table_reads_the_reports_root_from_settings(no_services, tmp_path, capsys):
    import json

    root = tmp_path / "reports"
    run = root / "math" / "m" / "accuracy-x"
    run.mkdir(parents=True)
    (run / "result.json").write_text(json.dumps({
        "bench": "math", "questions": 2, "summary": {}, "paired": {}, "conclusion": "ok",
        "meta": {"dataset": "svamp"}}))
    assert main(["bench", "table"]) == 0
    assert "math svamp, 2 questions" in capsys.readouterr().out


def test_tune_hands_its_options_over_and_prints_the_history(no_services, monkeypatch, capsys):
    from app.evaluation.tune import TuneReport

    best = {"weights": {"relevance": 0.5, "concept": 0.1, "complexity": 0.2, "similarity": 0.3},
            "epsilon": 0.01, "delta": 0.3}
    report = TuneReport("select-p", 0.5, best, 1, [{"trial": 0, "value": 0.5, **best}],
                        saved=False)
    calls = _capture(monkeypatch, "app.evaluation.tune.run_tune", report)
    assert main(["tune", "--pool", "p", "--n", "5", "--trials", "1", "--no-save", "--abs"]) == 0
    (options,) = calls
    assert options.pool == "p" and options.n == 5 and not options.save and options.use_abs
    out = capsys.readouterr().out
    assert "history of study select-p (1 trials)" in out and out.endswith("not stored (--no-save)\n")


def test_calibrate_names_the_pool_option_for_a_pool_of_another_domain(no_services, monkeypatch, capsys):
    from app.evaluation.calibrate import NotAMathPool

    def refuse(services, pool, **kwargs):
        raise NotAMathPool(f"pool {pool} is a tabletop pool; calibration answers math train questions")

    monkeypatch.setattr("app.evaluation.calibrate.calibrate_math_pool", refuse)
    assert main(["calibrate", "--pool", "robot", "--allow-dirty"]) == 2
    err = capsys.readouterr().err
    assert "--pool" in err and "tabletop pool" in err
