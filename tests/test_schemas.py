"""The exported JSON Schemas are in sync with the models, and the shipped files obey them."""

from __future__ import annotations

import json

import jsonschema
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
