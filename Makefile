# One-command entry points. Each creates .venv (Python 3.11) and installs the package with
# the extras it needs ([workflow]; also [test] for test, test-slurm, lint), constrained by
# the lock environment.txt, when missing, so they work on a fresh clone.
#
#   make reproduce                               # whole paper, data from CMU's site
#   make reproduce MIRROR=../shared/cmu-mocap    # data from a local mirror (or base URL)
#   make reproduce PROFILE=ci                    # the tiny ci configuration (a few minutes)
#   make reproduce CONFIG=config/full.yaml       # every CMU trial of each movement
#   make test                                    # the test suite
#   make lint                                    # ruff, snakemake --lint, snakefmt --check
#
# TORCH_INDEX: the wheel index torch is installed from (default: PyTorch's CPU wheels);
# TORCH_INDEX= leaves it to pip's own index (PyPI's Linux wheel is the CUDA build), or give
# a CUDA index, e.g. TORCH_INDEX=https://download.pytorch.org/whl/cu128.

PYTHON ?= python3.11
VENV ?= .venv
BIN := $(VENV)/bin
CORES ?= all
MIRROR ?=
PROFILE ?=
CONFIG ?=
TORCH_INDEX ?= https://download.pytorch.org/whl/cpu

# Bad arguments stop here, before anything is installed or run, with one line (exit 2).
ifneq ($(strip $(MIRROR)),)
ifeq ($(filter http://% https://%,$(MIRROR)),)
ifeq ($(wildcard $(MIRROR)/subjects/.),)
$(error MIRROR=$(MIRROR): no folder $(MIRROR)/subjects (expected a folder with CMU's layout, subjects/NN/NN_TT.amc, or an http(s) base URL))
endif
RUN_ENV := AEDMP_DATA_MIRROR=$(abspath $(MIRROR))
else
RUN_ENV := AEDMP_DATA_MIRROR=$(MIRROR)
endif
# A partial mirror lacks some trials of config/full.yaml: skipping them (with a record in
# every table and the report) is what a mirror run needs; CMU's site keeps the strict default.
RUN_ENV += AEDMP_SKIP_UNAVAILABLE=1
endif
ifneq ($(strip $(PROFILE)),)
ifeq ($(wildcard workflow/profiles/$(PROFILE)/config.yaml),)
$(error PROFILE=$(PROFILE): no workflow/profiles/$(PROFILE)/config.yaml (profiles: $(notdir $(wildcard workflow/profiles/*))))
endif
SNAKEMAKE_ARGS += --workflow-profile profiles/$(PROFILE)
endif
ifneq ($(strip $(CONFIG)),)
ifeq ($(wildcard $(CONFIG)),)
$(error CONFIG=$(CONFIG): no such file (expected a YAML file of overrides, e.g. config/full.yaml))
endif
# A --configfile on the command line replaces the profile's list, so the ci profile's own
# overrides are named again (config/config.yaml is the Snakefile's and always comes first).
SNAKEMAKE_ARGS += --configfile $(if $(filter ci,$(PROFILE)),config/ci.yaml) $(CONFIG)
endif

.PHONY: reproduce compile test test-faults test-slurm lint readme dry-run clean-results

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
	$(BIN)/python tools/install_torch.py --index "$(TORCH_INDEX)" --constraints environment.txt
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
	$(RUN_ENV) PATH="$(abspath $(BIN)):$$PATH" $(BIN)/snakemake --cores $(CORES) $(SNAKEMAKE_ARGS)
	$(RUN_ENV) PATH="$(abspath $(BIN)):$$PATH" $(BIN)/snakemake --cores 1 $(SNAKEMAKE_ARGS) --report results/report.html

test: $(BIN)/.aedmp-test-installed compile
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/python -m pytest -q -m "not slurm and not faults" --durations=10

# The fault matrix (tests/test_faults.py, docs/faults.md): the workflow under injected
# faults (killed jobs, interrupts, a full tmpfs as root, damaged files, a failing server).
test-faults: $(BIN)/.aedmp-test-installed compile
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/python -m pytest -q -rs -m faults --durations=10

# The workflow through sbatch on a single-node SLURM cluster started on this host
# (tests/test_slurm.py; .ci/run installs slurm-wlm and munge and runs it after `make test`).
# The SLURM and local wall times (and the machine's load) go to benchmarks/results/slurm_ratio.json.
test-slurm: $(BIN)/.aedmp-test-installed compile
	AEDMP_SLURM_RATIO_FILE="$(abspath benchmarks/results/slurm_ratio.json)" PATH="$(abspath $(BIN)):$$PATH" $(BIN)/python -m pytest -q -m slurm

# snakemake --lint exits 1 on any lint (it reads the default workflow profile, as a run
# does); snakefmt --check (settings: pyproject.toml's [tool.snakefmt]) exits 1 where it
# would reformat the Snakefile or a rule file: `snakefmt Snakefile workflow/` fixes that.
lint: $(BIN)/.aedmp-test-installed
	$(BIN)/ruff format --check .
	$(BIN)/ruff check .
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/snakemake --lint
	$(BIN)/snakefmt --check Snakefile workflow/

dry-run: $(BIN)/.aedmp-installed
	$(RUN_ENV) PATH="$(abspath $(BIN)):$$PATH" $(BIN)/snakemake -n $(SNAKEMAKE_ARGS)

clean-results:
	rm -rf results/data results/metrics results/models results/tables results/figures results/calibration logs results/benchmarks

# The generated results blocks of README.md (Table I, the reading verdict) and
# docs/studies.md (every other study), regenerated from results/REPORT.md (after `make reproduce`).
readme: $(BIN)/.aedmp-installed
	$(BIN)/aedmp update-readme --report results/REPORT.md --readme README.md --studies docs/studies.md
