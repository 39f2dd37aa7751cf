# Two commands do all the set-up on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test lint bench images clean

# the C extension is built by the install: a change to its source reinstalls too
$(STAMP): pyproject.toml setup.py src/motionsphere/io/_ctext.c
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

# docs/images/viewer.png is the last screenshot of the browser test (Playwright driving a headless
# chromium against `motionsphere view`); the test itself writes only into its temporary directory.
images: $(STAMP)
	@test -x /usr/bin/chromium || { echo "make images: needs /usr/bin/chromium" >&2; exit 1; }
	MOTIONSPHERE_VIEWER_PNG=$(CURDIR)/docs/images/viewer.png $(PY) -m pytest -q \
		tests/test_viewer_browser.py::test_view_in_real_browser

clean:
	rm -rf $(VENV) demo-output
