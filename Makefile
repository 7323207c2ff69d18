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

# One worker runs beside the API (tabletop and augmentation jobs); it stops with the API.
run: $(STAMP)
	$(BIN)/exemplar migrate
	$(BIN)/exemplar seed
	$(BIN)/exemplar worker & worker=$$!; \
	trap 'kill -TERM $$worker 2>/dev/null; wait $$worker' EXIT INT TERM; \
	$(BIN)/exemplar serve; status=$$?; exit $$status

# The whole suite; integration tests run against SQLite and PostgreSQL (127.0.0.1:5432), the
# pgvector ones against PostgreSQL 16 + pgvector started by pgserver.
test: $(STAMP)
	EXEMPLAR_REQUIRE_POSTGRES=$${EXEMPLAR_REQUIRE_POSTGRES:-1} EXEMPLAR_REQUIRE_PGVECTOR=$${EXEMPLAR_REQUIRE_PGVECTOR:-1} $(BIN)/pytest -q -p no:cacheprovider tests

clean:
	rm -rf $(VENV) exemplar.db exemplar.db-* *.egg-info
