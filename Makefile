# Two commands on a fresh machine: `make run` (the workflow on the example regions)
# and `make test` (the test suite). Each creates .venv when it is missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
CORES ?= 2

.PHONY: run test lint bench clean-venv

$(BIN)/ugvplan: pyproject.toml
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $@

run: $(BIN)/ugvplan
	$(BIN)/snakemake --cores $(CORES)

# the tests in $(CORES) processes (pytest-xdist), each taking the next test as it is free
test: $(BIN)/ugvplan
	$(BIN)/python -m pytest -n $(CORES) --dist worksteal

lint: $(BIN)/ugvplan
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/snakemake --lint
	$(BIN)/snakefmt --check Snakefile rules
	$(BIN)/mypy

# The stand-alone benchmarks; bench/workflow_stages.py summarises a finished `make run`.
bench: $(BIN)/ugvplan
	for f in hyperstar tessellate mobility visibility dem_prepare roads; do $(BIN)/python bench/$$f.py || exit 1; done

clean-venv:
	rm -rf $(VENV)
