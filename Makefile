# Two commands: `make demo` and `make test`. Each builds .venv when it is missing or stale.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint format bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/spherejax reproduce --out figures

test: $(STAMP)
	$(BIN)/ruff check spherejax tests benchmarks
	$(BIN)/ruff format --check spherejax tests benchmarks
	$(BIN)/python -m pytest

lint: $(STAMP)
	$(BIN)/ruff check spherejax tests benchmarks

format: $(STAMP)
	$(BIN)/ruff format spherejax tests benchmarks
	$(BIN)/ruff check --fix spherejax tests benchmarks

bench: $(STAMP)
	$(BIN)/python benchmarks/eom_overhead.py
	$(BIN)/python benchmarks/sweep_throughput.py
	$(BIN)/python benchmarks/gradients.py
	$(BIN)/python benchmarks/event_location.py

clean:
	rm -rf $(VENV) figures .pytest_cache .ruff_cache
