"""PoT's protocol lives in app/core/pot.py: the benches, the solve service, the augmentation and
the PoT prompt templates agree with it."""

from __future__ import annotations

import pytest

from app.augmentation.adapters import PythonExecutor, SandboxExecutor
from app.core import pot
from app.evaluation.bench_math import protocol_of
from app.evaluation.math import QuestionResult, score
from app.llm import prompts
from app.solve.schemas import SolveIn


@pytest.mark.parametrize("name", ["code_pot", "code_pot_passage"])
def test_the_pot_templates_stop_at_a_blank_line_after_pots_token_limit(name):
    template = prompts.load(name)
    assert template.stop[0] == pot.STOP
    assert template.max_tokens == pot.MAX_TOKENS
    assert pot.ANSWER_NAME in template.description or pot.ANSWER_NAME in template.header


def test_solve_samples_at_pots_temperature_and_one_program_is_greedy():
    assert SolveIn(pool="p", question="q").sampling_temperature == pot.GREEDY_TEMPERATURE
    assert SolveIn(pool="p", question="q", samples=3).sampling_temperature == pot.SAMPLE_TEMPERATURE
    assert SolveIn(pool="p", question="q", samples=3, temperature=0.9).sampling_temperature == 0.9


def test_the_augmentations_executors_run_programs_with_pots_limit():
    assert SandboxExecutor(pool=None).timeout_s == pot.TIMEOUT_S
    assert PythonExecutor(pool=None).timeout_s == pot.TIMEOUT_S


def test_the_reports_protocol_names_pots_decoding():
    one = protocol_of(0, 1, None)
    assert one["temperature"] == 0.0
    assert one["decoding"] == "greedy (temperature 0), stop at a blank line, 256 tokens"
    voted = protocol_of(2, 5, None)
    assert voted["temperature"] == pot.SAMPLE_TEMPERATURE and voted["tag"] == "retries2-samples5"
    assert voted["decoding"] == (
        "5 samples at temperature 0.4 (seeds 0..4), majority vote over the programs that ran, "
        "ties to the first, stop at a blank line, 256 tokens; a failed program goes back with "
        "its error, up to 2 more tries")
    assert protocol_of(0, 3, 0.7)["decoding"].startswith("3 samples at temperature 0.7 ")


def test_the_bench_scores_by_pots_verdict():
    def result(answer, *, crashed=False):
        return QuestionResult("fixed", 0, False, crashed, answer, 5.0, 1, 10, 5, 0, 0.0, 0.0)

    assert score(result(-5.0), use_abs=True).correct is True  # SVAMP's abs(ans)
    assert score(result(-5.0), use_abs=False).correct is False
    assert score(result(None), use_abs=True).correct is False
    assert score(result(5.0, crashed=True), use_abs=True).correct is False
    assert pot.is_correct("Yes", True) and not pot.is_correct(None, None)
