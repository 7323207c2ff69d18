#!/bin/sh
# Apply migrations, then run the given exemplar subcommand (serve, worker, ...).
set -e
exemplar migrate
exec exemplar "$@"
