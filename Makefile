# Two commands: `make demo` and `make test`. Each builds .venv when it is missing or stale.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DOCS_STAMP := $(VENV)/.installed-docs
PYTHON_SOURCES := spherejax tests benchmarks docs/audit docs/execute_notebooks.py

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
	$(BIN)/ruff check $(PYTHON_SOURCES)
	$(BIN)/ruff format --check $(PYTHON_SOURCES)
	$(BIN)/python -m pytest

# The documentation site: the docs, the API reference and the notebooks, executed (the copies
# that `make test` wrote are reused while they are newer than the notebook and the library).
docs: $(DOCS_STAMP)
	MPLBACKEND=Agg $(BIN)/python docs/execute_notebooks.py
	$(BIN)/mkdocs build --strict

lint: $(STAMP)
	$(BIN)/ruff check $(PYTHON_SOURCES)

format: $(STAMP)
	$(BIN)/ruff format $(PYTHON_SOURCES)
	$(BIN)/ruff check --fix $(PYTHON_SOURCES)

bench: $(STAMP)
	$(BIN)/python benchmarks/eom_overhead.py
	$(BIN)/python benchmarks/sweep_throughput.py
	$(BIN)/python benchmarks/gradients.py
	$(BIN)/python benchmarks/event_location.py
	$(BIN)/python benchmarks/cli_startup.py
	$(BIN)/python benchmarks/height_fields.py

clean:
	rm -rf $(VENV) figures site .pytest_cache .ruff_cache
