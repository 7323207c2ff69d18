"""The domains a pool can hold, and how each one checks an answer before it is stored.

- ``math``: PoT programs; an answer must run in the math sandbox and set ``ans``.
- ``tabletop``: CaP robot programs; an answer must parse as Python (running it needs a scene).
- ``python``: a question and a program over plain Python data (lists, dicts, strings), checked
  by what the pool declares (``answer_check``): ``ans`` (the example's ``expected_output`` is
  the ``ans`` the program must leave) or ``tests`` (the example's ``metadata.tests``, assertions
  that run in the sandbox right after the program, in the same namespace).

`app.domains.checks` runs these checks; `app.domains.python_profile` is the sandbox profile of
the python domain (the math profile would turn a list answer into its first item).
"""

from __future__ import annotations

DOMAINS = ("math", "tabletop", "python")
ANSWER_CHECKS = ("ans", "tests")
# The prompt format each domain's pools render with unless the pool names one.
DEFAULT_FORMAT: dict[str, str] = {"math": "pot", "tabletop": "cap", "python": "pot"}
PYTHON_DOMAIN = "python"
