"""The package's architecture holds: no import cycle, the state read by index only in the
model, every parameter in the model's constants, the public API in place."""

from __future__ import annotations

import ast
import dataclasses
import re
from pathlib import Path

import pneusim
from pneusim.model import constants, layout
from pneusim.params import COMPONENTS

PACKAGE = Path(pneusim.__file__).resolve().parent


def _modules() -> dict[str, Path]:
    out = {}
    for f in PACKAGE.rglob("*.py"):
        rel = f.relative_to(PACKAGE.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = f
    return out


def _top_level_imports(name: str, path: Path) -> set[str]:
    """Modules of the package that ``name`` imports when it is imported (not in functions,
    not under TYPE_CHECKING)."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found: set[str] = set()
    for node in tree.body:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            continue
        for sub in ast.walk(node) if not isinstance(node, ast.FunctionDef | ast.ClassDef) \
                else []:
            if isinstance(sub, ast.ImportFrom):
                if sub.level:
                    base = package.split(".")
                    base = base[: len(base) - sub.level + 1]
                    mod = ".".join(base + ([sub.module] if sub.module else []))
                else:
                    mod = sub.module or ""
                if mod.startswith("pneusim"):
                    found.add(mod)
                    for alias in sub.names:
                        found.add(f"{mod}.{alias.name}")
            elif isinstance(sub, ast.Import):
                found.update(a.name for a in sub.names if a.name.startswith("pneusim"))
    return found


def test_the_package_has_no_import_cycle():
    modules = _modules()
    graph = {name: {m for m in _top_level_imports(name, path) if m in modules and m != name}
             for name, path in modules.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                cycle = stack[stack.index(n):] + [n]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if n not in state:
                visit(n)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)


LAYOUT_NAMES = sorted(n for n in vars(layout) if re.fullmatch(r"[IDOS]_[A-Z0-9]+", n))
INDEX = re.compile(r"\b(?:" + "|".join(LAYOUT_NAMES) + r")\b|\bSTATE_NAMES\[|\by\[\d|\bd\[\d")


def test_only_the_model_reads_its_vectors_by_index():
    outside = [p for p in PACKAGE.rglob("*.py") if "model" not in p.relative_to(PACKAGE).parts]
    offenders = []
    for p in outside:
        for i, line in enumerate(p.read_text().splitlines(), 1):
            code = line.split("#")[0]
            if INDEX.search(code):
                offenders.append(f"{p.relative_to(PACKAGE)}:{i}: {line.strip()}")
    assert LAYOUT_NAMES and "I_X" in LAYOUT_NAMES
    assert not offenders, "\n".join(offenders)


def test_every_parameter_reaches_the_constants_under_one_name():
    fields = set(constants.Constants._fields)
    for part, cls in COMPONENTS.items():
        for f in dataclasses.fields(cls):
            if f.metadata.get("table"):  # a table reaches them as derived columns
                assert {"n_tab", "tab_x", "tab_C", "tab_b"} <= fields
                continue
            name = f.metadata.get("const") or f.name
            assert name in fields, f"{part}.{f.name} is not in the constants"
    k = constants.build_constants(pneusim.System())
    assert k.Ta == pneusim.System().ambient.T and k.c_fb == pneusim.System().bridge.c_f
    assert k.model == 0 and pneusim.System().chamber.model == "thermal"


def test_the_time_series_columns_are_declared_once_with_units():
    assert list(pneusim.COLUMNS) == list(layout.COLUMNS_READ)
    result = pneusim.simulate(scenario=pneusim.Scenario(
        "dwell", (pneusim.Step("dwell", "dwell", duration=0.01),)))
    assert list(result.timeseries.columns) == list(pneusim.COLUMNS)
    assert all(unit for unit, _ in pneusim.COLUMNS.values())


def test_the_public_api_is_in_place():
    for name in ("System", "simulate", "compare", "Scenario", "Step", "Initial", "Controller",
                 "Command", "Strategy", "SolverOptions", "SimulationError", "ParameterError",
                 "ScenarioError", "ControllerError", "InputError", "COLUMNS"):
        assert hasattr(pneusim, name), name
    from pneusim.batch import run_batch  # noqa: F401
    from pneusim.cli import main  # noqa: F401


def test_the_constants_record_holds_every_constant_of_the_named_tuple():
    # The compiled engine is given the constants as one record (by reference); every field
    # must read there as it does from the named tuple the scipy engine is given.
    from pneusim.model.constants import RECORD, as_record, build_constants

    system = pneusim.System().with_overrides({
        "valve.flow_model": "iso6358", "chamber.model": "polytropic",
        "valve.C_table": [["0.5 mm", 0.0, 0.0], ["2 mm", "2.3 dm3/(s bar)", 0.4]]})
    k = build_constants(system)
    kc = as_record(k)
    assert kc.shape == (1,) and kc.dtype == RECORD and RECORD.isalignedstruct
    r = kc[0]
    assert set(RECORD.names) == set(k._fields)
    for name, value in zip(k._fields, k, strict=True):
        if isinstance(value, tuple):
            assert tuple(r[name]) == value, name
            assert any(value), name  # a table with entries, not only padding
        else:
            assert r[name] == value and type(r[name].item()) is type(value), name
