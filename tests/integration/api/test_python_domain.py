"""A pool of a third kind, over HTTP as a client sees it: the `python` domain (list and dict
manipulation), checked by an expected `ans` or by tests run in the sandbox beside the program;
import, select, solve (a scripted LLM on loopback writes the programs) and augmentation (a
scripted LLM, the real sandbox and embedder)."""

from __future__ import annotations

import json
from pathlib import Path

import httpx
import pytest

from app.config import PROJECT_ROOT

LIST_TASKS = Path(PROJECT_ROOT) / "docs" / "examples" / "list_tasks.jsonl"
SORT_PROGRAM = "prices = {'tea': 4, 'jam': 9, 'egg': 2}\nans = sorted(prices, key=prices.get)"


@pytest.fixture
def fake_llm(fake_llm_server, monkeypatch):
    monkeypatch.setenv("EXEMPLAR_LLM_BASE_URL", fake_llm_server.base_url)
    monkeypatch.setenv("EXEMPLAR_LLM_MODEL", "fake-model")
    monkeypatch.setenv("EXEMPLAR_LLM_RETRIES", "0")
    return fake_llm_server


@pytest.fixture
def http(live_url):
    with httpx.Client(base_url=live_url, timeout=120) as c:
        yield c


def test_import_select_and_solve_a_list_and_dict_pool(fake_llm, http):
    r = http.post("/v1/pools", json={"name": "lists", "domain": "python"})
    assert r.status_code == 201, r.text
    assert r.json()["answer_check"] == "ans" and r.json()["prompt_format"] == "pot"

    report = http.post("/v1/pools/lists/import", content=LIST_TASKS.read_bytes()).json()
    assert report["records"] == 7 and report["created"] == 6, report
    rejected, = report["rejected"]
    assert rejected["where"] == "line 7" and rejected["reason"].startswith("WrongAnswer")
    assert "[8, 2, 10]" in rejected["reason"] and "[9, 2, 10]" in rejected["reason"]
    stored = http.get("/v1/pools/lists/examples").json()["items"]
    assert {"a": 3, "b": 1, "c": 1} in [e["expected_output"] for e in stored]

    chosen = http.post("/v1/select", json={"pool": "lists", "strategy": "top_k", "max_examples": 2,
                                           "question": "Sort the keys of prices by value."}).json()
    assert chosen["domain"] == "python" and len(chosen["examples"]) == 2
    assert chosen["examples"][-1]["question"].startswith("Given scores")
    assert "# Python code, return ans" in chosen["prompt"]

    fake_llm.reply(SORT_PROGRAM)
    r = http.post("/v1/solve", json={"pool": "lists", "strategy": "top_k",
                                     "question": "Given prices = {'tea': 4, 'jam': 9, 'egg': 2}, "
                                     "list the items from cheapest to dearest.",
                                     "expected": ["egg", "tea", "jam"]})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["domain"] == "python" and body["ok"] is True
    assert body["ans"] == ["egg", "tea", "jam"] and body["correct"] is True  # the whole list
    fake_llm.reply("prices = {'tea': 4, 'jam': 9, 'egg': 2}\nans = sorted(prices)")
    wrong = http.post("/v1/solve", json={"pool": "lists", "strategy": "top_k",
                                         "question": "Given prices = {'tea': 4, 'jam': 9, "
                                         "'egg': 2}, list them cheapest first.",
                                         "expected": ["egg", "tea", "jam"]}).json()
    assert wrong["ans"] == ["egg", "jam", "tea"] and wrong["correct"] is False


