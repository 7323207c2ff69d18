"""`exemplar reembed --pool P`: rebuild a pool's vectors with the configured encoder (a job)."""

from __future__ import annotations

import sys
import threading
import time
from typing import Annotated

import typer


def reembed(
    pool: Annotated[str, typer.Option(help="the pool whose vectors to rebuild")],
    here: Annotated[bool, typer.Option(
        "--here/--on-worker", help="run the job in this process (default) or leave it to "
        "a running `exemplar worker`")] = True,
    wait: Annotated[bool, typer.Option(help="follow the job's progress until it ends")] = True,
) -> None:
    """Rebuild a pool's vectors with the configured encoder, as a job (kind reembed); the
    pool then records that encoder's model and dimension."""
    from tqdm import tqdm

    from app.examples.reembed import REEMBED_KIND, submit_reembed
    from app.job_kinds import register_job_kinds
    from app.jobs.states import TERMINAL_STATES, JobState
    from app.jobs.worker import Worker
    from app.services import build_services

    with build_services() as services:
        settings = services.settings
        with services.sessions() as session:
            job_id = submit_reembed(session, services.queue, pool,
                                    max_attempts=settings.jobs.max_attempts)
        print(f"job {job_id} (reembed {pool}) queued", file=sys.stderr)
        if not wait and not here:
            return
        runner = None
        if here:
            register_job_kinds()
            worker = Worker(services.queue, kinds=[REEMBED_KIND], services=services,
                            lease_s=settings.worker.lease_s, poll_s=0.2)
            runner = threading.Thread(target=worker.run, kwargs={"stop_when_idle": True},
                                      name="reembed", daemon=True)
            runner.start()
        bar = tqdm(total=0, unit="example", desc=f"reembed {pool}", file=sys.stderr)
        try:
            while True:
                job = services.queue.get(job_id) or {}
                progress = job.get("progress") or {}
                if "total" in progress:
                    bar.total, bar.n = progress["total"], progress.get("done", 0)
                    bar.refresh()
                if job.get("status") in TERMINAL_STATES:
                    break
                time.sleep(0.5)
        finally:
            bar.close()
            if runner is not None:
                runner.join()
    if job["status"] != JobState.SUCCEEDED:
        message = (job.get("error") or {}).get("message", job["status"])
        print(f"exemplar reembed: job {job_id} {job['status']}: {message}", file=sys.stderr)
        raise typer.Exit(1)
    result = job["result"]
    print(f"pool {pool}: {result['examples']} examples re-embedded with {result['model']} "
          f"(dim {result['dim']}; was {result['previous_model']}, dim {result['previous_dim']})")
