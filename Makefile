# Two entry points a new machine needs: `make run` and `make test`.
# Both create the virtual environment on first use.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test lint format bench bench-record docs clean cfw replay

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/rdc-emu run --out out

test: $(STAMP) cfw
	$(BIN)/ruff check rdc firmware_model tests benches
	$(BIN)/python -m pytest tests

lint: $(STAMP)
	$(BIN)/ruff check rdc firmware_model tests benches
	$(BIN)/ruff format --check rdc firmware_model tests benches

format: $(STAMP)
	$(BIN)/ruff format rdc firmware_model tests benches

bench: $(STAMP) cfw
	$(BIN)/python -m pip install --quiet -e '.[test,bench]'
	$(BIN)/python -m pytest benches -p no:cacheprovider --benchmark-only -o python_files="bench_*.py"

# The README's quoted outputs (its generated blocks) and docs/scenario.md, from the code.
docs: $(STAMP)
	PYTHONPATH=. $(BIN)/python docs/readme_blocks.py
	PYTHONPATH=. $(BIN)/python -m rdc.scenario > docs/scenario.md

# The figures of the last `make bench` (build/bench/results.json, untracked) become the
# reference that benches/README.md quotes.
bench-record:
	cp build/bench/results.json benches/reference.json

# C twin of the firmware (firmware_model/c, loaded by firmware_model/ctwin.py):
# shared libraries at -O0 and -O2, and the golden-vector replay program built
# with the undefined-behaviour and address sanitizers where the compiler has
# them.  Flags and sources are kept in step with firmware_model/ctwin.py
# (tests/test_ctwin.py checks).
CFW_DIR := firmware_model/c
CFW_ISR := cordic.c trig.c cmsis_atan2.c demod.c compensation.c tracking.c velocity.c monitors.c isr.c runner.c
CFW_LIB_SRC := $(addprefix $(CFW_DIR)/,$(CFW_ISR) layout.c)
CFW_REPLAY_SRC := $(CFW_LIB_SRC) $(CFW_DIR)/replay.c
CFW_DEPS := $(wildcard $(CFW_DIR)/*.c $(CFW_DIR)/*.h)
CFW_CFLAGS := -std=c99 -Wall -Wextra -Wpedantic
CFW_SANFLAGS := -O1 -g -fno-omit-frame-pointer -fsanitize=undefined,address -fno-sanitize-recover=all

cfw: build/libfw_O0.so build/libfw_O2.so build/replay_san

replay: build/replay

build/libfw_%.so: $(CFW_DEPS)
	@mkdir -p build
	$(CC) $(CFW_CFLAGS) -$* -fPIC -shared -o $@ $(CFW_LIB_SRC)

build/replay: $(CFW_DEPS)
	@mkdir -p build
	$(CC) $(CFW_CFLAGS) -O2 -o $@ $(CFW_REPLAY_SRC)

# Skipped (with a message) when the compiler lacks the sanitizers.
build/replay_san: $(CFW_DEPS)
	@mkdir -p build
	@if printf 'int main(void){return 0;}\n' | $(CC) $(CFW_SANFLAGS) -x c - -o build/.san-check 2>/dev/null \
	    && build/.san-check; then \
	  echo "$(CC) $(CFW_CFLAGS) $(CFW_SANFLAGS) -o $@ $(CFW_REPLAY_SRC)"; \
	  $(CC) $(CFW_CFLAGS) $(CFW_SANFLAGS) -o $@ $(CFW_REPLAY_SRC); \
	else \
	  echo "cfw: $(CC) cannot build or run -fsanitize=undefined,address: $@ skipped"; \
	fi; rm -f build/.san-check

clean:
	rm -rf $(VENV) build *.egg-info
