"""The pure half of solving: what counts as a failed try, whether to try again, and the
follow-up prompt that sends a failed program back to the LLM with its error.

No I/O: `app.solve.solver` runs the LLM and the sandbox and asks these functions what to do.

A base (completion) model continues text, so the follow-up is not a chat message but the same
few-shot prompt, continued: the original prompt (ending with the open query), the failed
program as the model wrote it, one comment line with the error, and a fresh start of the
answer in the prompt's own style. The stop sequences of the format still end the new program
(the error and the fresh start are comment lines inside the same block, never a blank line).

>>> prompt = "Question: 2 + 3?\\n# Python code, return ans\\n"
>>> print(follow_up_prompt(prompt, [("ans = 2 / 0", "ZeroDivisionError: division by zero (line 1)")], "pot"))
Question: 2 + 3?
# Python code, return ans
ans = 2 / 0
# Error: ZeroDivisionError: division by zero (line 1)
# Fixed Python code, return ans
<BLANKLINE>
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

MAX_RETRIES = 3
ERROR_LINE_CHARS = 300

# The comment that starts the answer again after an error, per prompt format (pools.prompt_format).
FRESH_STARTS: dict[str, str] = {
    "pot": "# Fixed Python code, return ans\n",
    "pot_passage": "# Fixed Python code, leave the result in ans\n",
    "cap": "# Fixed code for the same instruction.\n",
}
DEFAULT_FRESH_START = "# Fixed code\n"

NO_ANS = "the program finished without setting `ans`"
CHECK_FAILED = "the program ran, but the task's check failed: the instruction was not carried out"


def error_line(message: str) -> str:
    """One comment-safe line: newlines folded, long messages cut.

    >>> error_line("Traceback\\n  boom")
    'Traceback | boom'
    """
    parts = [p.strip() for p in str(message).splitlines() if p.strip()]
    line = " | ".join(parts) or "unknown error"
    return line if len(line) <= ERROR_LINE_CHARS else line[: ERROR_LINE_CHARS - 1] + "…"


def describe_error(error: Mapping[str, Any]) -> str:
    """`{type, message, line}` (the sandbox's error shape) as one line.

    >>> describe_error({"type": "NameError", "message": "name 'x' is not defined", "line": 2})
    "NameError: name 'x' is not defined (line 2)"
    """
    kind = error.get("type") or "Error"
    message = error.get("message") or ""
    line = error.get("line")
    text = f"{kind}: {message}" if message else str(kind)
    return error_line(text + (f" (line {line})" if line is not None else ""))


def math_failure(execution: Mapping[str, Any]) -> str | None:
    """Why a PoT program's run is not an answer (crash, timeout, no `ans`), or None.

    A wrong answer is not a failure here: the solver does not know the gold answer, and
    retrying on it would leak the expected value into the prompt.
    """
    if execution.get("error"):
        return describe_error(execution["error"])
    if execution.get("ans") is None:
        return NO_ANS
    return None


def episode_failure(result: Mapping[str, Any]) -> str | None:
    """Why a robot program's episode failed (crash, timeout, sandbox stop, the task's check),
    or None. Without a task there is no check (`success` is None), so only errors count."""
    if result.get("error"):
        return describe_error(result["error"])
    if result.get("success") is False:
        return CHECK_FAILED
    return None


def should_retry(failure: str | None, tries_made: int, retries: int) -> bool:
    """Try again when the last try failed and retries are left (`retries` counts the tries
    after the first).

    >>> should_retry("NameError: x", 1, 1), should_retry("NameError: x", 2, 1), should_retry(None, 1, 3)
    (True, False, False)
    """
    return failure is not None and tries_made <= retries


def clean_program(text: str) -> str:
    """The completion as a program: trailing blank space removed, a final newline kept."""
    return text.rstrip() + "\n" if text.strip() else ""


ERROR_STOP = "\n# Error:"


def retry_stops(stops: Sequence[str] | None) -> list[str]:
    """A retry's stop sequences: the format's, and the error comment the follow-up prompt puts
    after a failed program, so that the model does not go on to write errors and fixes of its
    own (a small model copies that pattern instead of ending its program).

    >>> retry_stops(["\\n\\n"])
    ['\\n\\n', '\\n# Error:']
    """
    out = list(stops or [])
    return out if ERROR_STOP in out else out + [ERROR_STOP]


def follow_up_prompt(prompt: str, failed: Sequence[tuple[str, str]], prompt_format: str) -> str:
    """The prompt for the next try: `prompt`, then each failed (program, error) so far with
    the error as a comment and a fresh start of the answer (the model writes after the last)."""
    fresh = FRESH_STARTS.get(prompt_format, DEFAULT_FRESH_START)
    out = prompt
    for program, error in failed:
        body = program.rstrip("\n")
        out += (body + "\n" if body else "") + f"# Error: {error_line(error)}\n" + fresh
    return out


# --- self-consistency (PoT's majority vote over sampled programs) ------------------------------

MAX_SAMPLES = 10  # the sampling temperature is PoT's (app.core.pot)


def same_answer(a: Any, b: Any) -> bool:
    """Whether two programs' answers count as one in the vote: PoT's comparison rule.

    >>> same_answer(18.0, 18.000000001), same_answer(3.0, 4.0), same_answer("x", "x")
    (True, False, True)
    """
    from app.core.answers import answers_match

    return answers_match(a, b)


def majority_vote(answers: Sequence[Any]) -> tuple[int | None, list[tuple[int, list[int]]]]:
    """PoT's self-consistency vote over the samples' answers (None: the sample's programs never
    ran to an answer, so it has no vote). Answers that `same_answer` joins form one group; the
    largest group wins, a tie goes to the group whose first sample came first.

    Returns (the index of the winning group's first sample, or None when no sample has an
    answer; the groups as (first sample, all samples), largest first).

    >>> majority_vote([None, 3.0, 4.0, 4.0, 3.0])
    (1, [(1, [1, 4]), (2, [2, 3])])
    >>> majority_vote([None, None])
    (None, [])
    """
    groups: list[tuple[int, list[int]]] = []
    for i, ans in enumerate(answers):
        if ans is None:
            continue
        for first, members in groups:
            if same_answer(answers[first], ans):
                members.append(i)
                break
        else:
            groups.append((i, [i]))
    groups.sort(key=lambda g: (-len(g[1]), g[0]))
    return (groups[0][0] if groups else None), groups
