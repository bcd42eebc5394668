# Two entry points: `make run` (default scenario) and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
SCENARIO ?= scenarios/motor_speed_pid.yaml

.PHONY: setup fmus run test bench clean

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

# The import layers (pyproject [tool.importlinter]) first: an upward import fails the tests.
test: setup
	$(BIN)/lint-imports --no-cache
	$(BIN)/python -m pytest -q

bench: setup
	for b in bench/bench_*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) build runs
