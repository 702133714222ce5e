# One-command entry points. Both create .venv from environment.txt (Python 3.11) and
# install the package when missing, so they work on a fresh clone.
#
#   make reproduce                               # whole paper, data from CMU's site
#   make reproduce MIRROR=../shared/cmu-mocap    # data from a local mirror (or base URL)
#   make test                                    # the test suite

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

.PHONY: reproduce test report dry-run clean-results

$(BIN)/.aedmp-installed: environment.txt pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "need $(PYTHON) (Python 3.11) on PATH, or set PYTHON=..."; exit 1; }
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade-strategy only-if-needed -r environment.txt
	$(BIN)/python -m pip install --no-deps -e .
	touch $@

reproduce: $(BIN)/.aedmp-installed
	$(RUN_ENV) PATH="$(abspath $(BIN)):$$PATH" $(BIN)/snakemake --cores $(CORES)
	$(RUN_ENV) PATH="$(abspath $(BIN)):$$PATH" $(BIN)/snakemake --cores 1 --report results/report.html

test: $(BIN)/.aedmp-installed
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/python -m pytest -q

dry-run: $(BIN)/.aedmp-installed
	$(RUN_ENV) PATH="$(abspath $(BIN)):$$PATH" $(BIN)/snakemake -n

clean-results:
	rm -rf results/data results/metrics results/models results/tables results/figures results/calibration logs results/benchmarks
