"""`exemplar tune`: Bayesian optimisation of a pool's selection weights (app/evaluation/tune.py)."""

from __future__ import annotations

import argparse
import sys

from app.cli import command


def _tune_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--pool", required=True, help="pool to tune (its examples are the candidates)")
    p.add_argument("--dev", default=None,
                   help="dev set: GSM8K JSONL (gold after ####), PoT JSON list or SVAMP JSON; "
                        "default: GSM8K train from the shared data")
    p.add_argument("--n", type=int, default=200, help="dev questions drawn from the file (default 200)")
    p.add_argument("--trials", type=int, default=30, help="trials to run now (a resumed study adds these)")
    p.add_argument("--seed", type=int, default=0, help="seed of the dev sample and of the TPE sampler")
    p.add_argument("--study", default=None, help="study name (default select-<pool>); same name resumes")
    p.add_argument("--storage", default=None,
                   help="Optuna storage URL (default: beside the app database, see tune.py)")
    p.add_argument("--no-save", action="store_true", help="do not store the best parameters on the pool")
    p.add_argument("--abs", action="store_true", help="compare abs(ans) (SVAMP)")


@command("tune", "tune a pool's selection weights, epsilon and delta by PoT accuracy (Optuna TPE)", _tune_args)
def tune_command(args: argparse.Namespace) -> int:
    from app.config import get_settings
    from app.embeddings import get_embedder
    from app.errors import ExemplarError
    from app.evaluation import tune as tuning
    from app.llm import open_llm, prompts
    from app.sandbox.service import make_pool
    from app.selection.concepts import fill_example_concepts
    from app.selection.llm_features import LlmFeatureSource
    from app.selection.service import FORMAT_TEMPLATES, SelectionService, params_from_settings, resolve_params
    from app.store.db import make_engine, make_sessionmaker

    settings = get_settings()
    engine = make_engine(settings.database_url)
    sessions = make_sessionmaker(engine)
    dev = tuning.load_dev_set(args.dev, n=args.n, seed=args.seed)
    embedder = get_embedder(settings.embedding_model, batch_size=settings.embedding_batch_size,
                            device=settings.embedding_device)
    storage_url = args.storage or tuning.default_storage_url(settings.database_url)
    study_name = args.study or f"select-{args.pool}"
    sandbox = make_pool(settings)
    try:
        with open_llm(settings, session_factory=sessions) as llm:
            features = LlmFeatureSource(llm, tag=f"tune:{study_name}")
            service = SelectionService(sessions, embedder, features, defaults=params_from_settings(settings))
            with sessions() as session:
                try:
                    info = service.pool_info(session, args.pool)
                except ExemplarError as exc:
                    print(exc.message, file=sys.stderr)
                    return 2
                filled = fill_example_concepts(session, info.id, features, embedder)
                session.commit()
            if filled:
                print(f"concepts computed for {filled} examples of {args.pool}")
            template = prompts.load(FORMAT_TEMPLATES.get(info.prompt_format, info.prompt_format))
            current = resolve_params(service.defaults, info.selection_params, None)

            def solve(prompt: str) -> str:
                return llm.complete(prompt, role="code_generation", stop=template.stop,
                                    max_tokens=template.max_tokens, repeat_penalty=template.repeat_penalty,
                                    tag=f"tune:{study_name}").text

            def run(code: str):
                result = sandbox.run(code)
                return None if result.error else result.ans

            from tqdm import tqdm

            for item in tqdm(dev, desc="question features", unit="q"):
                service.select(args.pool, item.question, passage=item.passage)
            print(f"study {study_name} in {_redact(storage_url)}; {len(dev)} dev questions, "
                  f"LLM {llm.model}")
            report = tuning.tune(
                service, args.pool, dev, solve=solve, run=run, trials=args.trials,
                storage=tuning.make_storage(storage_url), study_name=study_name, seed=args.seed,
                use_abs=args.abs,
                save=None if args.no_save else tuning.save_best_on_pool(sessions, args.pool, study=study_name,
                                                                        dev_size=len(dev)),
                enqueue_current={"weights": dict(zip(("relevance", "concept", "complexity", "similarity"),
                                                     current.weights)),
                                 "epsilon": current.epsilon, "delta": current.delta},
            )
    finally:
        sandbox.close()
        engine.dispose()
    print_report(report, saved=not args.no_save, pool=args.pool)
    return 0


def print_report(report, *, saved: bool, pool: str) -> None:
    print(f"\nhistory of study {report.study} ({report.trials} trials):")
    print(f"{'trial':>5} {'acc':>6} {'n_ex':>5} {'relev':>6} {'conc':>6} {'cmplx':>6} {'simil':>6} "
          f"{'eps':>8} {'delta':>6}")
    for h in report.history:
        w = h["weights"]
        value = "-" if h["value"] is None else f"{h['value']:.3f}"
        print(f"{h['trial']:>5} {value:>6} {h.get('mean_examples', 0):>5.2f} {w['relevance']:>6.3f} "
              f"{w['concept']:>6.3f} {w['complexity']:>6.3f} {w['similarity']:>6.3f} {h['epsilon']:>8.5f} "
              f"{h['delta']:>6.3f}")
    b = report.best_params
    print(f"\nbest PoT accuracy {report.best_value:.3f}: weights "
          + ", ".join(f"{k}={v:.3f}" for k, v in b["weights"].items())
          + f", epsilon={b['epsilon']:.5f}, delta={b['delta']:.3f}")
    print(f"stored on pool {pool}" if saved else "not stored (--no-save)")


def _redact(url: str) -> str:
    if "@" in url and "://" in url:
        scheme, rest = url.split("://", 1)
        return f"{scheme}://***@{rest.split('@', 1)[1]}"
    return url
