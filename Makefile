# Quick start: `make demo` (set up and run the demo) and `make test` (set up and run the tests);
# `make test-fast` is the inner loop (about a minute: no torch, Ray or Chromium tests, none marked slow).
PYTHON ?= python3
TORCH_SPEC ?= torch==2.13.0
VENV := .venv
BIN := $(VENV)/bin
CORE := $(VENV)/.installed-core
DEV := $(VENV)/.installed-dev

.PHONY: demo test test-fast setup lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(CORE): pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e .
	touch $(CORE)

# torch is installed before the extras so that transformers does not pick a torch of its own. Where
# `pip install torch==2.13.0` would fetch a CUDA build (most machines), get the CPU wheel with
# `pip install torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu` (TORCH_SPEC below).
$(DEV): $(CORE)
	$(BIN)/pip install -q $(TORCH_SPEC)
	$(BIN)/pip install -q -e '.[dev,hf,openai,ray,train]'
	touch $(DEV)

setup: $(CORE)

demo: $(CORE)
	$(BIN)/fasteqa demo --out runs/demo

test: $(DEV)
	bash tools/test_setup.sh
	OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest tests

test-fast: $(DEV)
	OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest tests --fast

lint: $(DEV)
	$(BIN)/ruff check src tests benchmarks tools

clean:
	rm -rf $(VENV) runs .pytest_cache
