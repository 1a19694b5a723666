# Two entry points a new machine needs: `make run` and `make test`.
# Both create the virtual environment on first use.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test lint format bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/rdc-emu run --out out

test: $(STAMP)
	$(BIN)/ruff check rdc firmware_model tests benches
	$(BIN)/python -m pytest tests

lint: $(STAMP)
	$(BIN)/ruff check rdc firmware_model tests benches
	$(BIN)/ruff format --check rdc firmware_model tests benches

format: $(STAMP)
	$(BIN)/ruff format rdc firmware_model tests benches

bench: $(STAMP)
	$(BIN)/python -m pytest benches -p no:cacheprovider --benchmark-only -o python_files="bench_*.py"

clean:
	rm -rf $(VENV) build *.egg-info
