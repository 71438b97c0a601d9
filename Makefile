PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LOCK := requirements.lock

.PHONY: run test test-slow lint typecheck format bench lock clean

# The environment is the lock file, exactly; pyproject's bounds only say what else may work.
$(STAMP): pyproject.toml $(LOCK)
	test -d $(VENV) || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q "$$(grep '^pip==' $(LOCK))"
	$(BIN)/pip install -q "$$(grep '^torch==' $(LOCK))"  # the CPU wheel on disk, first
	$(BIN)/pip install -q -r $(LOCK)
	$(BIN)/pip install -q --no-deps -e .
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/hiercontrol run

test: $(STAMP)
	$(BIN)/pytest -q

test-slow: $(STAMP)
	$(BIN)/pytest -q -m slow

lint: $(STAMP)
	$(BIN)/ruff check hiercontrol tests examples experiments
	$(BIN)/ruff format --check hiercontrol tests examples experiments

# mypy over hiercontrol/ (pyproject's [tool.mypy]: the pydantic plugin, no stubs for mujoco,
# pinocchio, rsl-rl or warp)
typecheck: $(STAMP)
	$(BIN)/mypy

format: $(STAMP)
	$(BIN)/ruff format hiercontrol tests examples experiments
	$(BIN)/ruff check --fix hiercontrol tests examples experiments

bench: $(STAMP)
	$(BIN)/hiercontrol bench control

# A new lock: the newest releases inside pyproject's bounds, in a throw-away venv. Run
# `make test` and the evaluation on it before committing (docs/install.md).
lock:
	rm -rf .venv-lock && $(PY) -m venv .venv-lock
	.venv-lock/bin/pip install -q --upgrade pip
	.venv-lock/bin/pip install -q "torch==$$(grep '^torch==' $(LOCK) | cut -d= -f3)"
	.venv-lock/bin/pip install -q -e '.[dev]'
	{ sed -n '1,2p' $(LOCK); \
	  echo "# Made with Python $$(.venv-lock/bin/python -c 'import platform; print(platform.python_version())') on $$(uname -m)."; \
	  echo "pip==$$(.venv-lock/bin/pip --version | cut -d' ' -f2)"; \
	  .venv-lock/bin/pip freeze --exclude-editable | grep -v '^hiercontrol' \
	  | sed 's/^torch==\([0-9.]*\)+cpu$$/torch==\1/'; } > $(LOCK).new
	mv $(LOCK).new $(LOCK) && rm -rf .venv-lock

clean:
	rm -rf $(VENV) build *.egg-info
