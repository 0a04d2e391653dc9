# riskplan: `make demo` sets everything up and runs the main job; `make test` runs the tests.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
SAMPLES ?= 1000000
OUT ?= out

.PHONY: demo demo-all test bench schemas clean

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

test: $(BIN)/.installed
	$(BIN)/python -m pytest -q

schemas: $(BIN)/.installed
	$(BIN)/python -m riskplan.report.schemas schemas

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache
