# vwsim: `make test` and `make run` work on a fresh machine (they create .venv themselves).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: test run validate bench reproduce clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2

run: $(STAMP)
	$(BIN)/vwsim run configs/quickstart.toml -o runs/quickstart

validate: $(STAMP)
	$(BIN)/python -m pytest -q -m validate

bench: $(STAMP)
	$(BIN)/python scripts/bench.py

reproduce: $(STAMP)
	$(BIN)/python scripts/reproduce.py $(ARGS)

clean:
	rm -rf $(VENV) runs .pytest_cache
