# Quick start: `make demo` (the main job) and `make test` (the test suite).
# Both create .venv on first use and install binpick into it.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
# Offline copy of Drake's drake_models package (unset to let Drake download it).
export BINPICK_DRAKE_MODELS ?= $(abspath ../shared/drake_models)

.PHONY: demo test test-all test-browser bench lint clean

$(BIN)/binpick: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $@

# The main job: the iiwa station clears a 5-object pile for 120 s simulated (about two
# minutes), then prints one line of results and the path of the HTML replay.
demo: $(BIN)/binpick
	rm -rf results/demo
	$(BIN)/binpick clear --objects 5 --sim-time 120 --seed 0 --out results/demo \
		--record results/demo/clear.html
	$(BIN)/binpick report results/demo --out results/demo/report.html

test: $(BIN)/binpick
	$(BIN)/python -m pytest -n 2 -q

test-all: $(BIN)/binpick
	$(BIN)/python -m pytest -n 2 -q -m ""

test-browser: $(BIN)/binpick
	$(BIN)/python -m pytest -q -m browser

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
