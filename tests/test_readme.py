"""The README's examples run, and its parameter table matches the code."""

import re
from pathlib import Path

import pytest

from pneusim.params import parameter_table

README = (Path(__file__).resolve().parent.parent / "README.md").read_text(encoding="utf-8")


def blocks(lang):
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


@pytest.mark.parametrize("code", blocks("python"))
def test_python_examples_run(code):
    exec(compile(code, "README.md", "exec"), {})


def test_parameter_table_lists_every_parameter_with_unit_and_default():
    rows = {}
    for line in README.splitlines():
        m = re.match(r"\| `([a-z_]+\.[A-Za-z0-9_]+)` \| ([^|]+) \| ([^|]+) \|", line)
        if m:
            rows[m[1]] = (m[2].strip(), m[3].strip())
    for p in parameter_table():
        assert p["key"] in rows, p["key"]
        unit, default = rows[p["key"]]
        assert unit == p["unit"], p["key"]
        expected = repr(p["default"]) if isinstance(p["default"], str) else f"{p['default']:g}"
        assert default == expected, p["key"]
    assert len(rows) == len(parameter_table())
