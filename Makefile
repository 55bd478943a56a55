# Quick start: `make demo` (the main job) and `make test` (the test suite).
# Both create .venv on first use and install binpick into it.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
# Offline copy of Drake's drake_models package (unset to let Drake download it).
export BINPICK_DRAKE_MODELS ?= $(abspath ../shared/drake_models)

.PHONY: demo test test-all bench lint clean

$(BIN)/binpick: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $@

demo: $(BIN)/binpick
	$(BIN)/binpick scene --objects 10 --seed 0 --out results/scene.yaml

test: $(BIN)/binpick
	$(BIN)/python -m pytest -n 2 -q

test-all: $(BIN)/binpick
	$(BIN)/python -m pytest -n 2 -q -m ""

# Every benchmark (tens of minutes on 2 cores), then the README's tables.
bench: $(BIN)/binpick
	for b in scene perception grasp gripper contact clutter; do \
		$(BIN)/python benchmarks/bench_$$b.py || exit 1; done
	$(BIN)/python benchmarks/update_readme.py

# Style, then the layer contract (pyproject.toml's [tool.importlinter]).
lint: $(BIN)/binpick
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/lint-imports

clean:
	rm -rf $(VENV) results
