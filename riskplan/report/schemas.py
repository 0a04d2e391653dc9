"""JSON Schemas of the problem file and the solution, exported to ``schemas/``.

``python -m riskplan.report.schemas schemas`` rewrites them; a test keeps them in sync.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

SCHEMA_FILES = ("problem.schema.json", "solution.schema.json")


def schemas() -> dict[str, dict[str, Any]]:
    from riskplan.report.solution import Solution
    from riskplan.spec.schema import ProblemFile

    out = {}
    for name, model in (("problem.schema.json", ProblemFile), ("solution.schema.json", Solution)):
        schema = model.model_json_schema()
        schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
        out[name] = schema
    return out


def render(schema: dict[str, Any]) -> str:
    return json.dumps(schema, indent=2, sort_keys=True) + "\n"


def main(folder: str = "schemas") -> None:
    target = Path(folder)
    target.mkdir(parents=True, exist_ok=True)
    for name, schema in schemas().items():
        (target / name).write_text(render(schema), encoding="utf-8")
        print(f"wrote {target / name}")


if __name__ == "__main__":
    main(*sys.argv[1:])
