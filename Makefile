# so3loco: `make demo` and `make test` do all the set-up on a fresh clone.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl
export PIP_DISABLE_PIP_VERSION_CHECK := 1

.PHONY: demo test install install-test lint bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip setuptools wheel

install: $(BIN)/python
	$(BIN)/python -m pip install -q -e .

install-test: $(BIN)/python
	$(BIN)/python -m pip install -q -c constraints.txt -e ".[test,train]"

demo: install
	$(BIN)/so3loco paper-fig3 --out results/fig3

test: install-test lint
	$(BIN)/python -m pytest -q

lint: install-test
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

bench: install
	OMP_NUM_THREADS=1 taskset -c 0 $(BIN)/so3loco bench nmpc --json results/bench_nmpc.json

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache
