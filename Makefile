# qlwr: quick start is `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# The PyTorch that test-deep installs before qlwr[deep]. The default is the CPU wheel
# this project's machines keep on disk; elsewhere, e.g.
# make test-deep TORCH="torch --index-url https://download.pytorch.org/whl/cpu"
TORCH ?= torch==2.13.0

.PHONY: demo reproduce test test-long test-deep lint bench warmup clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/qlwr reproduce --quick --out demo-output --resume

test: $(STAMP)
	$(BIN)/ruff check src tests
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -q -n 2 --durations=15

test-long: $(STAMP)
	$(BIN)/python -m pytest -q -m long

# Torch first, so that the extra's `torch>=2.1` is already met and pip fetches no
# CUDA build for it.
test-deep: $(STAMP)
	$(BIN)/python -m pip install --quiet $(TORCH)
	$(BIN)/python -m pip install --quiet -e '.[dev,deep]'
	$(BIN)/python -m pytest -q -m deep

lint: $(STAMP)
	$(BIN)/ruff check src tests
	$(BIN)/ruff format --check src tests
	$(BIN)/lint-imports

reproduce: $(STAMP)
	$(BIN)/qlwr reproduce --out reproduction --resume

bench: $(STAMP)
	$(BIN)/qlwr bench

warmup: $(STAMP)
	$(BIN)/qlwr warmup

clean:
	rm -rf $(VENV) demo-output .pytest_cache
