# Two entry points for a new user (see README.md): `make solve` and `make test`.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: install solve test lint clean reproduce schemas

$(BIN)/mh370nlp: pyproject.toml requirements-lock.txt
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -r requirements-lock.txt
	$(BIN)/pip install -q --no-deps -e .
	@touch $@

install: $(BIN)/mh370nlp

solve: install
	$(BIN)/mh370nlp solve problems/pleter2016.toml -o out/solution.json

test: install
	$(BIN)/python -m pytest -q

lint: install
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

clean:
	rm -rf $(VENV) out .pytest_cache

schemas: install  # the output documents' JSON Schemas, generated from their models
	$(BIN)/python -m mh370nlp.results.reference

reproduce: install
	$(BIN)/python scripts/reproduce.py
