"""Input and output: parameter and scenario files, ``--set`` values, result files.

Parameter files are TOML, one table per part, keys as the fields of :mod:`pneusim.params`
(and a ``[solver]`` table of :class:`~pneusim.solver.SolverOptions` fields)::

    [cylinder]
    D = "40 mm"         # or 0.04 (SI)
    [supply]
    Ps = "6 barg"       # gauge: ambient pressure added
    [solver]
    rtol = 1e-5

They load as flat overrides ``{"cylinder.D": 0.04, "supply.Ps": 701325.0,
"solver.rtol": 1e-5}``, the names that ``--set PART.NAME=VALUE`` uses too.

A value is a number in SI units (m, kg, s, Pa absolute, K), or a string of a number and a
unit from :data:`UNITS` (``"32 mm"``, ``"7 bar"``, ``"5 cm^3"``, ``"20 degC"``). The unit
must measure what the parameter measures (its ``unit`` in :mod:`pneusim.params`). A gauge
pressure (``"6 barg"``) is taken above the ambient pressure in effect where it is read: the
same file's ``ambient.Pa`` if it sets one, else that of the system it is applied to.

Scenario files are TOML too (see :func:`load_scenario`). Steps are numbered from 0 in
messages: ``steps[0]`` is the first ``[[steps]]`` table.

Every problem with an input is raised as :class:`InputError`, whose one-line message names
the source (a file, or ``--set``), the key and what was expected.

Results are written atomically (:func:`write_outputs`): each file goes to a temporary name
in its target directory and is renamed into place only once every file is complete.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import re
import secrets
import tomllib
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .analysis import COLUMNS, Result
from .params import COMPONENTS, Ambient, ParameterError, System, range_text, split_key
from .scenario import BUILTIN, Condition, Initial, Scenario, ScenarioError, Step
from .solver import SolverOptions


class InputError(ValueError):
    """Bad input: the message names the source (file or ``--set``), the key and the rule."""


class Unit(NamedTuple):
    """A unit accepted in input values: ``SI value = number * scale + offset``.

    ``si`` is the SI unit it converts to, spelled as in the ``unit`` metadata of
    :mod:`pneusim.params`. A ``gauge`` unit adds the ambient pressure instead of ``offset``.
    """

    si: str
    scale: float
    offset: float = 0.0
    gauge: bool = False


UNITS: dict[str, Unit] = {
    # length
    "m": Unit("m", 1.0),
    "cm": Unit("m", 1e-2),
    "mm": Unit("m", 1e-3),
    "um": Unit("m", 1e-6),
    # volume
    "m^3": Unit("m^3", 1.0),
    "l": Unit("m^3", 1e-3),
    "cm^3": Unit("m^3", 1e-6),
    "ml": Unit("m^3", 1e-6),
    "mm^3": Unit("m^3", 1e-9),
    # pressure
    "Pa": Unit("Pa", 1.0),
    "kPa": Unit("Pa", 1e3),
    "MPa": Unit("Pa", 1e6),
    "mbar": Unit("Pa", 1e2),
    "bar": Unit("Pa", 1e5),
    "barg": Unit("Pa", 1e5, gauge=True),
    # time
    "s": Unit("s", 1.0),
    "ms": Unit("s", 1e-3),
    "us": Unit("s", 1e-6),
    # temperature
    "K": Unit("K", 1.0),
    "degC": Unit("K", 1.0, offset=273.15),
    # mass
    "kg": Unit("kg", 1.0),
    "g": Unit("kg", 1e-3),
    # force
    "N": Unit("N", 1.0),
    "kN": Unit("N", 1e3),
    # velocity
    "m/s": Unit("m/s", 1.0),
    "mm/s": Unit("m/s", 1e-3),
    # viscosity
    "Pa s": Unit("Pa s", 1.0),
    "mPa s": Unit("Pa s", 1e-3),
    # stiffness, damping
    "N/m": Unit("N/m", 1.0),
    "N/mm": Unit("N/m", 1e3),
    "N s/m": Unit("N s/m", 1.0),
    # gas constant, heat transfer
    "J/(kg K)": Unit("J/(kg K)", 1.0),
    "W/(m K)": Unit("W/(m K)", 1.0),
    "W/(m^2 K)": Unit("W/(m^2 K)", 1.0),
}
"""Units accepted in input values: name -> :class:`Unit`. ``barg`` is gauge pressure."""

SOLVER_OPTIONS: dict[str, tuple[str, str, str]] = {
    f.name: (f.metadata["unit"], range_text(f.metadata), f.metadata["doc"])
    for f in dataclasses.fields(SolverOptions)
}
"""The ``solver.*`` keys: name -> (unit, valid range, description)."""

PARTS = (*COMPONENTS, "solver")
"""Tables allowed in a parameter file (and in a scenario's ``[parameters]``)."""

_AMBIENT = "ambient.Pa"


class _Spec(NamedTuple):
    unit: str
    choices: tuple[str, ...] | None
    integer: bool


def _names(part: str) -> list[str]:
    if part == "solver":
        return list(SOLVER_OPTIONS)
    return [f.name for f in dataclasses.fields(COMPONENTS[part])]


def _spec(key: str) -> _Spec:
    """Look up the unit, choices and integer flag of ``PART.NAME`` (ParameterError if unknown)."""
    part, _, name = key.partition(".")
    if part == "solver":
        if name not in SOLVER_OPTIONS:
            raise ParameterError(
                f"{key!r}: unknown solver option {name!r}; expected one of "
                + ", ".join(SOLVER_OPTIONS)
            )
        unit = SOLVER_OPTIONS[name][0]
        meta = {f.name: f.metadata for f in dataclasses.fields(SolverOptions)}[name]
        return _Spec(unit, meta["choices"], meta["integer"])
    part, name = split_key(key)
    meta = {f.name: f.metadata for f in dataclasses.fields(COMPONENTS[part])}[name]
    return _Spec(meta["unit"], meta.get("choices"), bool(meta.get("integer")))


def option_table() -> list[dict[str, Any]]:
    """Every ``solver.*`` option: key, unit, default, valid range and description."""
    defaults = {f.name: f.default for f in dataclasses.fields(SolverOptions)}
    return [
        {"key": f"solver.{name}", "unit": unit, "default": defaults[name], "range": rng,
         "doc": doc}
        for name, (unit, rng, doc) in SOLVER_OPTIONS.items()
    ]


def units_of(si: str) -> list[str]:
    """Names of the units in :data:`UNITS` that convert to the SI unit ``si``."""
    return [name for name, u in UNITS.items() if u.si == si]


# --- values ---------------------------------------------------------------------------

_QUANTITY = re.compile(
    r"(?P<num>[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?)(?:\s*(?P<unit>\S(?:.*\S)?))?"
)
"""A number and an optional unit, matched (``fullmatch``) against stripped text; written
without ambiguous repetitions so that a long or pathological string is rejected in linear
time."""
_INT = re.compile(r"^[-+]?\d+$")


def _expected(si: str) -> str:
    if si == "-":
        return "a plain number (dimensionless)"
    return f"a number in {si} or a string with one of the units {', '.join(units_of(si))}"


def quantity(text: str, si: str, ambient: float | None = Ambient.Pa) -> float:
    """Read ``text`` such as ``"32 mm"`` or ``"0.032"`` as a number in the SI unit ``si``.

    A bare number is taken to be in ``si`` already. ``ambient`` (Pa) is added to a gauge
    pressure (``"6 barg"``); ``None`` refuses gauge values. Raises :class:`ValueError` with a
    message saying what was expected.
    """
    m = _QUANTITY.fullmatch(text.strip())
    if m is None:
        raise ValueError(f"cannot read a number; expected {_expected(si)}")
    number = float(m["num"])
    name = " ".join((m["unit"] or "").split())
    if not name:
        return number
    unit = UNITS.get(name, Unit(si, 1.0) if name == si else None)
    if unit is None:
        raise ValueError(f"unknown unit {name!r}; expected {_expected(si)}")
    if unit.si != si:
        raise ValueError(f"unit {name!r} measures {unit.si}, not {si}; expected {_expected(si)}")
    if unit.gauge:
        if ambient is None:
            raise ValueError(f"a gauge unit ({name!r}) cannot be used here; give it absolute")
        return number * unit.scale + ambient
    return number * unit.scale + unit.offset


def _show(value: Any) -> str:
    """Render a value as a reader of the TOML file would write it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an array"
    return repr(value)


def _convert(key: str, value: Any, ambient: float | None) -> Any:
    """Convert ``value`` of parameter ``key`` to SI; raise :class:`ValueError` if it cannot be."""
    spec = _spec(key)
    if spec.choices:
        if not isinstance(value, str):
            raise ValueError("expected a string, one of " + ", ".join(map(repr, spec.choices)))
        return value
    if isinstance(value, str):
        value = quantity(value, spec.unit, ambient)
    elif isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"expected {_expected(spec.unit)}")
    if spec.integer and isinstance(value, float) and value.is_integer():
        value = int(value)
    return value


def build(
    overrides: Mapping[str, Any],
    base: System | None = None,
    base_options: SolverOptions | None = None,
) -> tuple[System, SolverOptions]:
    """Apply ``{"PART.NAME": value}`` overrides (SI values) to a system and solver options.

    ``solver.*`` keys go to :class:`SolverOptions`, the others to :class:`System`; the
    defaults are the reference system and the default options. Raises
    :class:`ParameterError` for an unknown key or a value that breaks a rule.
    """
    system_part: dict[str, Any] = {}
    solver_part: dict[str, Any] = {}
    for key, value in overrides.items():
        if key.startswith("solver."):
            _spec(key)
            solver_part[key.removeprefix("solver.")] = value
        else:
            system_part[key] = value
    system = (System() if base is None else base).with_overrides(system_part)
    options = dataclasses.replace(
        SolverOptions() if base_options is None else base_options, **solver_part
    )
    return system, options


_KEY_AT_START = re.compile(r"^([A-Za-z_]+\.[A-Za-z_0-9]+) ")


def _convert_all(
    raw: Mapping[str, Any],
    source: str,
    prefix: str,
    base: System | None,
    base_options: SolverOptions | None,
) -> dict[str, Any]:
    """Convert raw values to SI and check them together on ``base``."""
    values: dict[str, Any] = {}
    ambient = (System() if base is None else base).ambient.Pa
    order = sorted(raw, key=lambda k: k != _AMBIENT)  # ambient first: gauge values need it
    for key in order:
        try:
            values[key] = _convert(key, raw[key], None if key == _AMBIENT else ambient)
        except ValueError as exc:
            raise InputError(f"{source}: {prefix}{key} = {_show(raw[key])}: {exc}") from None
        if key == _AMBIENT and isinstance(values[key], (int, float)):
            ambient = float(values[key])
    try:
        build(values, base, base_options)
    except ParameterError as exc:
        text = str(exc)
        m = _KEY_AT_START.match(text)
        if m and isinstance(raw.get(m[1]), str) and raw[m[1]] != values.get(m[1]):
            text += f" (given as {raw[m[1]]!r})"
        raise InputError(f"{source}: {prefix}{text}") from None
    return {key: values[key] for key in raw}


def _parameter_tables(
    tables: Any,
    source: str,
    prefix: str,
    base: System | None,
    base_options: SolverOptions | None,
) -> dict[str, Any]:
    """Flatten and convert ``{part: {name: value}}`` read from a TOML file."""
    if not isinstance(tables, dict):
        raise InputError(
            f"{source}: {prefix.rstrip('.') or 'parameters'}: expected tables of parameters, "
            f"got {_show(tables)}"
        )
    raw: dict[str, Any] = {}
    for part, table in tables.items():
        where = f"{prefix}{_name(part)}"
        if part not in PARTS:
            raise InputError(
                f"{source}: {where}: unknown part {part!r}; expected one of {', '.join(PARTS)}"
            )
        if not isinstance(table, dict):
            raise InputError(
                f"{source}: {where} = {_show(table)}: expected a table [{where}] of parameters"
            )
        names = _names(part)
        for name, value in table.items():
            if name not in names:
                raise InputError(
                    f"{source}: {where}.{_name(name)}: unknown parameter {name!r} of {part}; "
                    f"expected one of {', '.join(names)}"
                )
            raw[f"{part}.{name}"] = value
    return _convert_all(raw, source, prefix, base, base_options)


def _read_toml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a TOML file; every failure is an :class:`InputError` naming the file."""
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a directory, expected a TOML file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(
            f"{path}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})"
        ) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: invalid TOML: {exc}") from None
    except RecursionError:
        raise InputError(f"{path}: invalid TOML: nested too deeply") from None
    except ValueError as exc:  # e.g. an integer literal of more than 4300 digits
        raise InputError(f"{path}: invalid TOML: {exc}") from None


def load_parameters(
    path: str | os.PathLike[str],
    base: System | None = None,
    base_options: SolverOptions | None = None,
) -> dict[str, Any]:
    """Read a parameter file into flat overrides ``{"PART.NAME": SI value}``.

    The overrides are checked together, applied to ``base`` (default: the reference system)
    and ``base_options`` (default: the default solver options). Raises :class:`InputError`.
    """
    return _parameter_tables(_read_toml(path), str(path), "", base, base_options)


def parse_value(text: str) -> Any:
    """Read a ``--set`` value.

    ``true``/``false`` give a bool, an int or float literal a number, anything else a string
    (a unit string such as ``"32 mm"``, or a choice).
    """
    text = text.strip()
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    if _INT.match(text):
        try:
            return int(text)
        except ValueError:  # more digits than Python converts
            return text
    m = _QUANTITY.fullmatch(text.strip())
    if m and not m["unit"]:
        return float(m["num"])
    return text


def parse_set(
    items: Sequence[str],
    base: System | None = None,
    base_options: SolverOptions | None = None,
) -> dict[str, Any]:
    """Read ``PART.NAME=VALUE`` items (``--set``) into flat overrides in SI units.

    Later items win over earlier ones. The values are checked together on ``base`` and
    ``base_options`` as in :func:`load_parameters`. Raises :class:`InputError`.
    """
    raw: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise InputError(f"--set {item!r}: expected PART.NAME=VALUE, e.g. cylinder.D=40mm")
        try:
            spec = _spec(key)
        except ParameterError as exc:
            raise InputError(f"--set: {exc}") from None
        raw[key] = text.strip() if spec.choices else parse_value(text)
    return _convert_all(raw, "--set", "", base, base_options)


# --- scenarios ------------------------------------------------------------------------

SCENARIO_KEYS = ("name", "description", "locked", "initial", "steps", "parameters")
"""Top-level keys of a scenario file."""
INITIAL_UNITS = {"x": "m", "v": "m/s", "P1": "Pa", "P2": "Pa", "T1": "K", "T2": "K",
                 "x_s": "m"}
"""Keys of a scenario's ``[initial]`` table and the SI unit of each."""
STEP_UNITS = {"name": None, "phase": None, "valve": "-", "bridge": None, "until": None,
              "duration": "s", "timeout": "s"}
"""Keys of a scenario's ``[[steps]]`` tables and the SI unit of the numeric ones."""


def _name(key: object) -> str:
    """A key as it can stand in a one-line message: quoted unless plain."""
    text = str(key)
    return text if text.isprintable() and " " not in text else repr(text)


def _unknown(source: str, where: str, key: str, allowed: Sequence[str]) -> InputError:
    return InputError(
        f"{source}: {_name(where)}{_name(key)}: unknown key {key!r}; expected one of "
        f"{', '.join(allowed)}"
    )


def _initial(table: Any, source: str, ambient: float) -> Initial:
    if not isinstance(table, dict):
        raise InputError(f"{source}: initial = {_show(table)}: expected a table [initial]")
    kw: dict[str, Any] = {}
    for key, value in table.items():
        if key not in INITIAL_UNITS:
            raise _unknown(source, "initial.", key, list(INITIAL_UNITS))
        where = f"initial.{key}"
        if isinstance(value, str) and _QUANTITY.fullmatch(value.strip()):
            try:
                value = quantity(value, INITIAL_UNITS[key], ambient)
            except ValueError as exc:
                raise InputError(f"{source}: {where} = {value!r}: {exc}") from None
        try:
            Initial(**{key: value})
        except ScenarioError as exc:
            raise InputError(f"{source}: {exc}") from None
        kw[key] = value
    return Initial(**kw)


def _step_key(index: int, kw: dict[str, Any]) -> str:
    """Find the key of step ``index`` that :class:`Step` refuses by trying each one alone."""
    for key in STEP_UNITS:
        if key not in kw or key == "name":
            continue
        trial: dict[str, Any] = {"name": "probe", "duration": 0.0}
        if key == "until":
            del trial["duration"]
        trial[key] = kw[key]
        try:
            Step(**trial)
        except ScenarioError:
            return f"steps[{index}].{key}"
    return f"steps[{index}]"


def _step(index: int, table: Any, source: str) -> Step:
    where = f"steps[{index}]"
    if not isinstance(table, dict):
        raise InputError(f"{source}: {where} = {_show(table)}: expected a table [[steps]]")
    kw: dict[str, Any] = {}
    for key, value in table.items():
        if key not in STEP_UNITS:
            raise _unknown(source, f"{where}.", key, list(STEP_UNITS))
        bad = f"{source}: {where}.{key} = {_show(value)}"
        unit = STEP_UNITS[key]
        if key == "bridge":
            if not isinstance(value, bool):
                raise InputError(f"{bad}: expected true (open) or false (closed)")
        elif key == "until":
            if not isinstance(value, str):
                raise InputError(f"{bad}: expected a condition string such as 'x >= mid'")
            try:
                Condition.parse(value)
            except ScenarioError as exc:
                raise InputError(f"{source}: {where}.until: {exc}") from None
        elif unit is None:
            if not isinstance(value, str):
                raise InputError(f"{bad}: expected a string")
        elif isinstance(value, str):
            try:
                value = quantity(value, unit, None)
            except ValueError as exc:
                raise InputError(f"{bad}: {exc}") from None
        elif isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{bad}: expected {_expected(unit)}")
        kw[key] = value
    kw.setdefault("name", f"step{index}")
    try:
        return Step(**kw)
    except ScenarioError as exc:
        text = str(exc).removeprefix(f"step {kw['name']!r}: ")
        raise InputError(f"{source}: {_step_key(index, kw)}: {text}") from None


def load_scenario(
    path: str | os.PathLike[str],
    base: System | None = None,
    base_options: SolverOptions | None = None,
) -> tuple[Scenario, dict[str, Any]]:
    """Read a scenario file; return the scenario and the parameter overrides it carries.

    The format (every key but ``steps`` optional; ``name`` defaults to the file's stem)::

        name = "my-task"
        description = "..."
        locked = false          # piston held in place
        [initial]
        x = "retracted"         # extended, mid, metres or e.g. "-90 mm"
        P1 = "ambient"          # supply, Pa or e.g. "3 bar"
        P2 = "supply"
        x_s = 0.0
        [[steps]]
        name = "bridge"
        phase = "extend"        # extend | retract | dwell | other
        valve = 0.0             # command u in [-1, 1]; omit to hold
        bridge = true           # omit to hold
        until = "x >= mid"      # or duration = 0.5 (s, or e.g. "500 ms")
        timeout = 5.0
        [parameters.cylinder]   # overrides, as in a parameter file
        D = "40 mm"

    The overrides of ``[parameters]`` are checked on ``base`` and ``base_options`` as in
    :func:`load_parameters`; a gauge pressure in ``[initial]`` refers to the ambient of the
    system with these overrides. Raises :class:`InputError`.
    """
    source = str(path)
    data = _read_toml(path)
    for key in data:
        if key not in SCENARIO_KEYS:
            raise _unknown(source, "", key, SCENARIO_KEYS)
    overrides: dict[str, Any] = {}
    if "parameters" in data:
        overrides = _parameter_tables(data["parameters"], source, "parameters.", base,
                                      base_options)
    system, _ = build(overrides, base, base_options)
    name = data.get("name", Path(path).stem)
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise InputError(f"{source}: {key} = {_show(data[key])}: expected a string")
    locked = data.get("locked", False)
    if not isinstance(locked, bool):
        raise InputError(f"{source}: locked = {_show(locked)}: expected true or false")
    initial = _initial(data.get("initial", {}), source, system.ambient.Pa)
    if "steps" not in data:
        raise InputError(f"{source}: steps: missing; expected at least one [[steps]] table")
    steps = data["steps"]
    if not isinstance(steps, list) or not steps:
        raise InputError(
            f"{source}: steps = {_show(steps)}: expected one or more [[steps]] tables"
        )
    parsed = tuple(_step(i, s, source) for i, s in enumerate(steps))
    try:
        scenario = Scenario(name, parsed, initial, locked, data.get("description", ""))
    except ScenarioError as exc:
        raise InputError(f"{source}: {exc}") from None
    return scenario, overrides


def resolve_scenario(
    name_or_path: str | os.PathLike[str],
    base: System | None = None,
    base_options: SolverOptions | None = None,
) -> tuple[Scenario, dict[str, Any]]:
    """Get a built-in scenario by name (:data:`pneusim.scenario.BUILTIN`) or read a file.

    Returns the scenario and its parameter overrides (none for a built-in one).
    """
    text = os.fspath(name_or_path)
    if text in BUILTIN:
        return BUILTIN[text](), {}
    path = Path(text)
    if not path.exists() and path.suffix != ".toml" and os.sep not in text \
            and "/" not in text:
        raise InputError(
            f"unknown scenario {text!r}: expected a built-in one ({', '.join(BUILTIN)}) "
            "or a .toml file"
        )
    return load_scenario(path, base, base_options)


# --- output ---------------------------------------------------------------------------

def jsonable(obj: Any) -> Any:
    """``obj`` with numpy scalars and arrays made plain Python, non-finite floats None."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    return str(obj)


def write_csv(result: Result, path: str | os.PathLike[str]) -> None:
    """Write the time series of ``result``, columns and header as in :data:`COLUMNS`."""
    result.timeseries.to_csv(path, columns=list(COLUMNS), index=False, float_format="%.10g")


def write_json(summary: Mapping[str, Any], path: str | os.PathLike[str]) -> None:
    """Write a summary dict as JSON (None and non-finite numbers as null)."""
    text = json.dumps(jsonable(summary), indent=2, allow_nan=False)
    Path(path).write_text(text + "\n", encoding="utf-8")


def check_output_dir(out_dir: str | os.PathLike[str]) -> None:
    """Refuse (:class:`InputError`) an output path that exists but is not a directory."""
    path = Path(out_dir)
    for p in (path, *path.parents):
        if p.exists():
            if not p.is_dir():
                raise InputError(f"--out {out_dir}: {p} exists and is not a directory")
            break


def _make_dirs(path: Path, made: list[Path]) -> None:
    """Create ``path`` and missing parents, recording each one created in ``made``."""
    missing = []
    p = path
    while not p.exists():
        missing.append(p)
        p = p.parent
    for d in reversed(missing):
        d.mkdir()
        made.append(d)


def write_files(
    out_dir: str | os.PathLike[str], writers: Mapping[str, Callable[[Path], None]]
) -> list[Path]:
    """Write files into ``out_dir`` atomically; return the paths written.

    ``writers`` maps a path relative to ``out_dir`` to a function that writes that file to
    the path it is given.

    Every file is first written under a temporary name beside its target; only when all are
    complete are they renamed into place (``os.replace``). On any exception, or an
    interrupt, the temporaries and any directories made here are removed, so that no
    half-written file remains, and the exception goes on.
    """
    out = Path(out_dir)
    made: list[Path] = []
    temps: list[tuple[Path, Path]] = []
    try:
        for rel, write in writers.items():
            target = out / rel
            _make_dirs(target.parent, made)
            tmp = target.with_name(f".{target.name}.{secrets.token_hex(4)}.tmp")
            temps.append((tmp, target))
            write(tmp)
        for tmp, target in temps:
            os.replace(tmp, target)
    except BaseException:
        for tmp, _ in temps:
            with contextlib.suppress(OSError):
                tmp.unlink(missing_ok=True)
        for d in reversed(made):
            with contextlib.suppress(OSError):
                d.rmdir()
        raise
    return [target for _, target in temps]


def write_outputs(
    results: Result | tuple[Result, Result, Mapping[str, Any]],
    out_dir: str | os.PathLike[str],
    *,
    plots: bool = True,
) -> list[Path]:
    """Write the files of a run or of a comparison into ``out_dir``, atomically.

    A :class:`~pneusim.analysis.Result` gives ``timeseries.csv``, ``summary.json`` and
    ``run.png``. The ``(plain, bridging, summary)`` triple of
    :func:`pneusim.analysis.compare` gives ``summary.json`` (the comparison),
    ``plain/`` and ``bridging/`` each with ``timeseries.csv`` and ``summary.json``, and
    ``compare.png``. Returns the paths written.
    """
    from . import plots as plotting

    writers: dict[str, Callable[[Path], None]] = {}
    if isinstance(results, Result):
        run = results
        writers["timeseries.csv"] = lambda p: write_csv(run, p)
        writers["summary.json"] = lambda p: write_json(run.summary, p)
        if plots:
            writers["run.png"] = lambda p: plotting.plot_run(run, p)
    else:
        plain, bridging, summary = results
        writers["summary.json"] = lambda p: write_json(summary, p)
        for label, res in (("plain", plain), ("bridging", bridging)):
            writers[f"{label}/timeseries.csv"] = lambda p, r=res: write_csv(r, p)
            writers[f"{label}/summary.json"] = lambda p, r=res: write_json(r.summary, p)
        if plots:
            writers["compare.png"] = lambda p: plotting.plot_compare(plain, bridging, p)
    return write_files(out_dir, writers)
