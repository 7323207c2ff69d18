"""Job handlers by kind (see app.jobs.registry.BUILTIN_HANDLERS)."""
