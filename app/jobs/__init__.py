"""Background jobs: `queue` (the jobs table: enqueue, claim, lease, retry, finish exactly once),
`worker` (`exemplar worker`), `registry` (which handler runs which kind), `handlers/` (tabletop),
`service` (what the API calls)."""