def test_examples_of_a_python_pool_are_checked_when_added(http):
    http.post("/v1/pools", json={"name": "lists", "domain": "python"})
    ok = {"question": "Reverse [1, 2, 3].", "answer": "ans = [1, 2, 3][::-1]",
          "expected_output": [3, 2, 1]}
    assert http.post("/v1/pools/lists/examples", json={"examples": [ok]}).status_code == 201
    for bad, needle in (({**ok, "question": "q2", "expected_output": [1, 2, 3]}, "WrongAnswer"),
                        ({"question": "q3", "answer": "ans = [1]"}, "expected_output"),
                        ({"question": "q4", "answer": "ans = [1][5]", "expected_output": 1},
                         "IndexError")):
        r = http.post("/v1/pools/lists/examples", json={"examples": [ok, bad]})
        assert r.status_code == 422, r.text
        assert r.json()["field"] == "examples.1.answer" and needle in r.json()["detail"]
    assert http.get("/v1/pools/lists").json()["example_count"] == 1
    # answer_check belongs to python pools only, and is one of two
    r = http.post("/v1/pools", json={"name": "m", "domain": "math", "answer_check": "tests"})
    assert r.status_code == 422 and "python" in r.json()["detail"]
    r = http.post("/v1/pools", json={"name": "p", "domain": "python", "answer_check": "both"})
    assert r.status_code == 422


def test_a_pool_checked_by_tests_runs_them_beside_the_program(http):
    r = http.post("/v1/pools", json={"name": "funcs", "domain": "python", "answer_check": "tests"})
    assert r.json()["answer_check"] == "tests"
    lines = [
        {"question": "Write dedupe(xs) keeping first occurrences; ans = dedupe([2, 2, 1]).",
         "answer": "def dedupe(xs):\n    return list(dict.fromkeys(xs))\nans = dedupe([2, 2, 1])",
         "metadata": {"tests": "assert dedupe([]) == []\nassert dedupe([1, 1, 2]) == [1, 2]\n"
                               "assert ans == [2, 1]"}},
        {"question": "Write last(xs) returning the last item; ans = last([4, 5]).",
         "answer": "def last(xs):\n    return xs[0]\nans = last([4, 5])",
         "metadata": {"tests": "assert last([1]) == 1\nassert last([4, 5]) == 5, 'last of [4, 5]'"}},
        {"question": "Write total(d) summing a dict's values; ans = total({'a': 1}).",
         "answer": "def total(d):\n    return sum(d.values())\nans = total({'a': 1})"},
    ]
    body = "\n".join(json.dumps(line) for line in lines)
    report = http.post("/v1/pools/funcs/import", content=body).json()
    assert report["created"] == 1, report
    second, third = report["rejected"]
    assert second["where"] == "line 2"
    assert second["reason"].startswith("tests failed: AssertionError: last of [4, 5]")
    assert second["reason"].endswith("(line 2 of the tests)")
    assert third["where"] == "line 3" and "metadata.tests" in third["reason"]

    # an edit is checked the same way
    example = http.get("/v1/pools/funcs/examples").json()["items"][0]
    r = http.patch(f"/v1/pools/funcs/examples/{example['id']}",
                   json={"metadata": {"tests": "assert dedupe([3, 3]) == [3, 3]"}})
    assert r.status_code == 422 and "tests failed" in r.json()["detail"]
    assert r.json()["field"] == "metadata"
    r = http.patch(f"/v1/pools/funcs/examples/{example['id']}",
                   json={"metadata": {"tests": "assert dedupe([3, 3]) == [3]"}})
    assert r.status_code == 200, r.text


