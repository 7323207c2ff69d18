"""Console pages of the bench reports: every `report.md` under the reports directory
(EXEMPLAR_REPORTS_DIR; `exemplar bench ...` writes reports/<bench>/<llm>/<date>/), rendered,
with the plots and files beside it served as they are."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from fastapi import APIRouter, Depends, Request
from fastapi.responses import FileResponse

from app.api.deps import SettingsDep
from app.errors import NotFound
from app.evaluation.report import reports_root
from app.ui.access import ui_read
from app.ui.rendering import UIRoute, redirect, render, render_markdown
from app.ui.report_summary import ReportSummary, summarize
from app.ui.security import FILE_CSP, add_security_headers

router = APIRouter(prefix="/ui/reports", route_class=UIRoute, include_in_schema=False,
                   dependencies=[Depends(ui_read)])

REPORT_FILE = "report.md"
MAX_REPORTS = 500
SUMMARY_BYTES = 64 * 1024  # the title, date and results table come first
# What a report directory may hold that the console serves (plots, results, the pool used).
SERVED = {".png": "image/png", ".svg": "image/svg+xml", ".json": "application/json",
          ".jsonl": "application/x-ndjson", ".md": "text/markdown; charset=utf-8",
          ".csv": "text/csv; charset=utf-8", ".txt": "text/plain; charset=utf-8"}


@dataclass(frozen=True)
class ReportRef:
    path: str                 # relative to the reports directory, "/"-separated
    parts: tuple[str, ...]    # bench, llm, date (whatever the directories are)
    modified: datetime
    files: tuple[str, ...]    # plots and data beside report.md
    summary: ReportSummary    # title, the run's date, LLM, winner and headline figure

    @property
    def sort_key(self) -> str:
        return self.summary.date or self.modified.strftime("%Y-%m-%d %H:%M")


def find_reports(root: Path) -> list[ReportRef]:
    """Every directory under `root` holding a report.md, newest first."""
    if not root.is_dir():
        return []
    found = [report_ref(root, md) for md in sorted(root.rglob(REPORT_FILE))[:MAX_REPORTS]]
    return sorted(found, key=lambda r: r.sort_key, reverse=True)


def report_ref(root: Path, md: Path) -> ReportRef:
    folder = md.parent
    rel = folder.relative_to(root).as_posix()
    rel = "" if rel == "." else rel
    files = tuple(sorted(p.name for p in folder.iterdir()
                         if p.is_file() and p.suffix in SERVED and p.name != REPORT_FILE))
    with md.open(encoding="utf-8", errors="replace") as f:
        head = f.read(SUMMARY_BYTES)
    return ReportRef(rel, tuple(rel.split("/")) if rel else (),
                     datetime.fromtimestamp(md.stat().st_mtime, UTC), files,
                     summarize(head, rel))


def resolve(root: Path, rel: str) -> Path:
    """`rel` inside `root`, or NotFound (no way out of the reports directory)."""
    base = root.resolve()
    target = (base / rel).resolve()
    if target != base and base not in target.parents:
        raise NotFound(f"no report {rel!r}", field="path")
    return target


@router.get("")
def reports_page(request: Request, settings: SettingsDep):
    root = reports_root(settings)
    return render(request, "reports.html", reports=find_reports(root), root=root)


@router.get("/{path:path}")
def report_or_file(request: Request, path: str, settings: SettingsDep):
    """A report directory (ends with "/", so its plots' relative links resolve beside it), or
    one of its files."""
    root = reports_root(settings)
    target = resolve(root, path)
    if target.is_dir() and (target / REPORT_FILE).is_file():
        if not path.endswith("/"):
            return redirect(request, f"/ui/reports/{path}/")
        text = (target / REPORT_FILE).read_text(encoding="utf-8", errors="replace")
        return render(request, "report.html", html=render_markdown(text),
                      ref=report_ref(root.resolve(), target / REPORT_FILE))
    if target.is_file() and target.suffix in SERVED:
        response = FileResponse(target, media_type=SERVED[target.suffix])
        # Opened on its own (an SVG may carry scripts), a file runs nothing with the
        # console's rights; shown in a report (<img>), it never could.
        add_security_headers(response, FILE_CSP)
        return response
    raise NotFound(f"no report or report file {path!r} under {root}", field="path")
