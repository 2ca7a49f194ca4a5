# Quick start: `make demo` and `make test`, each sets itself up on a fresh clone.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
BIN    := $(VENV)/bin

.PHONY: demo test lint samples bench install install-test clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(PY)
	$(PY) -m pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(PY)
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@ $(VENV)/.installed

install: $(VENV)/.installed
install-test: $(VENV)/.installed-test

demo: install
	$(BIN)/indicial ensemble sample_logs --aircraft paper-table3 --out out/demo --jobs 2

# the suite spread over the machine's cores (pytest-xdist): on a 2-core machine pytest took 285 s with two workers, 406 s in one;
# loadgroup keeps a file marked xdist_group on one worker (tests/test_readme.py: its fixtures run every README example).
# One BLAS thread per process: the workers already fill the cores, and OpenBLAS's own threads (one per core in every
# worker, and in every process a test's ensemble starts) spin against each other: test_first_hour_third, test_report_maneuvers
# and test_command_fuzz under -n 2 took 62 and 64 s (115, 118 s of CPU) against 54 and 51 s (98, 93 s) with one thread,
# run alternately on one 2-core machine (whose speed drifts by a third over an hour: compare only such pairs).
test: lint
	OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 $(PY) -m pytest -q -n auto --dist loadgroup

# mypy cannot follow the package-dir mapping, so it reads the rooms through links laid
# out as they install (build/typecheck/indicial/ingest -> ingest/, ...).
TYPED := build/typecheck/indicial
lint: install-test
	$(BIN)/ruff check .
	rm -rf $(TYPED) && mkdir -p $(TYPED)
	ln -s $(CURDIR)/indicial/__init__.py $(CURDIR)/indicial/py.typed $(TYPED)/
	for room in ingest model synth pipeline; do [ -d $$room ] && ln -s $(CURDIR)/$$room $(TYPED)/$$room; done; true
	cd build/typecheck && $(CURDIR)/$(BIN)/mypy -p indicial

samples: install
	$(BIN)/indicial campaign sample_logs/campaign.toml --out sample_logs

# every suite, or some: make bench BENCH="ingest campaign" (sizes: INDICIAL_BENCH_MB,
# INDICIAL_BENCH_FORMATS, INDICIAL_BENCH_CAMPAIGN; see bench/RESULTS.md)
bench: install-test
	$(PY) -m bench $(BENCH)

clean:
	rm -rf out .pytest_cache
