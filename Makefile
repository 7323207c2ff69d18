# exemplar: `make run` starts the service with embedded defaults, `make test` runs the fast tier of
# the suite, `make test-all` the rest, `make lint` ruff and mypy.
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: run test test-all lint venv migrate seed openapi bench clean image smoke

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV) || python3 -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# torch first and pinned: it comes from the local CPU wheel, never a CUDA build.
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e '.[dev]'
	@touch $(STAMP)

venv: $(STAMP)

migrate: $(STAMP)
	$(BIN)/exemplar migrate

seed: $(STAMP)
	$(BIN)/exemplar seed

openapi: $(STAMP)
	$(BIN)/exemplar openapi

# One embedded LLM server for the host, one worker beside the API; all stop with the API.
run: $(STAMP)
	$(BIN)/exemplar migrate
	$(BIN)/exemplar seed
	BIN=$(BIN) scripts/run-local.sh

# The tiers (docs/DEVELOPING.md, "Tests"). `make test`, the fast tier: the docstrings' examples in
# app/ (a run of their own: collecting tests/ as doctest modules would import
# tests/data/hostile/*.py; Alembic's env.py runs only under Alembic), then every test marked none
# of SLOW_TIERS: unit tests, and integration tests on SQLite with the real sandbox and the fakes
# in tests/. `make test-all`, the rest: PostgreSQL (127.0.0.1:5432), pgvector (PostgreSQL 16
# started by pgserver), the embedded LLM, Chromium, the fuzzer, the wheel and the containers.
# pytest's exit 5 ("no tests collected", a tier with nothing in it) is not a failure.
SLOW_TIERS := postgres or pgvector or llm or browser or slow
PYTEST := $(BIN)/python -m pytest -q -p no:cacheprovider
ok_if_empty = status=$$?; [ $$status -eq 0 ] || [ $$status -eq 5 ] || exit $$status

test: $(STAMP)
	$(PYTEST) --doctest-modules app; $(ok_if_empty)
	$(PYTEST) -m "not ($(SLOW_TIERS))" $(PYTEST_ARGS) tests; $(ok_if_empty)

test-all: $(STAMP)
	EXEMPLAR_REQUIRE_POSTGRES=$${EXEMPLAR_REQUIRE_POSTGRES:-1} EXEMPLAR_REQUIRE_PGVECTOR=$${EXEMPLAR_REQUIRE_PGVECTOR:-1} \
	  $(PYTEST) -m "$(SLOW_TIERS)" $(PYTEST_ARGS) tests; $(ok_if_empty)

# ruff (pyflakes, pycodestyle, bugbear, import order) on the code, mypy on app/ (pyproject.toml).
lint: $(STAMP)
	$(BIN)/ruff check app tests bench
	$(BIN)/mypy

# The container image (docker/Dockerfile). On machines without PyTorch's CPU index:
#   make image IMAGE_BASE=localhost/debian-base:bookworm TORCH_INDEX_URL=
# (docker/wheels/ is filled from this host's pip first). docker/smoke.sh picks these itself.
ENGINE ?= $(shell command -v podman >/dev/null && echo podman || echo docker)
IMAGE ?= exemplar:latest
IMAGE_BASE ?= python:3.11-slim
TORCH_INDEX_URL ?= https://download.pytorch.org/whl/cpu
comma := ,
PIP_CERT ?= $(shell python3 -m pip config get global.cert 2>/dev/null)
image:
	@if [ -z "$(TORCH_INDEX_URL)" ]; then docker/fill-wheels.sh; fi
	$(ENGINE) build --network=host $(if $(filter podman,$(ENGINE)),--format docker) \
	  $(if $(PIP_CERT),--secret id=pip_cert$(comma)src=$(PIP_CERT)) \
	  --build-arg BASE=$(IMAGE_BASE) --build-arg TORCH_INDEX_URL=$(TORCH_INDEX_URL) \
	  -f docker/Dockerfile -t $(IMAGE) .

# Build, run the compose stack, a user's session through the API, down (minutes; not in `test`).
smoke:
	docker/smoke.sh

clean:
	rm -rf $(VENV) exemplar.db exemplar.db-* *.egg-info
