"""The exported JSON Schemas are in sync with the models, and the shipped files obey them."""

from __future__ import annotations

import json

import jsonschema
import pytest
import yaml
from conftest import PROBLEMS, ROOT

from riskplan.report.schemas import SCHEMA_FILES, render, schemas


def test_schemas_in_sync():
    for name, schema in schemas().items():
        assert (ROOT / "schemas" / name).read_text() == render(schema), (
            f"schemas/{name} is stale: run `make schemas`")
    assert set(SCHEMA_FILES) == set(schemas())


def test_shipped_problems_validate_against_schema():
    schema = json.loads((ROOT / "schemas" / "problem.schema.json").read_text())
    for path in PROBLEMS.glob("*.yaml"):
        jsonschema.validate(yaml.safe_load(path.read_text()), schema)


@pytest.mark.slow
def test_every_status_validates_against_the_solution_schema(cli, tmp_path):
    """solved, infeasible after phase 1 (which has no objective), and solver_failed."""
    from conftest import ASSETS

    schema = json.loads((ROOT / "schemas" / "solution.schema.json").read_text())
    cases = {"solved": (PROBLEMS / "underwater_feasible.yaml", 0), "infeasible": (PROBLEMS / "underwater.yaml", 3),
             "solver_failed": (ASSETS / "exploding.yaml", 4)}
    for status, (path, code) in cases.items():
        out = tmp_path / f"{status}.json"
        assert cli("solve", path, "-o", out, "--quiet").code == code
        document = json.loads(out.read_text())
        assert document["status"] == status
        jsonschema.validate(document, schema)
        assert "objective" in document
