# The commands people run. `make install` once, then the others.
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: install demo test test-expensive lint format typecheck docs check bench-cartpole

install:
	python3.11 -m venv $(VENV) && $(VENV)/bin/pip install -c constraints.txt ./packaging/opencv-python-shim -e ".[all,dev]"

demo:
	$(VENV)/bin/noisy-a3c

test:
	$(PY) -m pytest

test-expensive:
	$(PY) -m pytest -m expensive

lint:
	$(VENV)/bin/ruff check . && $(VENV)/bin/ruff format --check .

format:
	$(VENV)/bin/ruff check --fix . && $(VENV)/bin/ruff format .

typecheck:
	$(VENV)/bin/mypy

docs:
	$(VENV)/bin/mkdocs build --strict

check: lint typecheck test

bench-cartpole:
	$(PY) -m benchmarks.cartpole_steps
