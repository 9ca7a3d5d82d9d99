# studkit: `make demo` runs the main job on the embedded default, `make test` runs every check.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup demo test lint typecheck clean bench

setup: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev,bench]'
	touch $(STAMP)

demo: setup
	$(BIN)/python -m studkit.demo

lint: setup
	$(BIN)/ruff check studkit tests benchmarks
	$(BIN)/ruff format --check studkit tests benchmarks

typecheck: setup
	$(BIN)/mypy

test: setup lint typecheck
	$(BIN)/pytest -q

bench: setup
	$(BIN)/python benchmarks/bench_convert.py
	$(BIN)/python benchmarks/bench_load.py
	$(BIN)/python benchmarks/bench_sim.py
	$(BIN)/python benchmarks/bench_ray.py
	$(BIN)/python benchmarks/bench_remote.py
	$(BIN)/python benchmarks/bench_to_ray.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .mypy_cache .ruff_cache
