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
      until exemplar migrate; do
        tries=$((tries - 1))
        [ "$tries" -gt 0 ] || { echo "exemplar migrate kept failing; giving up" >&2; exit 1; }
        echo "database not ready; retrying in 2 s ($tries tries left)" >&2
        sleep 2
      done
    fi ;;
esac
exec exemplar "$@"
