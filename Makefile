# exemplar: `make run` starts the service with embedded defaults, `make test` runs the suite.
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: run test venv migrate seed openapi bench clean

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

# The docstrings' examples in app/ first (a run of their own: collecting tests/ as doctest
# modules would import tests/data/hostile/*.py), then the whole suite; integration tests run
# against SQLite and PostgreSQL (127.0.0.1:5432).
test: $(STAMP)
	$(BIN)/pytest -q -p no:cacheprovider --doctest-modules app
	EXEMPLAR_REQUIRE_POSTGRES=$${EXEMPLAR_REQUIRE_POSTGRES:-1} $(BIN)/pytest -q -p no:cacheprovider tests

clean:
	rm -rf $(VENV) exemplar.db exemplar.db-* *.egg-info
