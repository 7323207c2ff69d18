"""Example augmentation as a service: the stages of `app.core.augmentation` against a pool, with
the configured LLM and the sandbox, accepted examples stored through `add_examples`.

    from app.augmentation.service import augment_pool, AugmentRequest
    result = augment_pool(sessions, AugmentRequest(pool="math", stages=(1, 2, 3), iterations=2),
                          generator=LLMGenerator(llm), executor=SandboxExecutor(pool),
                          embedder=embedder)
    result["counts"]          # {"seeds", "accepted", "rejected", "skipped", "attempts", ...}

Entry points: POST /v1/augment (`app.api.augment`, a job of kind ``augment``, run by
`app.augmentation.jobs.run_augment_job`), ``exemplar augment`` and ``exemplar bench augment``
(`app.augmentation.cli`).
"""

AUGMENT_KIND = "augment"
