# mustpass: `make demo` runs the main job, `make test` runs the tests.
# Both create .venv when it is missing and install the package with what it needs.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test bench clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,learn]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/mustpass solve examples/figure3.json --start 3 --end 1 --mandatory 0,6 --plot out/demo.png
	$(VENV)/bin/mustpass solve examples/figure3.json --start 3 --end 1 --mandatory 0,6 --json

test: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) -m pip install --quiet -e '.[dev,bench]'
	$(PY) -m pip install --quiet --no-deps 'python-tsp>=0.4,<1'
	$(PY) benchmarks/exact.py

clean:
	rm -rf $(VENV) out .pytest_cache
