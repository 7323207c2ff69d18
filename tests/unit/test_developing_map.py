"""docs/DEVELOPING.md's layout lists every module of app/, and every module it names exists."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _layout() -> dict[str, list[str]]:
    text = (ROOT / "docs" / "DEVELOPING.md").read_text()
    section = text.split("## Layout: every module of app/", 1)[1].split("\n## ", 1)[0]
    rows: dict[str, list[str]] = {}
    for line in section.splitlines():
        m = re.match(r"\| `(app/[a-z_/]*)` \| (.*) \|$", line)
        if m:
            rows[m.group(1)] = re.findall(r"`([a-z_]+(?:\.py|/))`", m.group(2))
    return rows


def test_every_module_the_layout_names_exists():
    rows = _layout()
    assert len(rows) >= 15
    for package, names in rows.items():
        for name in names:
            assert (ROOT / package / name).exists(), f"{package}{name} is in the layout, not in the tree"


def test_every_module_of_app_is_in_the_layout():
    rows = _layout()
    listed = {f"{package}{name}" for package, names in rows.items() for name in names}
    missing = []
    for path in sorted((ROOT / "app").rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        parent = rel.rsplit("/", 1)[0] + "/"
        if parent not in rows:  # a subpackage (prompts/) is listed by its folder
            if not any(rel.startswith(p + n) for p, ns in rows.items() for n in ns if n.endswith("/")):
                missing.append(rel)
            continue
        if path.name == "__init__.py":  # a package is its row
            continue
        if rel not in listed:
            missing.append(rel)
    assert not missing, f"not in docs/DEVELOPING.md's layout: {missing}"
