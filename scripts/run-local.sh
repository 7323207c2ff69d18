#!/usr/bin/env bash
# `make run`: one embedded LLM server for the whole host (unless EXEMPLAR_LLM_BASE_URL names an
# endpoint), one job worker and the API, all calling that one server; they stop together.
set -euo pipefail
BIN=${BIN:-.venv/bin}
pids=()
cleanup() {
  trap - EXIT INT TERM
  for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  wait 2>/dev/null || true
}
trap cleanup EXIT INT TERM

if [ -z "${EXEMPLAR_LLM_BASE_URL:-}" ]; then
  port=${EXEMPLAR_LLM_EMBEDDED_PORT:-8931}
  "$BIN/exemplar" llm-server --port "$port" &
  pids+=($!)
  export EXEMPLAR_LLM_BASE_URL="http://127.0.0.1:$port/v1" EXEMPLAR_LLM_MODEL=gemma-3-270m \
         EXEMPLAR_LLM_DIALECT=llama_cpp EXEMPLAR_LLM_MAX_CONCURRENCY=1
  for _ in $(seq 1 240); do
    "$BIN/python" -c "import httpx, sys; httpx.get(sys.argv[1] + '/models', timeout=1).raise_for_status()" \
      "$EXEMPLAR_LLM_BASE_URL" 2>/dev/null && break
    kill -0 "${pids[0]}" 2>/dev/null || { echo "the embedded LLM server did not start" >&2; exit 1; }
    sleep 0.5
  done
fi
"$BIN/exemplar" worker &
pids+=($!)
"$BIN/exemplar" serve
