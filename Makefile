# Two commands do all the set-up on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[viewer,test]'
	touch $(STAMP)

# demo-output/ belongs to this target, so a second `make demo` replaces the first (--force).
demo: $(STAMP)
	$(VENV)/bin/motionsphere demo -o demo-output --force

test: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks
	$(PY) -m pytest -q

bench: $(STAMP)
	$(VENV)/bin/motionsphere bench

clean:
	rm -rf $(VENV) demo-output
