"""The benches as a user runs them, on the fast tier: the CLI in this process, a fresh SQLite
file, the real sandbox and simulator, the scripted OpenAI-compatible server as the LLM (every
program `ans = 2`) and the fake /v1/embeddings server as the encoder, on the small data files in
tests/data/bench. No `--reports`: the benches write under EXEMPLAR_REPORTS_DIR and `bench table`
reads it back (one reports root). test_bench_e2e.py runs them with the real model."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app.cli import main
from app.config import get_settings
from tests.embedding_fixtures import FakeEmbeddingsServer

DATA = Path(__file__).resolve().parents[2] / "data" / "bench"
PROGRAM = "a = 1\nans = a + 1"


@pytest.fixture
def bench_env(fake_llm_server, tmp_path, monkeypatch):
    from app.embedders.loading import default_model_path

    # The encoder's name is the bundled model's directory: `upgrade` sizes a pgvector column
    # from the configured model's files, whatever endpoint serves it.
    model = default_model_path()
    encoder = FakeEmbeddingsServer(dim=384, model=model)
    fake_llm_server.default = ("text", PROGRAM)
    for name, value in {"DATABASE_URL": f"sqlite:///{tmp_path / 'bench.db'}",
                        "DATA_DIR": str(DATA), "REPORTS_DIR": str(tmp_path / "reports"),
                        "LLM_BASE_URL": fake_llm_server.base_url, "LLM_MODEL": "fake-model",
                        "EMBEDDING_BASE_URL": encoder.base_url,
                        "EMBEDDING_MODEL": model}.items():
        monkeypatch.setenv(f"EXEMPLAR_{name}", value)
    get_settings.cache_clear()
    yield tmp_path
    get_settings.cache_clear()
    encoder.close()


def _reports(root: Path) -> list[Path]:
    return sorted(p.parent for p in root.rglob("report.md"))


def test_bench_math_calibrate_and_table_share_the_reports_root(bench_env, capsys):
    root = bench_env / "reports"
    args = ["bench", "math", "--dataset", "svamp", "--limit", "2", "--strategy", "fixed,auto,scheme1",
            "--no-augment", "--calibration-questions", "2", "--allow-dirty"]
    assert main(args) == 0
    out = capsys.readouterr().out
    run, calibration = _reports(root)  # <date>-svamp-... sorts before calibration-...
    assert calibration == root / "math" / "fake-model" / "calibration-bench-svamp-n2"
    assert run.parent == root / "math" / "fake-model" and run.name.endswith("-svamp-limit2-oneshot")
    assert out.endswith(f"\nreport: {run / 'report.md'}\n") and "## Settings" not in out
    result = json.loads((run / "result.json").read_text())
    assert set(result["summary"]) == {"fixed", "auto", "scheme1"}
    assert result["summary"]["fixed"]["questions"] == 2 and result["questions"] == 2
    settings = result["meta"]["settings"]
    assert settings["program_timeout_s"] == 5.0 and settings["scoring"] == "PoT (abs for SVAMP)"
    assert settings["decoding"] == "greedy (temperature 0), stop at a blank line, 256 tokens"
    assert result["meta"]["auto"]["report"] == f"../{calibration.name}/report.md"
    assert len((run / "results.jsonl").read_text().splitlines()) == 6

    assert main(args) == 0  # resumes: nothing more to answer
    assert len((run / "results.jsonl").read_text().splitlines()) == 6
    capsys.readouterr()

    assert main(["calibrate", "--pool", "bench-svamp", "--questions", "2", "--allow-dirty"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[-1].startswith("auto for bench-svamp: fixed: ")
    assert f"report {calibration / 'report.md'}" in out  # the same default directory as the bench's

    assert main(["bench", "table", "--glob", "*-oneshot"]) == 0
    table = capsys.readouterr().out
    assert "| math svamp, 2 questions | one shot | fixed |" in table
    assert "`auto` for pool `bench-svamp`: `fixed`" in table


def test_calibrate_refuses_a_pool_that_is_not_math(bench_env, capsys):
    assert main(["migrate"]) == 0 and main(["seed"]) == 0
    capsys.readouterr()
    assert main(["calibrate", "--pool", "tabletop", "--allow-dirty"]) == 2
    assert "is a tabletop pool" in capsys.readouterr().err


def test_bench_tabletop_runs_its_trials_as_solve_jobs(bench_env, capsys):
    assert main(["bench", "tabletop", "--trials", "1", "--instructions", "UI6", "--strategy",
                 "fixed,scheme1", "--no-augment", "--allow-dirty"]) == 0
    (run,) = _reports(bench_env / "reports")
    assert run.parent == bench_env / "reports" / "tabletop" / "fake-model"
    result = json.loads((run / "result.json").read_text())
    assert {s: r["overall"]["trials"] for s, r in result["summary"].items()} == {"fixed": 1, "scheme1": 1}
    assert set(result["paired"]) == {"scheme1"}
    trials = [json.loads(line) for line in (run / "trials.jsonl").read_text().splitlines()]
    assert sorted(t["kind"] for t in trials) == ["queued", "queued", "trial", "trial"]
    assert capsys.readouterr().out.endswith(f"\nreport: {run / 'report.md'}\n")


def test_bench_augment_writes_table_2_under_the_reports_root(bench_env, capsys):
    figures = bench_env / "figures.json"
    assert main(["bench", "augment", "--limit", "1", "--iterations", "1", "--retries", "0",
                 "--output", str(figures)]) == 0
    (run,) = _reports(bench_env / "reports")
    assert run.parent == bench_env / "reports" / "augment" / "fake-model"
    result = json.loads((run / "result.json").read_text())
    assert result["bench"] == "augment" and result["questions"] == 1
    assert result["meta"]["settings"]["decoding"] == (
        "greedy two-shot PoT, stop at a blank line, 256 tokens")
    assert set(json.loads(figures.read_text())) == {
        "questions", "accuracy", "accepted", "attempts", "augmentation_llm_calls", "examples"}
    assert capsys.readouterr().out.startswith("Table 2 (SVAMP, 1 questions")
