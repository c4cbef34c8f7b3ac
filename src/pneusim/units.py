"""Units in input values: a number and a unit, read into SI.

A value in a parameter or scenario file, or given with ``--set``, is a number in SI units
(m, kg, s, Pa absolute, K) or a string of a number and a unit from :data:`UNITS`
(``"32 mm"``, ``"7 bar"``, ``"5 cm^3"``, ``"20 degC"``). The unit must measure what the
value measures (the ``unit`` of a parameter in :mod:`pneusim.params`). A gauge pressure
(``"6 barg"``) is taken above an ambient pressure the reader gives.
"""

from __future__ import annotations

import re
from typing import NamedTuple

from .params import Ambient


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


def units_of(si: str) -> list[str]:
    """Names of the units in :data:`UNITS` that convert to the SI unit ``si``."""
    return [name for name, u in UNITS.items() if u.si == si]


QUANTITY = re.compile(
    r"(?P<num>[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?)(?:\s*(?P<unit>\S(?:.*\S)?))?"
)
"""A number and an optional unit, matched (``fullmatch``) against stripped text; written
without ambiguous repetitions so that a long or pathological string is rejected in linear
time."""


def expected(si: str) -> str:
    """What a value measured in ``si`` may be written as, for a message."""
    if si == "-":
        return "a plain number (dimensionless)"
    return f"a number in {si} or a string with one of the units {', '.join(units_of(si))}"


def quantity(text: str, si: str, ambient: float | None = Ambient.Pa) -> float:
    """Read ``text`` such as ``"32 mm"`` or ``"0.032"`` as a number in the SI unit ``si``.

    A bare number is taken to be in ``si`` already. ``ambient`` (Pa) is added to a gauge
    pressure (``"6 barg"``); ``None`` refuses gauge values. Raises :class:`ValueError` with a
    message saying what was expected.
    """
    m = QUANTITY.fullmatch(text.strip())
    if m is None:
        raise ValueError(f"cannot read a number; expected {expected(si)}")
    number = float(m["num"])
    name = " ".join((m["unit"] or "").split())
    if not name:
        return number
    unit = UNITS.get(name, Unit(si, 1.0) if name == si else None)
    if unit is None:
        raise ValueError(f"unknown unit {name!r}; expected {expected(si)}")
    if unit.si != si:
        raise ValueError(f"unit {name!r} measures {unit.si}, not {si}; expected {expected(si)}")
    if unit.gauge:
        if ambient is None:
            raise ValueError(f"a gauge unit ({name!r}) cannot be used here; give it absolute")
        return number * unit.scale + ambient
    return number * unit.scale + unit.offset
