"""Background jobs: `queue` (the jobs table: enqueue, claim, lease, retry, finish exactly once),
`worker` (`exemplar worker`), `workers` (live workers, for /readyz), `registry` (which handler
runs which kind), `service` (what the API calls). No job kind lives here: the kinds are listed
in `app.job_kinds`, their handlers in the packages that own the work."""
