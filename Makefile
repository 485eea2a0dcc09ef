# skyfactor: two commands on a fresh machine.
#   make demo   runs the main job on the built-in default
#   make test   runs the tests (plus lint and type checks in `make check`)
# Both create .venv and install the project into it on first use.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
SHARED ?= ../shared/data/real
HK     := $(SHARED)/hk_tst_20190428_ublox_kinematic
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
	@if [ -f "$(HK)/COM3_190428_124409.obs" ]; then \
		mkdir -p $(OUT) && \
		$(BIN)/skyfactor spp $(HK)/COM3_190428_124409.obs $(HK)/hksc1180.19n $(HK)/hksc1180.19b \
			-o $(OUT)/hk_tst_20190428.pos --ecef --systems G,C,E --elev-mask-deg 15 --weighting rtklib \
			--csv $(OUT)/hk_tst_20190428.csv && \
		echo "wrote $(OUT)/hk_tst_20190428.pos and .csv"; \
	else \
		echo "The shared Hong Kong recording is not at $(HK)."; \
		echo "Run: $(BIN)/skyfactor spp OBS NAV [NAV ...] -o OUT.pos --ecef --csv OUT.csv"; \
		exit 2; \
	fi

test: setup
	$(BIN)/python -m pytest

lint: setup
	$(BIN)/ruff check skyfactor tests benchmarks
	$(BIN)/ruff format --check skyfactor tests benchmarks
	$(BIN)/mypy

check: lint test

bench: setup
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache $(OUT)
