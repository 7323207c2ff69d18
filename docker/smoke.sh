#!/usr/bin/env bash
# docker/smoke.sh: build the images, bring docker/compose.yaml up (2 API replicas, 2 workers, the
# embedded LLM, PostgreSQL + pgvector), run a user's session through the API (create a pool,
# import, select, execute, a tabletop job), check the sandbox level and a worker's graceful stop,
# and take the stack down with its volume. Not part of `make test` (the build takes minutes).
#
#   docker/smoke.sh                 # podman (with podman-compose) when present, else docker
#
# What it picks, each overridable from the environment:
#   ENGINE           podman | docker
#   BASE             the app image's base: localhost/debian-base:bookworm when that image
#                    exists (no registry here, ../shared/CONTAINERS.md), else python:3.11-slim
#   TORCH_INDEX_URL  PyTorch's CPU index when it answers; else '' and docker/fill-wheels.sh
#                    copies torch (and llama-cpp-python, pybullet) from this host's pip
#   EXEMPLAR_DB_IMAGE  pgvector/pgvector:pg16 when it can be pulled, else built from
#                    docker/db/Dockerfile (Debian's PostgreSQL 15 + pgvector from source)
#   PIP_CERT         a CA bundle pip must trust inside the build (default: `pip config get
#                    global.cert`), given to the build as a secret
#   SMOKE_KEEP=1     leave the stack running at the end
set -euo pipefail
cd "$(dirname "$0")/.."
PROJECT=${SMOKE_PROJECT:-exemplar-smoke}
export EXEMPLAR_IMAGE=${EXEMPLAR_IMAGE:-localhost/exemplar:latest}
log() { printf '\n== %s\n' "$*"; }

