# benchctl: every target makes its own virtual environment first (Python >= 3.11, pip, make).
VENV ?= .venv
PYTHON ?= python3
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
REFDATA ?= $(abspath ../shared/data)

.PHONY: demo test lint bench clean firmware

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

## demo: the main job on the simulated bench
demo: $(STAMP)
	$(VENV)/bin/benchctl demo

## firmware: the AVR DAQ board firmware (firmware/build/bdaq.elf, .hex; prints flash and RAM),
## its portable core for the host tests and, with libsimavr-dev, the simavr harness
firmware:
	$(MAKE) -C firmware

## test: the whole test suite (the UIUC and RCbenchmark tests read the copies in
## benchctl/data/reference; the Tyto and ENAC ones BENCHCTL_REFDATA, default ../shared/data);
## the firmware is built first where avr-gcc is installed (its tests skip without it, outside CI)
test: $(STAMP)
	@if command -v avr-gcc >/dev/null 2>&1; then $(MAKE) -C firmware; \
	else echo "avr-gcc not found: the firmware tests will be skipped (CI installs it: .ci/run)"; fi
	BENCHCTL_REFDATA=$${BENCHCTL_REFDATA:-$(REFDATA)} $(PY) -m pytest

## lint: ruff (style, dead noqa markers, complexity), mypy, and the import contract (layers)
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy benchctl models estimation hw_sim
	$(VENV)/bin/lint-imports

## bench: the benchmark scripts (minutes; figures go in the README)
bench: $(STAMP)
	$(PY) benchmarks/acquisition_rates.py
	$(PY) benchmarks/alignment_sim.py
	$(PY) benchmarks/timesync_synthetic.py
	$(PY) benchmarks/settling.py
	$(PY) benchmarks/trip_latency.py
	$(PY) benchmarks/fit_speed.py
	$(PY) benchmarks/fit_coverage.py
	BENCHCTL_REFDATA=$${BENCHCTL_REFDATA:-$(REFDATA)} $(PY) benchmarks/operating_point_tyto.py
	$(PY) benchmarks/read_flightlog.py
	$(PY) benchmarks/wind_speed.py
	$(PY) benchmarks/sim_speed.py
	$(PY) benchmarks/aero_coverage.py --seeds 20
	test -f out/demo.db || $(VENV)/bin/benchctl demo
	$(PY) benchmarks/report_time.py --db out/demo.db
	$(PY) benchmarks/wind_accuracy.py --seeds 9
	$(PY) benchmarks/recon_coverage.py --shots 30
	$(PY) benchmarks/dragpolar_table.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache
