PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test test-slow lint format bench clean

$(STAMP): pyproject.toml constraints.txt
	test -d $(VENV) || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -c constraints.txt torch==2.13.0
	$(BIN)/pip install -q -c constraints.txt -e '.[dev]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/hiercontrol run

test: $(STAMP)
	$(BIN)/pytest -q

test-slow: $(STAMP)
	$(BIN)/pytest -q -m slow

lint: $(STAMP)
	$(BIN)/ruff check hiercontrol tests examples
	$(BIN)/ruff format --check hiercontrol tests examples

format: $(STAMP)
	$(BIN)/ruff format hiercontrol tests examples
	$(BIN)/ruff check --fix hiercontrol tests examples

bench: $(STAMP)
	$(BIN)/hiercontrol bench control

clean:
	rm -rf $(VENV) build *.egg-info
