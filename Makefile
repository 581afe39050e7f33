# Two set-up commands for a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-hard validate mutation lint bench docs clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test,sweep]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/foam compare default --out results/demo --force

# The whole suite on two workers (pytest-xdist, in the test extra): 7 min 06 s on the 2-core AMD
# VM on 2026-12-22, against 13 min 04 s in one process (README.md, section Tests).
test: $(STAMP)
	$(BIN)/ruff check --no-cache .
	$(BIN)/ruff format --check --no-cache .
	$(BIN)/python -m pytest -q -n 2

# The hard-case suite (issue 12) on both cores: pytest-xdist, one worker per core. The larger
# variants are marked `validate` (`pytest -q -m validate tests/hard`); times in docs/hard-cases.md.
HARD_TESTS := tests/hard tests/vertex/test_hard_cases.py tests/potts/test_hard_cases.py

test-hard: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 -m "not validate" $(HARD_TESTS)

# The physics validations at full size: the FOAMFLOW_VALIDATE=full branches of the tests that
# have one (paper-sized foams, more velocities); CPU time in README.md, section Tests.
VALIDATE_TESTS := tests/vertex/test_threshold_validation.py tests/potts/test_flow.py \
	tests/compare/test_velocity_laws.py tests/compare/test_threshold_regression.py \
	tests/compare/test_potts_resolution.py

validate: $(STAMP)
	FOAMFLOW_VALIDATE=full $(BIN)/python -m pytest -q -m validate $(VALIDATE_TESTS)

# Five deliberate bugs, one at a time, against the model-level tests (README.md, section Tests).
mutation: $(STAMP)
	$(BIN)/python benchmarks/mutation_check.py

lint: $(STAMP)
	$(BIN)/ruff check --no-cache .
	$(BIN)/ruff format --check --no-cache .

bench: $(STAMP)
	$(BIN)/foam bench

# The documentation site: API reference, scene keys (generated from compare/schema/), tutorial,
# physics findings, architecture. -W: a warning fails the build.
DOCS_STAMP := $(VENV)/.installed-docs

$(DOCS_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[docs]"
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	$(BIN)/python -m sphinx -W --keep-going -b html docs/site docs/_build/html
	@echo "open docs/_build/html/index.html"

clean:
	rm -rf $(VENV) results .pytest_cache docs/_build
