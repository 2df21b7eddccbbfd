# The reduction as a dependency graph: raw recordings -> ingested SI CSV -> stage results (JSON)
# -> tables -> report. `make` bootstraps .venv and builds everything; `make test` runs the tests.
# `make RAW=/path/to/campaign` reduces another campaign laid out like raw/ (a folder with an
# experiments.toml manifest); its outputs go below build/<campaign>/, never into reports/.

# No .DELETE_ON_ERROR: the engine writes every output atomically (a temporary file renamed into
# place), so a failed or killed run leaves the old outputs whole; make deleting its targets
# would remove committed tables and the report.
.SUFFIXES:
.DEFAULT_GOAL := all

PYTHON ?= python3
VENV ?= .venv
RAW ?= raw
CAMPAIGN := $(notdir $(abspath $(RAW)))
BUILD ?= build/$(CAMPAIGN)
REPORTS ?= $(if $(filter $(abspath raw),$(abspath $(RAW))),reports,$(BUILD)/reports)

# The bootstrap stamp: .venv exists and holds the tested pins. Tests that drive make with an
# interpreter of their own set BOOTSTRAP= and PIPELINE=.
BOOTSTRAP ?= $(VENV)/.installed
PIPELINE ?= $(VENV)/bin/python -m pipeline
# The virtual laboratory has its own command line, apart from the reduction's.
LAB ?= $(VENV)/bin/python -m pipeline.lab
# The tests run on TEST_JOBS processes (pytest-xdist; 2: the 2-CPU budget of make test).
TEST_JOBS ?= 2
PYTEST ?= $(VENV)/bin/python -m pytest -n $(TEST_JOBS)

# The campaign engine (`pipeline reduce`, pipeline/campaign/) reduces the recordings on a pool
# of worker processes: `make -j N` or JOBS=N sets their number (default: every CPU), and
# SCHEDULER=tcp://host:8786 reduces on that Dask cluster instead. Each worker keeps its numerical
# libraries on one thread (BLAS threads of parallel workers oversubscribe the CPUs: a
# 4,000-recording campaign on two took 60 % longer). Set them in the environment to override.
JOBS ?= $(patsubst -j%,%,$(filter -j%,$(MAKEFLAGS)))
SCHEDULER ?=
export OMP_NUM_THREADS ?= 1
export OPENBLAS_NUM_THREADS ?= 1
export MKL_NUM_THREADS ?= 1
# Byte-identical outputs on other CPUs: OpenBLAS picks its kernels by CPU and NumPy its SIMD loops
# (exp, sin, cosh...), and those of different CPUs round differently in the last bit, which the
# FE's stiffness (condition number about 1e11) turns into 1e-7 and a printed digit can show. Every
# x86-64 CPU with AVX2 runs the same kernels and loops (AVX-512's left out), so the committed raw/
# and reports/ are what `make` writes there too. Set them in the environment to override.
ifneq ($(shell grep -qsw avx2 /proc/cpuinfo && echo avx2),)
export OPENBLAS_CORETYPE ?= Haswell
export NPY_DISABLE_CPU_FEATURES ?= X86_V4 AVX512_ICL AVX512_SPR
endif

# The reduction's own code: results are rebuilt when it changes (the lab and the benchmarks are
# not part of it; the engine's code digest, pipeline/digest.py, leaves out the same).
STAGE_SRC := $(filter-out pipeline/lab/% pipeline/bench/%,$(wildcard pipeline/*.py pipeline/*/*.py pipeline/*/*/*.csv))

# Verbs only; every other target is a file.
.PHONY: all test test-fast fuzz help clean raw bench


$(VENV)/.installed: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet -c constraints.txt -e '.[test]'
	touch $@

# The campaign as make sees it: the manifest and every file of the campaign folder, the
# reduction's code and the bootstrap in; the summary of a complete run out. The engine keeps the
# finer graph itself (one result per recording, keyed on the content of what it was computed
# from), so a changed recording is reduced again and the others are not; it writes every output
# atomically and its summary (campaign.json, refusals too). The stamp is touched only after a
# run that refused nothing, so after a refusal the next `make` runs the engine again.
RAW_FILES := $(shell find $(RAW) -type f ! -name '.*' 2>/dev/null | sed 's/ /\\ /g')
REDUCED := $(BUILD)/.reduced

all: $(BOOTSTRAP) $(REDUCED) ## bootstrap .venv and reduce the campaign RAW (raw/) to its tables and report

$(REDUCED): $(RAW_FILES) $(STAGE_SRC) $(BOOTSTRAP)
	$(PIPELINE) reduce $(RAW) --build $(BUILD) --reports $(REPORTS) $(if $(JOBS),--jobs $(JOBS)) $(if $(SCHEDULER),--scheduler $(SCHEDULER))
	touch $@

BENCH_STAMP := $(VENV)/.bench-installed
$(BENCH_STAMP): pyproject.toml constraints.txt $(BOOTSTRAP)
	$(VENV)/bin/python -m pip install --quiet -c constraints.txt -e '.[test,bench]'
	touch $@

bench: $(BENCH_STAMP) ## benchmarks: accuracy against the CRLB, speed against sdypy-EMA, campaign scaling -> reports/bench/
	OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 TQDM_DISABLE=1 \
	  $(VENV)/bin/python -m pipeline.bench reports/bench $(BENCH_PARTS)

test: $(BOOTSTRAP) ## bootstrap .venv and run the test suite
	$(PYTEST)

test-fast: $(BOOTSTRAP) ## the tests not marked slow (under a minute)
	$(PYTEST) -m "not slow"

fuzz: $(BOOTSTRAP) ## a long fuzzing run of the readers (thousands of mutated files per format)
	HYPOTHESIS_PROFILE=fuzz $(PYTEST) tests/test_fuzz.py

raw: $(BOOTSTRAP) ## re-create the recordings of raw/ in the virtual laboratory (byte-identical)
	$(LAB) recreate $(RAW)

clean: ## remove build outputs (keeps .venv and the committed reports)
	rm -rf build

help: ## list the targets
	@echo "Targets:"
	@grep -E '^[a-z]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/^([a-z]+):.*## (.*)/  \1\t\2/' | expand -t 12
	@echo "Variables: RAW=$(RAW) (campaign folder), BUILD=$(BUILD), REPORTS=$(REPORTS),"
	@echo "  JOBS (worker processes; make -j N sets it), SCHEDULER (a Dask scheduler address)"
