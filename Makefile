# One-command entry points. Each creates .venv (Python 3.11) and installs the package with
# the extras it needs ([workflow]; also [test] for test, test-slurm, lint), constrained by
# the lock environment.txt, when missing, so they work on a fresh clone.
#
#   make reproduce                               # whole paper, data from CMU's site
#   make reproduce MIRROR=../shared/cmu-mocap    # data from a local mirror (or base URL)
#   make test                                    # the test suite
#   make lint                                    # ruff format --check and ruff check

PYTHON ?= python3.11
VENV ?= .venv
BIN := $(VENV)/bin
CORES ?= all
MIRROR ?=
# A partial mirror lacks some trials: skipping them (with a record in every table and the
# report) is what a mirror run needs; a run against CMU's site keeps the strict default.
ifneq ($(strip $(MIRROR)),)
RUN_ENV := AEDMP_DATA_MIRROR=$(abspath $(MIRROR)) AEDMP_SKIP_UNAVAILABLE=1
endif

.PHONY: reproduce compile test test-slurm lint readme dry-run clean-results

# Two stamps: reproducing needs the [workflow] extras only; the tests, lint and the SLURM
# check also need [test] (scipy, the reference DMP libraries, ruff, ...), installed on top.
# pip's own byte-compilation runs file by file on one core (a third of a fresh install's
# time, torch being ~750 MB of modules); compileall -j 0 does the same on every core. Like
# pip, it skips what does not compile (test fixtures of some packages), hence the `|| true`.
PIP_INSTALL = $(BIN)/python -m pip install --no-compile -c environment.txt
SITE_COMPILE = $(BIN)/python -m compileall -q -j 0 \
	"$$($(BIN)/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')" >/dev/null || true

$(BIN)/.aedmp-installed: environment.txt pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "need $(PYTHON) (Python 3.11) on PATH, or set PYTHON=..."; exit 1; }
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(PIP_INSTALL) -e '.[workflow]'
	$(SITE_COMPILE)
	touch $@

$(BIN)/.aedmp-test-installed: $(BIN)/.aedmp-installed
	$(PIP_INSTALL) -e '.[workflow,test]'
	$(SITE_COMPILE)
	touch $@

# Byte-compiled once, not by every job: where PYTHONDONTWRITEBYTECODE is set (as on this
# project's machines) each of the workflow's ~180 jobs would otherwise compile the package
# modules it imports anew (measured ~0.4 s a job). Only changed modules are recompiled.
compile: $(BIN)/.aedmp-installed
	$(BIN)/python -m compileall -q src/aedmp

reproduce: $(BIN)/.aedmp-installed compile
	$(RUN_ENV) PATH="$(abspath $(BIN)):$$PATH" $(BIN)/snakemake --cores $(CORES)
	$(RUN_ENV) PATH="$(abspath $(BIN)):$$PATH" $(BIN)/snakemake --cores 1 --report results/report.html

test: $(BIN)/.aedmp-test-installed compile
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/python -m pytest -q -m "not slurm"

# The workflow through sbatch on a single-node SLURM cluster started on this host
# (tests/test_slurm.py; .ci/run installs slurm-wlm and munge and runs it after `make test`).
test-slurm: $(BIN)/.aedmp-test-installed compile
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/python -m pytest -q -m slurm

lint: $(BIN)/.aedmp-test-installed
	$(BIN)/ruff format --check .
	$(BIN)/ruff check .

dry-run: $(BIN)/.aedmp-installed
	$(RUN_ENV) PATH="$(abspath $(BIN)):$$PATH" $(BIN)/snakemake -n

clean-results:
	rm -rf results/data results/metrics results/models results/tables results/figures results/calibration logs results/benchmarks

# The README's results summary, regenerated from results/REPORT.md (after `make reproduce`).
readme: $(BIN)/.aedmp-installed
	$(BIN)/aedmp update-readme --report results/REPORT.md --readme README.md
