#!/usr/bin/env bash
# Fill docker/wheels/ with the wheels the image build should not fetch or compile: torch's CPU
# build, llama-cpp-python and pybullet, at the versions pyproject.toml pins, taken by this
# host's pip through its own configuration (find-links, extra indexes) and its wheel cache
# (`pip config list`; a llama-cpp-python built once here is reused, not compiled again).
# Used where PyTorch's CPU index cannot be reached; the build then runs with TORCH_INDEX_URL=''.
# PIP: the pip to use (default python3.11 -m pip; it must run on Python 3.11, the image's).
set -euo pipefail
cd "$(dirname "$0")/.."
read -r -a pip <<< "${PIP:-python3.11 -m pip}"
pins=$(python3.11 - <<'PY'
import re, tomllib
deps = tomllib.load(open("pyproject.toml", "rb"))["project"]["dependencies"]
wanted = {"torch", "llama-cpp-python", "pybullet"}
for dep in deps:
    name = re.split(r"[\[=<>!~ ]", dep, 1)[0].lower()
    if name in wanted:
        print(re.sub(r"\[.*?\]", "", dep))
PY
)
[ -n "$pins" ] || { echo "fill-wheels: no pins for torch, llama-cpp-python, pybullet in pyproject.toml" >&2; exit 1; }
mkdir -p docker/wheels
# torch==X matches X+cpu in the find-links directory; pinning +cpu keeps PyPI's CUDA build out.
# shellcheck disable=SC2086
set +e
"${pip[@]}" wheel --no-deps --quiet --wheel-dir docker/wheels \
  $(echo "$pins" | sed 's/^torch==\([0-9.]*\)$/torch==\1+cpu/') 2>&1 | grep -v 'is ignored: it is neither' >&2
rc=${PIPESTATUS[0]}
set -e
[ "$rc" = 0 ] || { echo "fill-wheels: pip wheel failed (exit $rc)" >&2; exit "$rc"; }
ls -1 docker/wheels/*.whl
