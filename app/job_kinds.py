"""The kinds of job this service's workers run, as "module:function" (imported on first use)."""

from __future__ import annotations

from app.jobs.registry import register_handler

JOB_KINDS: dict[str, str] = {
    "tabletop": "app.tabletop.jobs:run_tabletop_job",
    "augment": "app.augmentation.jobs:run_augment_job",
    "solve": "app.solve.jobs:run_solve_job",
}


def register_job_kinds() -> None:
    for kind, handler in JOB_KINDS.items():
        register_handler(kind, handler)
