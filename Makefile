# Quick start: `make demo` and `make test`. Both bootstrap .venv/ from the pinned lock files.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test test-fast test-loaded bench clean browser

$(STAMP): requirements.lock requirements-dev.lock requirements-firmware.lock pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps -r requirements.lock -r requirements-dev.lock
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --upgrade --target $(VENV)/micropython-stubs \
		-r requirements-firmware.lock
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps -e .
	touch $(STAMP)

# the checkout's modules as bytecode: an editable install compiles none, and where
# PYTHONDONTWRITEBYTECODE is set no import writes them, so every command would compile the package
# again at its start (0.3 s of a 1.5-s campaign); stale ones are recompiled in memory as usual
PYC = $(PY) -m compileall -q src/gyrocompass > /dev/null

demo: $(STAMP)
	$(PYC)
	$(PY) -m gyrocompass.demo

# the live view's browser tests need a Chromium: Debian's, installed where it is missing and can be
browser:
	@bash tools/ensure_chromium.sh

# the compiled kernels into numba's cache once, before the suite's workers would each compile them
WARM = $(PY) tools/warm_kernels.py

# the whole suite, what CI runs, on both cores: six workers on two, since a good part of the
# suite waits on real time or on the processes it starts, and beside other load (CI's machines
# are loaded) more workers hold more of the cores (beside a hog, alternated: 3:47 with six
# against 4:21 with four, the CPU time alike; 3:17 and 3:49 with five against 3:40 and 4:31)
SUITE = $(PY) -m pytest -q -n 6 --dist loadgroup
test: $(STAMP) browser
	$(PYC)
	$(WARM)
	$(SUITE)

# the same beside a process spinning on a core (CI's machines are loaded): its time and CPU
test-loaded: $(STAMP) browser
	$(PYC)
	$(WARM)
	$(PY) tools/beside_hog.py --hogs 1 -- $(SUITE)

# for iteration: everything but the tests marked slow (statistics over many seeds, kills, the wheel)
test-fast: $(STAMP)
	$(PYC)
	$(WARM)
	$(PY) -m pytest -q -n 2 -m "not slow"

bench: $(STAMP) browser
	$(PYC)
	$(PY) bench/bench_batched.py
	$(PY) bench/bench_sim.py
	$(PY) bench/bench_simulate.py
	$(PY) bench/bench_allan.py --samples 1e8
	$(PY) bench/bench_allan_cli.py --samples 1e8
	$(PY) bench/bench_montecarlo.py
	$(PY) bench/bench_sessions.py
	$(PY) bench/bench_view.py

clean:
	rm -rf $(VENV) out
