# Quick start:  make reproduce   (set up .venv, install lindelta, run the paper's experiment)
#               make test        (set up .venv, install lindelta with test extras, run the suite)
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin
OUT    ?= results

.PHONY: setup reproduce test bench clean campaign

$(BIN)/.lindelta-installed: pyproject.toml
	@$(PYTHON) -c 'import sys; assert sys.version_info >= (3, 11), "lindelta needs Python 3.11+, found " + sys.version.split()[0]'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test]"
	@# compile the paper's runs once, now, into numba's on-disk cache (about a
	@# minute of CPU): the first make reproduce then loads it instead
	@echo "compiling lindelta's kernels for the paper's runs (once)..."
	$(BIN)/lindelta reproduce --out $(VENV)/lindelta-warm-up --force > /dev/null
	@touch $@

setup: $(BIN)/.lindelta-installed

# --force: replace only the files lindelta itself wrote in $(OUT) on an earlier run
reproduce: setup
	$(BIN)/lindelta reproduce --out $(OUT) --force

test: setup
	$(BIN)/python -m pytest

bench: setup
	$(BIN)/python benchmarks/run.py

# the hostile campaign of issue 13 (about 20 min; campaign/README.md)
campaign: setup
	nice -n 10 $(BIN)/python campaign/hostile.py --out campaign-results --force

clean:
	rm -rf $(VENV) build *.egg-info src/*.egg-info .pytest_cache
