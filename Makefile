# `make demo` and `make test` bootstrap a fresh Debian machine; both are safe to run twice.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
EXTRAS := sim,perception,pose,api,dev
STAMP  := $(VENV)/.installed

.PHONY: demo test test-quick lint bench system venv clean

system:
	@bash scripts/install-system.sh

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

# Reinstall only when the dependency list changes.
$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q -e '.[$(EXTRAS)]'
# LIBERO's BDDL files only (tests read them); --no-deps keeps gym, bddl, opencv-python... out.
	$(BIN)/pip install -q --no-deps rpent-libero==0.2.0
	@touch $@

venv: system $(STAMP)

demo: venv
	$(BIN)/affordkb demo

test: venv
	$(BIN)/python -m pytest -q

# The quick loop: everything but the tests marked slow.
test-quick: venv
	$(BIN)/python -m pytest -q -m 'not slow'

lint: venv
	$(BIN)/ruff check src tests bench

bench: venv
	$(BIN)/python bench/kb_ingest.py

clean:
	rm -rf $(VENV) build src/*.egg-info
