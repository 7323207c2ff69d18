#!/usr/bin/env bash
# `make run`: one embedded LLM server for the whole host (unless EXEMPLAR_LLM_BASE_URL names an
# endpoint), EXEMPLAR_RUN_WORKERS job workers (default 2: an augment run keeps one busy for
# minutes, the other takes tabletop jobs meanwhile) and the API, all calling that one server.
# Every process logs in one format (EXEMPLAR_LOG_FORMAT, json by default). Ctrl-C (SIGINT) or
# SIGTERM stops them all; the script then exits 0, or with the status of a process that failed
# on its own.
set -uo pipefail
BIN=${BIN:-.venv/bin}
WORKERS=${EXEMPLAR_RUN_WORKERS:-2}
pids=()
stopping=0

say() {  # one line in the processes' log format
  local level=$1; shift
  if [ "${EXEMPLAR_LOG_FORMAT:-json}" = "text" ]; then
    printf '%s %s run-local: %s\n' "$(date -u +'%Y-%m-%d %H:%M:%S,000')" "$level" "$*" >&2
  else
    "$BIN/python" -c 'import json, sys, datetime
print(json.dumps({"ts": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="milliseconds"),
                  "level": sys.argv[1], "logger": "run-local", "message": sys.argv[2]}))' "$level" "$*" >&2
  fi
}

stop_all() {
  for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null || true; done
}
on_signal() {
  [ "$stopping" = 1 ] && return
  stopping=1
  say INFO "stopping: API, workers and LLM server"
  stop_all
  exit 0
}
trap on_signal INT TERM

if [ -z "${EXEMPLAR_LLM_BASE_URL:-}" ]; then
  port=${EXEMPLAR_LLM_EMBEDDED_PORT:-8931}
  "$BIN/exemplar" llm-server --port "$port" &
  pids+=($!)
  export EXEMPLAR_LLM_BASE_URL="http://127.0.0.1:$port/v1" EXEMPLAR_LLM_MODEL=gemma-3-270m \
         EXEMPLAR_LLM_DIALECT=llama_cpp EXEMPLAR_LLM_MAX_CONCURRENCY=1
  for _ in $(seq 1 240); do
    "$BIN/python" -c "import httpx, sys; httpx.get(sys.argv[1] + '/models', timeout=1).raise_for_status()" \
      "$EXEMPLAR_LLM_BASE_URL" 2>/dev/null && break
    if ! kill -0 "${pids[0]}" 2>/dev/null; then
      say ERROR "the embedded LLM server did not start"
      stop_all
      exit 1
    fi
    sleep 0.5
  done
fi
for _ in $(seq 1 "$WORKERS"); do
  "$BIN/exemplar" worker &
  pids+=($!)
done
"$BIN/exemplar" serve &
api=$!
pids+=($api)
# Returns when the API exits, or at once when a signal comes (its trap then stops everything).
wait "$api"
status=$?
[ "$stopping" = 1 ] && exit 0
if [ "$status" = 0 ]; then
  # The API exits 0 only when asked to stop: Ctrl-C reaches the whole group, and the API can
  # finish before this shell has run its trap.
  stopping=1
  say INFO "stopping: the API stopped, then the workers and LLM server"
  stop_all
  exit 0
fi
say ERROR "the API stopped (exit $status); stopping the workers and the LLM server"
stop_all
exit "$status"