def test_augmenting_a_python_pool_checks_consistency_by_the_whole_answer(settings, embedder):
    """Stage 1 over the python sandbox: the rephrased question's program must leave the same
    whole list as the seed's (a list with the same first item is not the same answer)."""
    from app.augmentation.run import run_augment
    from app.augmentation.schemas import AugmentIn
    from app.examples import store as examples
    from app.examples.schemas import ExampleIn, PoolIn
    from app.llm import LLMProvider
    from app.services import build_services
    from tests.integration.augmentation.test_augment_api import ScriptedLLM

    class HalfRightLLM(ScriptedLLM):
        """Infers a program that keeps only the first item for the second seed."""

        def run(self, template, examples, query, **kwargs):
            done = super().run(template, examples, query, **kwargs)
            if "[7, 8, 9]" in query.get("question", "") and template.startswith("augment_answer"):
                done.text = "xs = [7, 8, 9]\nans = [xs[0]]"
            return done

    seeds = [ExampleIn(question="Double each number of [1, 2, 3].",
                       answer="xs = [1, 2, 3]\nans = [2 * x for x in xs]", expected_output=[2, 4, 6]),
             ExampleIn(question="Reverse the list [7, 8, 9].",
                       answer="xs = [7, 8, 9]\nans = xs[::-1]", expected_output=[9, 8, 7])]
    with build_services(settings, embedder=embedder,
                        llm=LLMProvider.of(HalfRightLLM())) as services:
        with services.sessions() as session:
            pool = examples.create_pool(session, PoolIn(name="lists", domain="python",
                                                        require_approval=True))
            examples.add_examples(session, pool, seeds, embedder)
            session.commit()
        result = run_augment(services, AugmentIn(pool="lists", stages=[1], retries=0), tag="t1")
        assert [a.question for a in result.accepted] == ["In other words: " + seeds[0].question]
        assert result.accepted[0].expected_output == [2, 4, 6]
        assert [(r.reason, r.seed_id) for r in result.rejected] == [
            ("output_mismatch", result.rejected[0].seed_id)]
        with services.sessions() as session:
            pool = examples.get_pool(session, "lists")
            stored = examples.get_example(session, pool, result.accepted[0].id)
            assert stored.review_state == "pending" and stored.expected_output == [2, 4, 6]
            from app.examples.review import events

            created, = events(session, pool, stored.id)
            assert created.actor == "augmentation t1"
        # the pool requires approval: selection does not see the pending example yet
        chosen = services.selection.select("lists", "Double [4, 5].", strategy="all")
        assert result.accepted[0].id not in [e.id for e in chosen.examples]


def test_augmenting_a_pool_checked_by_tests_runs_each_seeds_own_tests(settings, embedder):
    """With answer_check "tests" a candidate's program must pass the tests of the seed it came
    from (bound per seed): one that leaves the same ans but breaks the seed's function fails."""
    from app.augmentation.run import run_augment
    from app.augmentation.schemas import AugmentIn
    from app.examples import store as examples
    from app.examples.schemas import ExampleIn, PoolIn
    from app.llm import LLMProvider
    from app.services import build_services
    from tests.integration.augmentation.test_augment_api import ScriptedLLM

    class BreaksLast(ScriptedLLM):
        def run(self, template, examples, query, **kwargs):
            done = super().run(template, examples, query, **kwargs)
            if "last(" in query.get("question", "") and template.startswith("augment_answer"):
                done.text = "def last(xs):\n    return 5\nans = last([4, 5])"
            return done

    seeds = [ExampleIn(question="Write dedupe(xs) keeping first items; ans = dedupe([2, 2, 1]).",
                       answer="def dedupe(xs):\n    return list(dict.fromkeys(xs))\n"
                              "ans = dedupe([2, 2, 1])",
                       metadata={"tests": "assert dedupe([1, 1]) == [1]"}),
             ExampleIn(question="Write last(xs) returning the last item; ans = last([4, 5]).",
                       answer="def last(xs):\n    return xs[-1]\nans = last([4, 5])",
                       metadata={"tests": "assert last([7]) == 7"})]
    with build_services(settings, embedder=embedder, llm=LLMProvider.of(BreaksLast())) as services:
        with services.sessions() as session:
            pool = examples.create_pool(session, PoolIn(name="funcs", domain="python",
                                                        answer_check="tests"))
            stored = examples.add_examples(session, pool, seeds, embedder).created
            session.commit()
            dedupe_id, last_id = stored[0].id, stored[1].id
        result = run_augment(services, AugmentIn(pool="funcs", stages=[1], retries=0), tag="t2")
    assert [(a.seed_id, a.expected_output) for a in result.accepted] == [(dedupe_id, [2, 1])]
    failed, = result.rejected
    assert failed.seed_id == last_id and failed.reason == "candidate_failed"
    assert "tests failed: AssertionError" in failed.detail
