"""Example augmentation as a service: the stages of `app.core.augmentation` against a pool, with
the configured LLM and the sandbox, accepted examples stored through `add_examples`.

    from app.augmentation.schemas import AugmentIn
    from app.augmentation.run import run_augment
    result = run_augment(services, AugmentIn(pool="math", stages=[1, 2, 3], iterations=2),
                         tag="notebook")
    result.counts             # AugmentCounts(seeds=..., accepted=..., rejected=..., ...)

`AugmentIn` is the one request model: the body of POST /v1/augment (`app.api.augment`), the
payload of the ``augment`` job (`app.augmentation.jobs.run_augment_job`) and what ``exemplar
augment`` builds from its options (`app.commands.augment`); `AugmentResult` is the job's result
and the command's report. ``exemplar bench augment`` runs the paper's Table 2.
"""

AUGMENT_KIND = "augment"
