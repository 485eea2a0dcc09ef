# skyfactor: two commands on a fresh machine.
#   make demo   runs the main job on the built-in default
#   make test   runs the tests (plus lint and type checks in `make check`)
# Both create .venv and install the project into it on first use.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
OUT    ?= skyfactor-demo

.PHONY: setup demo test lint check bench clean

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	@sh scripts/ensure-system-deps.sh
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[dev]'
	@touch $@

demo: setup
	$(BIN)/skyfactor demo --out $(OUT)

test: setup
	$(BIN)/python -m pytest

lint: setup
	$(BIN)/ruff check skyfactor tests benchmarks
	$(BIN)/ruff format --check skyfactor tests benchmarks
	$(BIN)/mypy

check: lint test

bench: setup
	for b in benchmarks/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache $(OUT)
