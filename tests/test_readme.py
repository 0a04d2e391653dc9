"""The README's Python example runs as written."""

from __future__ import annotations

import contextlib
import io
import os
import re

import pytest
from conftest import ROOT


@pytest.mark.slow
def test_python_example_runs_as_written():
    text = (ROOT / "README.md").read_text()
    section = text.split("## Python", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    out = io.StringIO()
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        with contextlib.redirect_stdout(out):
            exec(compile(code, "README.md", "exec"), {})
    finally:
        os.chdir(cwd)
    lines = out.getvalue().splitlines()
    assert lines[0] == "solved 19.151"
    assert lines[2].startswith("True ")
    assert [line.split()[1] for line in lines[3:]] == ["solved", "solved", "solved"]
    costs = [float(line.split()[2]) for line in lines[3:]]
    assert costs[0] >= costs[1] >= costs[2]  # a smaller risk never costs less
