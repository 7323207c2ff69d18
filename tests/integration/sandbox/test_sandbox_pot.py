"""PoT's nine GSM8K prompt programs against the gold answers (../shared/data/README.md)."""

import json

import pytest

from app.config import get_settings
from app.core.answers import answers_match

DATA = get_settings().paths.data_dir
PROMPT_INDICES = (0, 1, 2, 4, 5, 12, 19, 97, 1001)


def _prompts_with_gold():
    test = json.loads((DATA / "gsm8k" / "test_pot.json").read_text())
    prompts = [json.loads(line) for line in (DATA / "pot" / "gsm8k_prompts.jsonl").open()]
    out = []
    for prompt in prompts:
        # the prompt copies differ from test_pot.json in a few characters; match by the opening
        index = next(i for i in PROMPT_INDICES
                     if test[i]["question"][:80] == prompt["question"][:80])
        out.append((prompt, test[index]["answer"]))
    return out


@pytest.mark.skipif(not (DATA / "pot" / "gsm8k_prompts.jsonl").exists(), reason="no shared data")
def test_pot_gsm8k_prompt_programs(sandbox_pool):
    right, name_errors, wrong = [], [], []
    for prompt, gold in _prompts_with_gold():
        r = sandbox_pool.run(prompt["answer"], timeout_s=5)
        if r.error is not None:
            assert r.error.type == "NameError"
            name_errors.append(r.error.message)
        elif answers_match(r.ans, gold):
            right.append(prompt["id"])
        else:
            wrong.append((prompt["question"][:30], r.ans, gold))
    assert len(right) == 6
    assert sorted(name_errors) == ["name 'num_of_blue_fiber' is not defined",
                                   "name 'num_of_chickens' is not defined"]
    assert wrong == [("Carlos is planting a lemon tre", 12.0, 13.0)]
