# Quick start: `make demo` (install + the paper's experiments) and `make test` (install + tests).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
OUT ?= out/demo

.PHONY: install demo test lint mutation clean

$(BIN)/larkit: pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test]'
	touch $(BIN)/larkit

install: $(BIN)/larkit

demo: install
	$(BIN)/larkit demo --out $(OUT)

test: install
	$(BIN)/python -m pytest -q

# Mutation testing of the safety-critical modules (docs/testing.md); not part of `make test`.
mutation: install
	$(BIN)/python -m pip install -q 'mutmut==3.10.0'  # mutant names (the equivalents' keys) depend on the version
	OPENBLAS_NUM_THREADS=1 nice -n 10 $(BIN)/python benchmarks/mutation.py --children 2 --workdir out/mutation-work --list-survivors --json out/mutation.json

lint: install
	$(BIN)/ruff check src tests benchmarks examples
	$(BIN)/ruff format --check src tests benchmarks examples
	$(BIN)/mypy

clean:
	rm -rf $(VENV) out
