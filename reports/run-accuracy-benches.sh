#!/usr/bin/env bash
# The accuracy benches of issue 24, resumable: every command writes its per-question results as
# it goes (results.jsonl / trials.jsonl) and rerunning it skips what is there.
#
#   reports/run-accuracy-benches.sh svamp    # chain A: SVAMP first 100
#   reports/run-accuracy-benches.sh gsm8k    # chain B: GSM8K first 100, then the tabletop
#
# Runs an exported copy of the checkout's HEAD (var/run-<commit>, so edits to the tree do not
# reach a running bench, and the reports record that commit; the chain itself runs the export's
# copy of this script), niced, one embedded Gemma 3 270M per chain (1 thread each: two chains
# fill the 2 cores), the LLM's prefix cache and loop cut on as a user has them. The SQLite
# database (pools, the LLM cache) is var/bench-<chain>.db.
set -euo pipefail
chain=${1:?svamp or gsm8k}
if [ -z "${ACC_ROOT:-}" ]; then
  root=$(cd "$(dirname "$0")/.." && pwd)
  sha=$(git -C "$root" rev-parse --short=12 HEAD)
  run="$root/var/run-$sha"
  if [ ! -d "$run" ]; then  # extracted aside, then renamed: a chain started at once never sees half of it
    mkdir -p "$root/var"
    tmp=$(mktemp -d "$root/var/.run-XXXXXX")
    git -C "$root" archive HEAD | tar -x -C "$tmp"
    echo "$sha" > "$tmp/.commit"
    mv -T "$tmp" "$run" 2>/dev/null || rm -rf "$tmp"
  fi
  ACC_ROOT="$root" ACC_RUN="$run" exec bash "$run/reports/run-accuracy-benches.sh" "$chain"
fi
root=$ACC_ROOT
run=$ACC_RUN
venv=${VENV:-$root/.venv}
export PYTHONPATH="$run"
export EXEMPLAR_DATABASE_URL="sqlite:///$root/var/bench-$chain.db"
export EXEMPLAR_LLM_EMBEDDED_THREADS=${EXEMPLAR_LLM_EMBEDDED_THREADS:-1}
export EXEMPLAR_DATA_DIR=${EXEMPLAR_DATA_DIR:-$root/../shared/data}  # the data sets beside the checkout
R="$root/reports"
M="$R/math/gemma-3-270m"
ex() { (cd "$run" && nice -n 15 "$venv/bin/python" -m app.cli "$@"); }
math() {  # dataset protocol-tag strategies [options]
  local ds=$1 tag=$2 strategies=$3; shift 3
  ex bench math --dataset "$ds" --limit 100 --strategy "$strategies" --no-augment \
    --pool-file "$M/2026-12-16-$ds-limit100/pool.jsonl" --reports "$R" \
    --out "$M/accuracy-$ds-limit100-$tag" "$@"
}
case "$chain" in
  svamp)
    math svamp oneshot fixed
    math svamp oneshot fixed,auto
    math svamp retries2 fixed,auto --retries 2
    math svamp samples5 fixed,auto --samples 5
    ;;
  gsm8k)
    math gsm8k oneshot fixed
    math gsm8k oneshot fixed,auto
    math gsm8k retries2 fixed,auto --retries 2
    # auto on the tabletop pool (never calibrated: no train tasks) is fixed, said so in `why`
    ex bench tabletop --split ua-ui --trials 5 --strategy fixed,auto,all,scheme1 --retries 2 \
      --no-augment --pool-file "$R/tabletop/gemma-3-270m/2026-12-16-ua-ui-trials5/pool.jsonl" \
      --reports "$R" --out "$R/tabletop/gemma-3-270m/accuracy-ua-ui-trials5-retries2"
    ;;
  *) echo "chain: svamp or gsm8k" >&2; exit 2 ;;
esac
