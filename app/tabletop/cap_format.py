"""CaP's query format: a context line ``objects = [...]`` then ``# <instruction>.``.

    >>> format_query(['red block', 'blue bowl'], 'put the red block in the blue bowl')
    "objects = ['red block', 'blue bowl']\\n# put the red block in the blue bowl."
    >>> parse_query(_)
    (['red block', 'blue bowl'], 'put the red block in the blue bowl')
"""

from __future__ import annotations

import ast


def format_query(objects: list[str], instruction: str) -> str:
    return f"objects = {list(objects)}\n# {instruction.rstrip('.')}."


def parse_query(question: str) -> tuple[list[str], str]:
    """(objects, instruction) of a CaP query; ValueError when it is not one."""
    lines = [line.strip() for line in question.strip().splitlines() if line.strip()]
    if len(lines) < 2 or not lines[0].startswith("objects = [") or not lines[1].startswith("#"):
        raise ValueError("a tabletop query is 'objects = [...]' then '# <instruction>.'")
    objects = ast.literal_eval(lines[0].split("=", 1)[1].strip())
    return [str(o) for o in objects], lines[1].lstrip("#").strip().rstrip(".")


def parse_prompt_programs(text: str) -> list[dict]:
    """The (objects, instruction, code) blocks of a CaP prompt such as sim_tabletop_ui.txt;
    the import header before the first ``objects = [`` line is skipped."""
    blocks: list[dict] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        if not lines[i].startswith("objects = ["):
            i += 1
            continue
        objects = [str(o) for o in ast.literal_eval(lines[i].split("=", 1)[1].strip())]
        instruction = lines[i + 1].lstrip("#").strip().rstrip(".")
        j = i + 2
        while j < len(lines) and not lines[j].startswith("objects = ["):
            j += 1
        code = "\n".join(lines[i + 2:j]).strip("\n") + "\n"
        blocks.append({"objects": objects, "instruction": instruction, "code": code})
        i = j
    return blocks
