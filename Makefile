# mustpass: `make demo` runs the main job, `make test` runs the tests.
# Both create .venv when it is missing and install the package with what it needs.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test bench docs clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,learn]'
	touch $(STAMP)

# The paper's pipeline on one scenario: generate, label (paper solver, 3 s), Lemma 1
# dataset, train the GCN probe, evaluate reference vs probing. Resumable: run it again
# after an interruption. SCENARIO=exploration for the 22-node graph; FULL=1 for the
# paper's sizes (more instances per pair, the paper's evaluation counts; hours).
SCENARIO ?= maneuver
RUN      := runs/$(SCENARIO)$(if $(FULL),-full,)
GENFLAGS := $(if $(FULL),--decimation 0.8 --per-pair 6,)
EVALFLAGS := $(if $(FULL),,--per-cardinality 10)
MP       := $(VENV)/bin/mustpass

demo: $(STAMP)
	$(MP) solve examples/figure3.json --start 3 --end 1 --mandatory 0,6 --plot out/demo.png
	test -f $(RUN)/manifest.json || $(MP) generate $(SCENARIO) --out $(RUN) $(GENFLAGS)
	$(MP) label $(RUN) --solver paper --time-limit 3
	$(MP) dataset $(RUN) --out $(RUN)/data.parquet
	$(MP) train $(RUN)/data.parquet --out $(RUN)/model
	$(MP) evaluate $(SCENARIO) --model $(RUN)/model --out $(RUN)/evaluation --workers 2 $(EVALFLAGS)
	@echo "plots: $(RUN)/model/loss.png $(RUN)/model/accuracy.png $(RUN)/evaluation/solved_vs_time.png out/demo.png"

test: $(STAMP)
	$(PY) -m pytest -q -rs

# The library's own benchmarks, each in its quick mode, into out/bench/ (every file
# starts with its stamp line: commit, command, date, CPU). The committed full-size
# results in benchmarks/results/ come from each script's documented command, run on a
# clean checkout. Takes about 21 min on 2 cores that other work shared (exact 1,
# search 2.7, incumbent 1.8, planner 1.9, service 1.6, calibrate 1.5, clocks 6.7,
# crosscheck 0.8, fuzz 3.4 min; the fresh processes of clocks and planner --cold
# cost most); less on idle cores.
BENCH := out/bench
bench: $(STAMP)
	$(PY) -m pip install --quiet -e '.[dev,bench]'
	$(PY) -m pip install --quiet --no-deps 'python-tsp>=0.4,<1'
	mkdir -p $(BENCH)
	$(PY) benchmarks/exact.py --quick --seeds 2 --out $(BENCH)
	$(PY) benchmarks/search.py --quick --out $(BENCH)
	$(PY) benchmarks/incumbent.py --quick --out $(BENCH)/incumbent
	$(PY) benchmarks/incumbent_tsplib.py --quick --out $(BENCH)/incumbent_tsplib
	$(PY) benchmarks/planner.py --quick --cold --out $(BENCH)/planner.md
	$(PY) benchmarks/service_load.py --quick --out $(BENCH)/service_load.md
	$(PY) benchmarks/calibrate.py --quick --out $(BENCH)/calibration.json
	$(PY) benchmarks/clocks.py --quick --out $(BENCH)/clocks.md
	$(PY) benchmarks/crosscheck.py --n 200 --out $(BENCH)/crosscheck.md
	$(PY) benchmarks/fuzz_volume.py --scale 1 --out $(BENCH)/fuzz.md
	$(PY) benchmarks/missions_crosscheck.py --quick --out $(BENCH)/missions_crosscheck.md
	$(PY) benchmarks/missions_walks.py --quick --out $(BENCH)/missions_walks.md
	$(PY) benchmarks/missions_choices.py --quick --out $(BENCH)/missions_choices.md
	$(PY) benchmarks/service_crash.py --quick --out $(BENCH)/service_crash.md
	@echo "results: $(BENCH)/"

# The documentation site (mkdocs.yml, pages in docs/): built into site/ with
# --strict, so a broken link or a missing API reference fails the build.
DOCSTAMP := $(VENV)/.docs-installed

$(DOCSTAMP): $(STAMP) pyproject.toml
	$(PY) -m pip install --quiet -e '.[docs]'
	touch $(DOCSTAMP)

docs: $(DOCSTAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --site-dir site

clean:
	rm -rf $(VENV) out .pytest_cache
