# riskplan: `make demo` sets everything up and runs the main job; `make test` runs the tests.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
SAMPLES ?= 1000000
OUT ?= out

.PHONY: demo demo-all test test-fast lint bench schemas clean

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e ".[test]"
	touch $@

demo: $(BIN)/.installed
	mkdir -p $(OUT)
	$(BIN)/riskplan solve problems/underwater_feasible.yaml -o $(OUT)/underwater_feasible.solution.json \
		--csv $(OUT)/underwater_feasible.csv
	$(BIN)/riskplan verify problems/underwater_feasible.yaml $(OUT)/underwater_feasible.solution.json \
		--samples $(SAMPLES) -o $(OUT)/underwater_feasible.report.json

# the tests in one process per core (pytest-xdist)
test: $(BIN)/.installed
	$(BIN)/python -m pytest -q -n auto

test-fast: $(BIN)/.installed
	$(BIN)/python -m pytest -q -n auto -m "not slow"

lint: $(BIN)/.installed
	$(BIN)/ruff check riskplan tests
	$(BIN)/mypy

bench: $(BIN)/.installed
	$(BIN)/riskplan bench -o bench/results.json

demo-all: $(BIN)/.installed
	mkdir -p $(OUT)
	for p in underwater_feasible aerial ground_vehicle; do \
		$(BIN)/riskplan solve problems/$$p.yaml -o $(OUT)/$$p.solution.json --csv $(OUT)/$$p.csv && \
		$(BIN)/riskplan verify problems/$$p.yaml $(OUT)/$$p.solution.json --samples $(SAMPLES) \
			-o $(OUT)/$$p.report.json && \
		$(BIN)/riskplan plot problems/$$p.yaml $(OUT)/$$p.solution.json -o $(OUT)/$$p.png || exit 1; \
	done
	$(BIN)/riskplan solve problems/underwater.yaml --min-risk -o $(OUT)/underwater.min_risk.json
	$(BIN)/riskplan contour problems/contour_example2.yaml --risk 0.05,0.1,0.2 -o $(OUT)/contour_example2.png

schemas: $(BIN)/.installed
	$(BIN)/python -m riskplan.report.schemas schemas

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache
