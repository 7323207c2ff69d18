#!/bin/sh
# The image's entrypoint (under tini): `serve` and `worker` first bring the database to the
# latest schema (safe from every replica at once: `exemplar migrate` takes a lock), retrying
# while the database is still starting; then the exemplar subcommand replaces this shell, so it
# gets SIGTERM itself. EXEMPLAR_MIGRATE=0 skips the migration.
set -e
case "${1:-}" in
  serve|worker)
    if [ "${EXEMPLAR_MIGRATE:-1}" != 0 ]; then
      tries=${EXEMPLAR_MIGRATE_TRIES:-60}
      until out=$(exemplar migrate 2>&1); do
        tries=$((tries - 1))
        if [ "$tries" -le 0 ]; then echo "$out" >&2; echo "exemplar migrate kept failing; giving up" >&2; exit 1; fi
        echo "database not ready ($(echo "$out" | grep -m1 'Error:' | cut -c1-160)); retrying in 2 s" >&2
        sleep 2
      done
      echo "$out"
    fi ;;
esac
exec exemplar "$@"
