# qlwr: quick start is `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo reproduce test test-long lint bench warmup clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/qlwr reproduce --quick --out demo-output --resume

test: $(STAMP)
	$(BIN)/ruff check src tests
	$(BIN)/python -m pytest -q -n 2

test-long: $(STAMP)
	$(BIN)/python -m pytest -q -m long

lint: $(STAMP)
	$(BIN)/ruff check src tests
	$(BIN)/ruff format --check src tests

reproduce: $(STAMP)
	$(BIN)/qlwr reproduce --out reproduction --resume

bench: $(STAMP)
	$(BIN)/qlwr bench

warmup: $(STAMP)
	$(BIN)/qlwr warmup

clean:
	rm -rf $(VENV) demo-output .pytest_cache
