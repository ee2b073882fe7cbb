# Quick start: `make demo` runs the main job, `make test` runs the test suite.
# Both create .venv themselves. torch is pinned here (the CPU build on this machine's disk);
# pyproject.toml only states ranges.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
TORCH_PIN := torch==2.13.0

.PHONY: venv demo test test-slow test-faults soak lint bench clean

$(BIN)/.installed: pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet $(TORCH_PIN)
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $@

venv: $(BIN)/.installed

# outputs of every command default to ./chicane-output/ (ignored by git)
demo: venv
	$(BIN)/chicane demo

test: venv
	$(BIN)/python -m pytest -q

test-slow: venv
	$(BIN)/python -m pytest -q -m slow

# worker processes under faults, PostgreSQL (tests/conftest.py starts a throwaway server when
# CHICANE_TEST_PG_URL is unset, or skips with the reason)
test-faults: venv
	$(BIN)/python -m pytest -q -m faults
	$(BIN)/python bench/soak.py --mode full-disk --storage journal --out "$$(mktemp -d)"
	$(BIN)/python bench/soak.py --mode full-disk --storage postgresql --out "$$(mktemp -d)"

# chaos soak: 4 workers on a throwaway PostgreSQL under kills, database restarts, a full disk
# and a corrupted result, then an audit of every record (bench/soak.py; SOAK_MINUTES of chaos)
SOAK_MINUTES ?= 5
soak: venv
	$(BIN)/python bench/soak.py --minutes $(SOAK_MINUTES)

lint: venv
	$(BIN)/ruff check .

bench: venv
	$(BIN)/python bench/bench_tire.py

# everything a command, a test or a benchmark may leave behind (bench/results/ holds the
# benchmarks' JSON: their figures are quoted in the README); in bench/results only what git
# ignores goes, so the lap benchmark's tracked per-run records stay
clean:
	rm -rf $(VENV) chicane-output demo-output .pytest_cache .ruff_cache build *.egg-info
	git clean -fdXq bench/results 2>/dev/null || true
	rm -f tmp_casadi_* jit_*.c *.o *.so
	find . -name __pycache__ -type d -prune -not -path './.venv/*' -exec rm -rf {} +
