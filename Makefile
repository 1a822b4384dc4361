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
	$(BIN)/ruff check vwsim scripts tests
	$(BIN)/python -m pytest -q -n 2

QUICKSTART := runs/quickstart

# A completed quickstart is left alone; an interrupted one is resumed (--resume with no
# checkpoint yet starts from the beginning).
run: $(STAMP)
	@if $(BIN)/python -c 'import json, sys; sys.exit(json.load(open(sys.argv[1])).get("status") != "completed")' \
			$(QUICKSTART)/summary.json 2>/dev/null; then \
		echo "$(QUICKSTART) holds a completed quickstart run: nothing to do (remove the folder to run it again)"; \
	else \
		echo "$(BIN)/vwsim run configs/quickstart.toml -o $(QUICKSTART) --resume"; \
		$(BIN)/vwsim run configs/quickstart.toml -o $(QUICKSTART) --resume; \
	fi

validate: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 -m validate

bench: $(STAMP)
	$(BIN)/python scripts/bench.py

reproduce: $(STAMP)
	$(BIN)/python scripts/reproduce.py $(ARGS)

# runs/ holds results and stays; numba's on-disk kernel cache (__pycache__/*.nbi, *.nbc) goes.
clean:
	rm -rf $(VENV) .pytest_cache
	find . -path ./runs -prune -o -type f \( -name '*.nbi' -o -name '*.nbc' \) -exec rm -f {} +