ENGINE=${ENGINE:-$(command -v podman >/dev/null && echo podman || echo docker)}
if [ "$ENGINE" = podman ]; then
  if podman compose version >/dev/null 2>&1; then COMPOSE=(podman compose)
  elif command -v podman-compose >/dev/null; then COMPOSE=(podman-compose)
  else echo "smoke: podman needs podman-compose (pip install podman-compose)" >&2; exit 1; fi
  # narrower than systempaths=unconfined: only /proc is unmasked
  export EXEMPLAR_PROC_SECURITY_OPT=${EXEMPLAR_PROC_SECURITY_OPT:-unmask=/proc/*}
else
  COMPOSE=(docker compose)
fi
COMPOSE+=(-p "$PROJECT" -f docker/compose.yaml)
export EXEMPLAR_DB_PASSWORD=${EXEMPLAR_DB_PASSWORD:-$(python3 -c 'import secrets; print(secrets.token_hex(16))')}

LOGS=$(mktemp -d "${TMPDIR:-/tmp}/exemplar-smoke.XXXXXX")
quiet() {  # podman without systemd logs an error for every healthcheck timer it cannot make
  grep -v 'systemd connection\|failed to connect to syslog' || true
}
build() {  # build NAME ARGS... with this machine's network, CA bundle and docker format (HEALTHCHECK)
  local name=$1 extra=(--network=host) t0=$SECONDS; shift
  [ "$ENGINE" = podman ] && extra+=(--format docker)
  [ -n "$PIP_CERT" ] && extra+=(--secret "id=pip_cert,src=$PIP_CERT")
  if ! "$ENGINE" build "${extra[@]}" "$@" > "$LOGS/build-$name.log" 2>&1; then
    tail -40 "$LOGS/build-$name.log"; echo "smoke: building $name failed ($LOGS/build-$name.log)" >&2
    return 1
  fi
  echo "built $name in $((SECONDS - t0)) s ($(grep -c 'Using cache' "$LOGS/build-$name.log") steps from cache; log $LOGS/build-$name.log)"
}

# --- images ----------------------------------------------------------------------------------
PIP_CERT=${PIP_CERT-$(python3 -m pip config get global.cert 2>/dev/null || true)}
if [ -z "${BASE:-}" ]; then
  if "$ENGINE" image inspect localhost/debian-base:bookworm >/dev/null 2>&1; then
    BASE=localhost/debian-base:bookworm
  else
    BASE=python:3.11-slim
  fi
fi
if [ -z "${TORCH_INDEX_URL+set}" ]; then
  if python3 -c 'import urllib.request; urllib.request.urlopen("https://download.pytorch.org/whl/cpu/torch/", timeout=10)' 2>/dev/null; then
    TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu
  else
    TORCH_INDEX_URL=
  fi
fi
if [ -z "$TORCH_INDEX_URL" ]; then
  log "PyTorch's CPU index is out of reach: docker/wheels from this host's pip"
  docker/fill-wheels.sh
fi
log "building $EXEMPLAR_IMAGE on $BASE (torch from ${TORCH_INDEX_URL:-docker/wheels})"
build app --build-arg "BASE=$BASE" --build-arg "TORCH_INDEX_URL=$TORCH_INDEX_URL" \
  -f docker/Dockerfile -t "$EXEMPLAR_IMAGE" .
"$ENGINE" image inspect -f "{{.Size}}" "$EXEMPLAR_IMAGE" | awk '{printf "image size %.2f GB\n", $1 / 1e9}'

if [ -z "${EXEMPLAR_DB_IMAGE:-}" ]; then
  if "$ENGINE" image inspect pgvector/pgvector:pg16 >/dev/null 2>&1 \
     || timeout 60 "$ENGINE" pull -q pgvector/pgvector:pg16 >/dev/null 2>&1; then
    EXEMPLAR_DB_IMAGE=pgvector/pgvector:pg16
  else
    EXEMPLAR_DB_IMAGE=localhost/exemplar-db:pg15
    db_base=$BASE
    [ "$db_base" = python:3.11-slim ] && db_base=debian:bookworm-slim
    log "pgvector/pgvector:pg16 cannot be pulled: building $EXEMPLAR_DB_IMAGE on $db_base"
    build db --build-arg "BASE=$db_base" -f docker/db/Dockerfile -t "$EXEMPLAR_DB_IMAGE" .
  fi
fi
export EXEMPLAR_DB_IMAGE

# --- the stack -------------------------------------------------------------------------------
containers() {  # containers of service $1
  "$ENGINE" ps -a --filter "label=com.docker.compose.project=$PROJECT" \
    --filter "label=com.docker.compose.service=$1" --format '{{.Names}}' | sort
}
down() {
  if [ "${SMOKE_KEEP:-0}" = 1 ]; then echo "SMOKE_KEEP=1: the stack keeps running (${COMPOSE[*]} down -v)"; return; fi
  log "down"
  "${COMPOSE[@]}" down -v -t 30 >/dev/null 2>&1 || true
}
on_exit() {
  local rc=$?
  if [ "$rc" != 0 ]; then
    log "FAILED (exit $rc): the services' last log lines"
    for s in db llm api worker; do
      for c in $(containers "$s"); do echo "-- $c"; "$ENGINE" logs --tail 25 "$c" 2>&1 || true; done
    done
  fi
  down
  exit "$rc"
}
trap on_exit EXIT

# Health, as the engine sees it. podman without systemd never runs healthchecks by itself (and
# podman-compose before podman 4.6 ignores `condition: service_healthy`), so run them here.
health() {
  if [ "$ENGINE" = podman ]; then
    podman healthcheck run "$1" >/dev/null 2>&1 && echo healthy || echo starting
  else
    docker inspect -f '{{.State.Health.Status}}' "$1"
  fi
}
wait_healthy() {  # service timeout_s
  local deadline=$((SECONDS + $2)) c
  for c in $(containers "$1"); do
    until [ "$(health "$c")" = healthy ]; do
      [ "$SECONDS" -lt "$deadline" ] || { echo "smoke: $c not healthy in $2 s" >&2; return 1; }
      sleep 2
    done
    echo "healthy: $c"
  done
}

log "up: ${COMPOSE[*]} (db image $EXEMPLAR_DB_IMAGE)"
"${COMPOSE[@]}" down -v -t 5 >/dev/null 2>&1 || true
started=$SECONDS
"${COMPOSE[@]}" up -d 2>&1 | quiet | grep -v '^[0-9a-f]\{64\}$' || true
wait_healthy db 120
wait_healthy llm 300
wait_healthy api 300
echo "stack healthy in $((SECONDS - started)) s"

log "a user's session through the API"
network=$("$ENGINE" inspect -f '{{range $k, $v := .NetworkSettings.Networks}}{{$k}} {{end}}' \
          "$(containers api | head -1)" | awk '{print $1}')
urls=()
for c in $(containers api); do urls+=("http://$c:8000"); done
# The API replicas listen on 0.0.0.0, so EXEMPLAR_AUTH=auto asks for keys: make a write key in
# one of them (`exemplar keys create`, as an operator would) and give it to the client.
EXEMPLAR_SMOKE_API_KEY=$("$ENGINE" exec "$(containers api | head -1)" \
  exemplar keys create --scope write --name smoke 2> "$LOGS/keys.log" | head -1) || true
if [ -z "$EXEMPLAR_SMOKE_API_KEY" ]; then
  quiet < "$LOGS/keys.log" | tail -20; echo "smoke: exemplar keys create printed no key" >&2; exit 1
fi
quiet < "$LOGS/keys.log"
export EXEMPLAR_SMOKE_API_KEY
client() {  # the API client, in a container on the stack's network
  "$ENGINE" run --rm --network "$network" --entrypoint python -e EXEMPLAR_SMOKE_API_KEY \
    -v "$PWD/docker/smoke_client.py:/smoke_client.py:ro" "$EXEMPLAR_IMAGE" /smoke_client.py "$@" 2>&1 | quiet
  return "${PIPESTATUS[0]}"
}
client session "${urls[@]}"

log "graceful stop: SIGTERM to the workers while one runs a job; it goes back to the queue"
out=$(client submit-long "${urls[0]}") || { echo "$out"; exit 1; }
echo "$out" | grep -v '^job-id '
job=$(echo "$out" | awk '/^job-id /{print $2}')
t0=$SECONDS
for w in $(containers worker); do "$ENGINE" stop -t 30 "$w" >/dev/null & done
wait
for w in $(containers worker); do
  code=$("$ENGINE" inspect -f '{{.State.ExitCode}}' "$w")
  echo "$w: exit code $code"
  "$ENGINE" logs --tail 30 "$w" 2>&1 | grep 'signal\|stopped\|job .* cancelled' | sed 's/^/     /' || true
  [ "$code" = 0 ] || { echo "smoke: $w did not stop cleanly (exit $code)" >&2; exit 1; }
done
echo "both workers stopped in $((SECONDS - t0)) s (stop timeout 30 s)"
client handed-back "${urls[1]:-${urls[0]}}" "$job"
for w in $(containers worker); do "$ENGINE" start "$w" 2>&1 | quiet >/dev/null; done
client finished "${urls[0]}" "$job"

log "smoke passed"
