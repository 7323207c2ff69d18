"""Program of Thought's protocol (Chen et al. 2022; ../shared/data/README.md) in one place: how
a PoT program is asked for (greedy, a blank line ends it, at most 256 tokens), run (a 5 s limit,
the answer in `ans`) and scored (PoT's comparison of `ans` with the gold answer, abs for SVAMP).

The benches (app/evaluation), the augmentation's executors, the solve service's sampling and
the reports' settings take these from here. The PoT prompt templates
(app/llm/prompts/code_pot*.toml) carry the same stop and token limit as data;
tests/unit/evaluation/test_pot.py checks that they agree.

>>> decoding()
'greedy (temperature 0), stop at a blank line, 256 tokens'
>>> is_correct(18.000000001, 18.0), is_correct(-5, 5.0, use_abs=True), is_correct(None, 0.0)
(True, True, False)
"""

from __future__ import annotations

from typing import Any

from app.core.answers import answers_match

TIMEOUT_S = 5.0           # each program's wall-clock limit in the sandbox
MAX_TOKENS = 256          # a program's completion tokens
STOP = "\n\n"             # a blank line ends the program
ANSWER_NAME = "ans"       # the variable a program leaves its answer in
GREEDY_TEMPERATURE = 0.0  # one program per question
SAMPLE_TEMPERATURE = 0.4  # self-consistency: sampled programs, majority vote
SCORING = "PoT (abs for SVAMP)"
GENERATION = f"stop at a blank line, {MAX_TOKENS} tokens"


def temperature(samples: int, requested: float | None = None) -> float:
    """The sampling temperature: the requested one, else greedy for one program and PoT's 0.4
    for several samples.

    >>> temperature(1), temperature(5), temperature(5, 0.7)
    (0.0, 0.4, 0.7)
    """
    if requested is not None:
        return requested
    return SAMPLE_TEMPERATURE if samples > 1 else GREEDY_TEMPERATURE


def decoding(samples: int = 1, requested_temperature: float | None = None, retries: int = 0) -> str:
    """How the programs are generated, as a report's settings name it.

    >>> decoding(samples=5, retries=1)  # doctest: +NORMALIZE_WHITESPACE
    '5 samples at temperature 0.4 (seeds 0..4), majority vote over the programs that ran, ties to
    the first, stop at a blank line, 256 tokens; a failed program goes back with its error, up
    to 1 more tries'
    """
    temp = temperature(samples, requested_temperature)
    text = ("greedy (temperature 0)" if samples == 1 else
            f"{samples} samples at temperature {temp:g} (seeds 0..{samples - 1}), majority "
            "vote over the programs that ran, ties to the first")
    text += f", {GENERATION}"
    if retries:
        text += f"; a failed program goes back with its error, up to {retries} more tries"
    return text


def is_correct(answer: Any, gold: Any, *, use_abs: bool = False) -> bool:
    """PoT's verdict on a program's answer: it left one, and it matches the gold answer by PoT's
    rule (`app.core.answers.answers_match`; SVAMP compares abs(ans))."""
    return answer is not None and answers_match(answer, gold, use_abs=use_abs)
