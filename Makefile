# Quick start: `make demo` runs the main job, `make test` runs the test suite.
# Both create .venv themselves. torch is pinned here (the CPU build on this machine's disk);
# pyproject.toml only states ranges.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
TORCH_PIN := torch==2.13.0

.PHONY: venv demo test test-slow test-faults lint bench clean

$(BIN)/.installed: pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet $(TORCH_PIN)
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $@

venv: $(BIN)/.installed

demo: venv
	$(BIN)/chicane demo --out demo-output

test: venv
	$(BIN)/python -m pytest -q

test-slow: venv
	$(BIN)/python -m pytest -q -m slow

# worker processes under faults, PostgreSQL (tests/conftest.py starts a throwaway server when
# CHICANE_TEST_PG_URL is unset, or skips with the reason)
test-faults: venv
	$(BIN)/python -m pytest -q -m faults

lint: venv
	$(BIN)/ruff check .

bench: venv
	$(BIN)/python bench/bench_tire.py

clean:
	rm -rf $(VENV) demo-output .pytest_cache
