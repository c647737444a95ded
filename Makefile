# Two commands: `make demo` and `make test`. Each builds .venv when it is missing or stale.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DOCS_STAMP := $(VENV)/.installed-docs

.PHONY: demo test docs lint format bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

$(DOCS_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[dev,docs]"
	touch $(DOCS_STAMP)

demo: $(STAMP)
	$(BIN)/spherejax reproduce --out figures

test: $(STAMP)
	$(BIN)/ruff check spherejax tests benchmarks docs/audit
	$(BIN)/ruff format --check spherejax tests benchmarks docs/audit
	$(BIN)/python -m pytest

# The documentation site: the docs, the API reference and the notebooks, executed.
docs: $(DOCS_STAMP)
	MPLBACKEND=Agg $(BIN)/mkdocs build --strict

lint: $(STAMP)
	$(BIN)/ruff check spherejax tests benchmarks docs/audit

format: $(STAMP)
	$(BIN)/ruff format spherejax tests benchmarks docs/audit
	$(BIN)/ruff check --fix spherejax tests benchmarks docs/audit

bench: $(STAMP)
	$(BIN)/python benchmarks/eom_overhead.py
	$(BIN)/python benchmarks/sweep_throughput.py
	$(BIN)/python benchmarks/gradients.py
	$(BIN)/python benchmarks/event_location.py
	$(BIN)/python benchmarks/cli_startup.py
	$(BIN)/python benchmarks/height_fields.py

clean:
	rm -rf $(VENV) figures site .pytest_cache .ruff_cache
