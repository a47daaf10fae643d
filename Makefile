# Quick start: `make demo` (main job on the bundled data) and `make test` (the whole suite).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.pchands-installed

.PHONY: demo test profile clean

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; assert sys.version_info >= (3, 11), "Python 3.11+ is needed, found " + sys.version.split()[0]'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test,convert]'
	@touch $@

demo: $(STAMP)
	$(BIN)/pchands demo --out out/demo --overwrite

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -q

profile: $(STAMP)
	$(BIN)/pchands profile fk

clean:
	rm -rf $(VENV) out
