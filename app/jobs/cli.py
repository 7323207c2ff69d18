"""`exemplar worker`: registered with the CLI when app.cli loads its plugins."""

from __future__ import annotations

import argparse
import logging

from app.cli import command


def _worker_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--concurrency", type=int, default=None,
                   help="jobs run at once (default EXEMPLAR_WORKER_CONCURRENCY)")
    p.add_argument("--migrate", action="store_true", help="apply migrations first")
    p.add_argument("--log-level", default="INFO")


@command("worker", "claim and run jobs (tabletop episodes, augmentation runs) until SIGTERM",
         _worker_args)
def worker(args: argparse.Namespace) -> int:
    from app.config import get_settings
    from app.jobs.worker import run_worker

    logging.basicConfig(level=args.log_level.upper(),
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    settings = get_settings()
    if args.migrate:
        from app.store.migrate import upgrade

        upgrade(settings.database_url)
    if args.concurrency is not None and args.concurrency < 1:
        raise SystemExit("--concurrency must be >= 1")
    run_worker(settings, concurrency=args.concurrency)
    return 0
