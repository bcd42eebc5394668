# Two entry points: `make run` (default scenario) and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
SCENARIO ?= scenarios/motor_speed_pid.yaml

.PHONY: setup fmus run test lint bench clean compile uncompile

$(BIN)/hil: pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[dev]'
	@touch $(BIN)/hil

setup: $(BIN)/hil fmus

# FMUs are build outputs: compiled from fmus/ with fmpy's FMI headers.
fmus: $(BIN)/hil
	$(BIN)/python -m hil.drivers.plant.build

run: setup
	$(BIN)/hil run $(SCENARIO)

# The import contracts (pyproject [tool.importlinter]) first, over hil as installed (drivers included): an
# upward import or one driver importing another fails the tests. `make lint` runs them alone (~5 s).
test: setup
	.ci/lint-imports
	$(BIN)/python -m pytest -q

lint: setup
	.ci/lint-imports

bench: setup
	for b in bench/bench_*.py; do $(BIN)/python $$b || exit 1; done

# The compiled path in this checkout (setup.py, hil/compiled.py): the hot modules compiled by Cython beside their
# .py (~1-3 min on 2 cores); a module edited since runs as Python again until the next `make compile`.
# `hil --version` says which path runs; HIL_PURE_PYTHON=1 runs pure Python anyway. A wheel is compiled by itself.
compile: setup
	HIL_COMPILE=1 $(BIN)/python setup.py -q build_ext --inplace
	$(BIN)/hil --version

uncompile:
	find hil drivers -name '*.cpython-*.so' -delete
	rm -f hil/_compiled.json

clean: uncompile
	rm -rf $(VENV) build runs
