import pytest

from app.config import get_settings
from app.examples import importers
from app.examples.importers import ImportFormatError

DATA = get_settings().paths.data_dir


def test_pot_gsm8k_records_are_jsonl_with_source_id():
    parsed = importers.parse((DATA / "pot" / "gsm8k_prompts.jsonl").read_text())
    assert parsed.format == "jsonl"
    assert len(parsed.records) == 9
    first = parsed.records[0]
    assert first["metadata"]["source_id"] == "pot-gsm8k-1"
    assert "ans =" in first["answer"]


def test_pot_svamp_records_keep_their_passage():
    parsed = importers.parse((DATA / "pot" / "svamp_prompts.jsonl").read_text())
    assert len(parsed.records) == 7
    assert all(r["passage"] for r in parsed.records)


def test_cap_prompt_splits_into_sixteen_examples_and_a_header():
    parsed = importers.parse((DATA / "cap" / "sim_tabletop_ui.txt").read_text())
    assert parsed.format == "cap"
    assert len(parsed.records) == 16
    assert parsed.header.startswith("# Python 2D robot control script")
    q = parsed.records[0]["question"]
    assert q.startswith("objects = [") and q.splitlines()[1].startswith("# ")
    assert parsed.records[0]["answer"] == "put_first_on_second('yellow block', 'green bowl')"


def test_cap_block_without_instruction_is_rejected_with_line():
    with pytest.raises(ImportFormatError, match="line 2"):
        importers.parse("objects = ['a']\nput_first_on_second('a', 'b')\n", "cap")


def test_jsonl_line_missing_answer_names_line_and_field():
    with pytest.raises(ImportFormatError, match=r"line 2: needs string field\(s\) answer"):
        importers.parse('{"question": "q", "answer": "a"}\n{"question": "q2"}\n')


def test_unknown_shape_says_which_formats_exist():
    with pytest.raises(ImportFormatError, match="format=jsonl"):
        importers.parse("hello world")


def test_bad_json_line_is_reported():
    with pytest.raises(ImportFormatError, match="line 1: not valid JSON"):
        importers.parse('{"question": ', "jsonl")
