"""The numbers the right-hand side reads: every parameter, and what is derived from them.

:class:`Constants` is a named tuple built from one declaration: a field for every parameter
of :class:`pneusim.params.System` (named by the parameter's ``const`` name, its field name
unless two parts would clash), followed by the quantities of :data:`DERIVED`. Adding a
parameter therefore means declaring it in :mod:`pneusim.params` and reading it (``k.NAME``)
where the model uses it; nothing here changes.

Values are SI floats, integers where the parameter is an integer, and a parameter with
choices is the index of its value among them (``chamber.model``: 0 thermal, 1 isothermal,
2 polytropic, as :data:`pneusim.model.chambers.MODELS`).

The scipy engine and all Python code read the named tuple; the compiled engine is given the
same constants as one numpy record (:func:`as_record`), which its functions read by the same
names and pass on by reference.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from ..params import COMPONENTS, TABLE_ROWS, System
from . import tubes
from .orifice import flow_constants, leak_coefficient, subsonic_factor


def _tube_wave_speed(s: System) -> float:
    return tubes.wave_speed(s.gas.R, s.chamber.T_w, s.gas.kappa,
                            s.tube.wave_speed == "adiabatic")


def _table_column(s: System, column: int) -> tuple[float, ...]:
    """A column of ``valve.C_table`` padded to :data:`~pneusim.params.TABLE_ROWS` entries.

    Column 0 as spool positions (:meth:`~pneusim.params.Valve.table_openings`); column 2,
    the critical ratio, ``valve.b`` where the table has none. Padded with the last value
    (the rows past ``n_tab`` are never read).
    """
    v = s.valve
    if column == 0:
        values = list(v.table_openings())
    else:
        values = [row[column] if len(row) > column else v.b for row in v.C_table]
    values = values or [0.0]
    return tuple(values + [values[-1]] * (TABLE_ROWS - len(values)))


DERIVED: dict[str, tuple[type, Callable[[System], Any]]] = {
    "c_p": (float, lambda s: s.gas.c_p),
    "c_v": (float, lambda s: s.gas.c_v),
    "Pr_04": (float, lambda s: (s.gas.mu * s.gas.c_p / s.gas.k) ** 0.4),
    "C1": (float, lambda s: flow_constants(s.gas.kappa, s.gas.R)[0]),
    "C2": (float, lambda s: flow_constants(s.gas.kappa, s.gas.R)[1]),
    "p_cr": (float, lambda s: flow_constants(s.gas.kappa, s.gas.R)[2]),
    "psi_lam": (float, lambda s: subsonic_factor(s.valve.b_lam, s.gas.kappa)),
    "A1": (float, lambda s: s.cylinder.A1),
    "A2": (float, lambda s: s.cylinder.A2),
    "Ar": (float, lambda s: s.cylinder.Ar),
    "M": (float, lambda s: s.cylinder.M_p + s.load.M_L),
    "has_tube": (bool, lambda s: s.tube.L_t > 0.0),
    "A_t": (float, lambda s: math.pi * s.tube.D_t**2 / 4.0),
    "c_w": (float, _tube_wave_speed),
    "Zc": (float, lambda s: _tube_wave_speed(s) / (math.pi * s.tube.D_t**2 / 4.0)),
    "tau": (float, lambda s: s.tube.L_t / (s.tube.segments * _tube_wave_speed(s))
            if s.tube.L_t > 0 else 0.0),
    "A_b": (float, lambda s: s.bridge.A_b),
    "k_lkp": (float, lambda s: leak_coefficient(s.cylinder.q_leak, s.cylinder.p_leak,
                                                s.ambient.Pa, s.gas.R)),
    "k_lkv": (float, lambda s: leak_coefficient(s.valve.q_leak, s.valve.p_leak, s.ambient.Pa,
                                                s.gas.R)),
    "n_tab": (int, lambda s: len(s.valve.C_table)),
    "tab_x": (tuple, lambda s: _table_column(s, 0)),
    "tab_C": (tuple, lambda s: _table_column(s, 1)),
    "tab_b": (tuple, lambda s: _table_column(s, 2)),
}
"""Derived constants: name -> (type, how it follows from the system). Each documented where
the model uses it: ``c_p`` and ``c_v`` the specific heats at constant pressure and volume
(J/(kg K)), ``Pr_04`` the power
``Pr^0.4`` of the Prandtl number ``mu c_p / k_gas`` in the tube's Nusselt number, ``C1``,
``C2``, ``p_cr`` the flow constants of eq. (9), ``psi_lam`` the subsonic shape of eq. (8)
at ``valve.b_lam`` (:func:`~pneusim.model.orifice.subsonic_factor`: a power less in every
node of a tube's valve end), ``A1``, ``A2``, ``Ar`` the piston and rod
areas, ``M`` the moving mass of eq. (1), ``has_tube``, the tube's bore area ``A_t``, wave
speed ``c_w``, characteristic impedance ``Zc`` and segment delay ``tau``, the bridge's area
``A_b``, the laminar leakage coefficients (kg/(s Pa^2),
:func:`~pneusim.model.orifice.leak_coefficient`) of the piston seal ``k_lkp`` and of each of
the valve's four closed edges ``k_lkv``, and ``valve.C_table`` as ``n_tab`` rows of spool
positions ``tab_x`` (m), conductances ``tab_C`` (m^3/(s Pa)) and critical ratios
``tab_b``."""


def _parameters() -> list[tuple[str, str, str, type, tuple[Any, ...] | None]]:
    """``(const name, part, field, type, choices)`` of every parameter of the system.

    ``choices``: the values of a parameter with choices (its constant is the index of its
    value among them), else None.
    """
    out = []
    for part, cls in COMPONENTS.items():
        for f in dataclasses.fields(cls):
            meta = f.metadata
            if meta.get("table"):
                continue  # a table enters as derived columns
            kind: type = int if meta.get("integer") or meta.get("choices") else float
            out.append((meta.get("const") or f.name, part, f.name, kind, meta.get("choices")))
    return out


PARAMETERS = _parameters()


def _fields() -> list[tuple[str, type]]:
    names = [name for name, _, _, _, _ in PARAMETERS] + list(DERIVED)
    clash = sorted({n for n in names if names.count(n) > 1})
    if clash:
        raise RuntimeError(f"constants named twice: {', '.join(clash)}; give the parameter a "
                           "const name of its own (pneusim.params.param(const=...))")
    return [(name, kind) for name, _, _, kind, _ in PARAMETERS] + \
        [(name, kind) for name, (kind, _) in DERIVED.items()]


Constants = NamedTuple("Constants", _fields())  # type: ignore[misc]
Constants.__doc__ = ("Every number the right-hand side needs, in SI units, built once from a "
                     "System (see the module's text).")


_RECORD_KINDS = {float: np.float64, int: np.int64, bool: np.bool_}
RECORD = np.dtype([(name, (np.float64, (TABLE_ROWS,)) if kind is tuple else _RECORD_KINDS[kind])
                   for name, kind in _fields()], align=True)
"""The fields of :class:`Constants` as a numpy record (tuples as arrays of ``TABLE_ROWS``)."""


def as_record(k: Constants) -> np.ndarray:
    """``k`` as an array of one numpy record (:data:`RECORD`), for compiled code.

    The compiled entry points take the array (unboxed as fast as any array; a lone record
    is unboxed through the buffer protocol, which spells out its hundred fields on every
    call) and pass its record ``kc[0]`` on: read field by field as the named tuple is
    (``k.NAME``), but passed to each function as one pointer instead of a hundred values.
    """
    return np.array([tuple(k)], dtype=RECORD)


@functools.lru_cache(maxsize=512)
def build_constants(system: System) -> Constants:
    """The constants of a validated system.

    Kept for the last 512 systems: a run and its analysis ask for the same ones again.
    """
    values = []
    for _, part, field, kind, choices in PARAMETERS:  # types, choices: read once (_parameters)
        value = getattr(getattr(system, part), field)
        values.append(kind(value) if choices is None else choices.index(value))
    values += [kind(derive(system)) for kind, derive in DERIVED.values()]
    return Constants(*values)
