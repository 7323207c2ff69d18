"""`exemplar tune`'s pieces with a fake selection service, LLM and sandbox: the dev set, PoT
scoring, a resumable Optuna study and storing the best parameters."""

from __future__ import annotations

import json
from dataclasses import dataclass

import pytest

from app.evaluation import tune as tuning


@dataclass
class FakeResult:
    prompt: str
    examples: list
    llm_calls: int = 0


class FakeService:
    """Selection whose prompt says how many examples the weights would pick."""

    def __init__(self):
        self.calls = []

    def select(self, pool, question, *, passage=None, overrides=None, strategy=None):
        assert strategy == "scheme1"  # tuning scores Scheme 1, never a calibrated pool's auto
        self.calls.append(overrides)
        good = overrides["weights"]["relevance"] > 0.5
        return FakeResult(prompt=f"{'GOOD' if good else 'BAD'}|{question}", examples=[1, 2, 3])


def solve(prompt: str) -> str:
    verdict, question = prompt.split("|", 1)
    value = question.split()[-1].rstrip("?")
    return f"ans = {value}" if verdict == "GOOD" else "ans = -1"


def run(code: str):
    scope: dict = {}
    exec(code, scope)  # the fake programs are ours
    return scope["ans"]


def dev(n=4):
    return [tuning.DevItem(f"What is {i}?", float(i)) for i in range(n)]


def test_gsm8k_gold_and_dev_set_loading(tmp_path):
    f = tmp_path / "train.jsonl"
    f.write_text("\n".join(json.dumps({"question": f"q{i}", "answer": f"steps\n#### {i},000"}) for i in range(10)))
    items = tuning.load_dev_set(f, n=4, seed=1)
    assert len(items) == 4 and all(it.gold % 1000 == 0 for it in items)
    assert items == tuning.load_dev_set(f, n=4, seed=1)
    assert len(tuning.load_dev_set(f, n=50)) == 10
    pot = tmp_path / "pot.json"
    pot.write_text(json.dumps([{"question": "a", "answer": 3.5}]))
    assert tuning.load_dev_set(pot)[0].gold == 3.5
    svamp = tmp_path / "svamp.json"
    svamp.write_text(json.dumps([{"ID": "1", "Body": "Tom has 3.", "Question": "How many?", "Answer": 3.0}]))
    assert tuning.load_dev_set(svamp)[0].passage == "Tom has 3."


def test_pot_accuracy_counts_right_answers_and_failures():
    service = FakeService()
    w = {"relevance": 0.9, "concept": 0, "complexity": 0, "similarity": 0}
    out = tuning.pot_accuracy(service, "p", dev(), {"weights": w}, solve=solve, run=run)
    assert (out.correct, out.total, out.accuracy) == (4, 4, 1.0)
    out = tuning.pot_accuracy(service, "p", dev(), {"weights": {**w, "relevance": 0.1}}, solve=solve,
                              run=lambda code: 1 / 0)
    assert out.correct == 0


def test_study_is_persisted_resumable_and_best_is_saved(tmp_path):
    storage = f"sqlite:///{tmp_path / 'optuna.sqlite3'}"
    saved = []
    report = tuning.tune(FakeService(), "p", dev(), solve=solve, run=run, trials=6, storage=storage,
                         seed=0, progress=False, save=lambda best, value: saved.append((best, value)),
                         enqueue_current={"weights": {"relevance": 1.0, "concept": 0.5, "complexity": 0.1,
                                                      "similarity": 0.5}, "epsilon": 0.005, "delta": 0.3})
    assert report.trials == 6 and len(report.history) == 6
    assert report.history[0]["weights"]["relevance"] == 1.0  # the pool's current params go first
    assert report.best_value == 1.0 and report.best_params["weights"]["relevance"] > 0.5
    assert saved and saved[-1][1] == 1.0
    again = tuning.tune(FakeService(), "p", dev(), solve=solve, run=run, trials=2, storage=storage,
                        seed=0, progress=False)
    assert again.trials == 8 and again.study == "select-p"


def test_default_storage_sits_beside_the_database():
    assert tuning.default_storage_url("sqlite:////data/exemplar.db") == "sqlite:////data/exemplar-optuna.sqlite3"
    assert tuning.default_storage_url("postgresql+psycopg://u@h/db") == "postgresql+psycopg://u@h/db"


def test_search_space_covers_the_four_weights_epsilon_and_delta():
    import optuna

    trial = optuna.trial.FixedTrial({"w_relevance": 1.0, "w_concept": 0.2, "w_complexity": 0.0,
                                     "w_similarity": 0.4, "epsilon": 0.01, "delta": 0.3})
    p = tuning.params_from_trial(trial)
    assert p == {"weights": {"relevance": 1.0, "concept": 0.2, "complexity": 0.0, "similarity": 0.4},
                 "epsilon": 0.01, "delta": 0.3}
    with pytest.raises(ValueError):
        tuning.load_dev_set(__file__)


CURRENT_GOOD = {"weights": {"relevance": 1.0, "concept": 0.5, "complexity": 0.1, "similarity": 0.5},
                "epsilon": 0.005, "delta": 0.3}
CURRENT_BAD = {**CURRENT_GOOD, "weights": {**CURRENT_GOOD["weights"], "relevance": 0.1}}


def test_best_is_stored_only_when_it_beats_the_current_params_on_held_out_questions(tmp_path):
    saved = []
    kwargs = dict(solve=solve, run=run, trials=4, seed=0, progress=False,
                  save=lambda best, value: saved.append(best))
    # the pool's current parameters already answer everything: a tie is not a win
    report = tuning.tune(FakeService(), "p", dev(), storage=f"sqlite:///{tmp_path / 'a.sqlite3'}",
                         enqueue_current=CURRENT_GOOD, holdout=dev(3), **kwargs)
    assert report.holdout["best_wins"] is False and not report.saved and not saved
    report = tuning.tune(FakeService(), "p", dev(), storage=f"sqlite:///{tmp_path / 'b.sqlite3'}",
                         enqueue_current=CURRENT_BAD, holdout=dev(3), **kwargs)
    assert report.holdout == {**report.holdout, "best_accuracy": 1.0, "current_accuracy": 0.0,
                              "best_wins": True}
    assert report.saved and len(saved) == 1


def test_tuning_refuses_test_questions_and_holds_out_train_ones():
    from app.errors import InvalidInput

    for name in ("test.jsonl", "test_pot.json", "SVAMP.json"):
        with pytest.raises(InvalidInput, match="test questions"):
            tuning.refuse_test_questions(f"/data/{name}")
    tuning.refuse_test_questions("/data/gsm8k/train.jsonl")
    dev_part, held = tuning.split_holdout(dev(5), 2)
    assert len(dev_part) == 3 and len(held) == 2 and not set(map(id, dev_part)) & set(map(id, held))
