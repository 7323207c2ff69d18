"""The text that is embedded for an example or a question: one rule for the store, selection,
its features and augmentation, so a question and the examples it is compared with agree."""

from __future__ import annotations


def embedded_text(question: str, passage: str | None) -> str:
    """The question with its passage in front: a passage (SVAMP's story, CaP's ``objects =
    [...]`` line) belongs to the question it comes with.

    >>> embedded_text("How many are left?", " Tom has 5 pens and gives away 2. ")
    'Tom has 5 pens and gives away 2. How many are left?'
    >>> embedded_text("How many are left?", None)
    'How many are left?'
    """
    return f"{passage.strip()} {question}" if passage else question
