"""Property-based tests: random valid systems, initial states and short tasks (issue 5).

Systems and initial states are drawn from the documented ranges (bores 10-100 mm, strokes
10-1000 mm, dead volumes 0.1-50 cm^3, tubes 0-10 m, supply 2-10 bar, friction from zero to
stalling, loads from zero to more than the cylinder can move), with every chamber model and
both engines, and run through one short step: an extension or a retraction to its end with
a timeout, a bridging phase, a closed valve, a random command, or the fill of a locked
piston. Every run must finish or raise :class:`pneusim.SimulationError` within a bounded
time (``SolverOptions.max_steps`` and a wall-clock limit enforced from outside the run), and
a finished run must obey the laws of :func:`violations`: supply minus exhaust equals the
change of the air held, each chamber's ``P V / (R T)`` equals its initial air plus its
integrated flows, pressures stay positive and below :func:`pressure_bounds`, the piston
stays within the stroke, the volumes above the dead volumes, and nothing is NaN or
infinite. A stalled cylinder is a valid result.

The generator, the bounds and the checks are plain functions, so that
``scripts/property_soak.py`` runs many more cases with the same ranges and laws.
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing
import random
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, example, given, settings
from hypothesis import strategies as st

import pneusim
from pneusim import Initial, Scenario, SimulationError, SolverOptions, Step
from pneusim.model import layout as lay

PA = 101325.0
"""Ambient pressure of every drawn system (the default), Pa."""
X_S_MAX = 2.1e-3
"""The default spool stop, m."""

MODELS = ("thermal", "isothermal", "polytropic")
ENGINES = ("compiled", "scipy")
KINDS = ("extend", "retract", "bridge", "closed", "random", "locked")
STROKE_END = 0.5e-3

MAX_STEPS = 20000
"""Integration steps allowed per run: bounds the work of one run (a few seconds)."""
CASE_SECONDS = 120.0
"""Wall-clock limit of one run, enforced from outside it (a longer one is a hang)."""


# --- drawing cases ---------------------------------------------------------------------

class Draw:
    """What the case generator needs: numbers in a range, a choice, a coin."""

    def uniform(self, lo: float, hi: float) -> float:
        raise NotImplementedError

    def integer(self, lo: int, hi: int) -> int:
        raise NotImplementedError

    def choice(self, options: Sequence[Any]) -> Any:
        return options[self.integer(0, len(options) - 1)]

    def log_uniform(self, lo: float, hi: float) -> float:
        return min(hi, max(lo, math.exp(self.uniform(math.log(lo), math.log(hi)))))

    def chance(self, p: float) -> bool:
        return self.uniform(0.0, 1.0) < p


class RandomDraw(Draw):
    """Draws from :class:`random.Random` (the soak script)."""

    def __init__(self, rng: random.Random) -> None:
        self.rng = rng

    def uniform(self, lo: float, hi: float) -> float:
        return self.rng.uniform(lo, hi)

    def integer(self, lo: int, hi: int) -> int:
        return self.rng.randint(lo, hi)


class HypothesisDraw(Draw):
    """Draws from hypothesis (shrinkable)."""

    def __init__(self, draw: Callable[[st.SearchStrategy], Any]) -> None:
        self.draw = draw

    def uniform(self, lo: float, hi: float) -> float:
        return self.draw(st.floats(lo, hi, allow_nan=False, allow_infinity=False))

    def integer(self, lo: int, hi: int) -> int:
        return self.draw(st.integers(lo, hi))


@dataclass(frozen=True)
class Case:
    """One drawn run: parameter overrides, initial state, a one-step task, the engine."""

    overrides: dict[str, Any]
    initial: dict[str, Any]
    kind: str
    valve: float
    bridge: bool
    duration: float
    locked: bool = False
    engine: str = "compiled"
    max_seconds: float = 600.0

    def system(self) -> pneusim.System:
        return pneusim.System().with_overrides(self.overrides)

    def scenario(self) -> Scenario:
        if self.kind == "extend":
            step = Step("extend", "extend", valve=self.valve, bridge=self.bridge,
                        until=f"x >= extended - {STROKE_END}", timeout=self.duration)
        elif self.kind == "retract":
            step = Step("retract", "retract", valve=self.valve, bridge=self.bridge,
                        until=f"x <= retracted + {STROKE_END}", timeout=self.duration)
        else:
            phase = "dwell" if self.kind == "closed" else "other"
            step = Step(self.kind, phase, valve=self.valve, bridge=self.bridge,
                        duration=self.duration)
        return Scenario("property", (step,), Initial(**self.initial), locked=self.locked)

    def options(self, max_steps: int = MAX_STEPS) -> SolverOptions:
        return SolverOptions(engine=self.engine, max_steps=max_steps,
                             max_seconds=self.max_seconds)

    def hits_known_bug_1(self) -> bool:
        """Whether the piston starts on a stop inside the stick band (known bug 1)."""
        v = self.initial.get("v", 0.0)
        x = self.initial["x"]
        half = 0.5 * self.overrides.get("cylinder.L", pneusim.System().cylinder.L)
        at_stop = x in ("retracted", "extended") or (
            not isinstance(x, str) and abs(x) >= half)
        dV = self.overrides.get("friction.dV", pneusim.System().friction.dV)
        return not self.locked and at_stop and 0.0 < abs(v) < dV


def max_force(P: float, D: float) -> float:
    """The extending force of chamber 1 at ``P`` against chamber 2 at ambient, N."""
    return (P - PA) * math.pi * D * D / 4.0


def draw_case(dr: Draw, engine: str | None = None, known_bugs: bool = False) -> Case:
    """Draw a valid system, initial state and one-step task from the documented ranges.

    ``engine`` None draws it too. ``known_bugs`` False keeps away from the initial states
    of known bug 1 (tested on its own): a piston on a stop inside the stick band.
    """
    Ps = dr.uniform(2e5, 10e5)
    D = dr.log_uniform(0.010, 0.100)
    d = D * (0.0 if dr.chance(0.15) else dr.uniform(0.0, 0.7))
    L = dr.log_uniform(0.010, 1.0)
    F_max = max_force(Ps, D)
    # Friction from none to stalling (F_stick up to 1.5 times the largest force), load from
    # none to more than the cylinder can move (also 1.5 times), pushing against extension.
    F_stick = 0.0 if dr.chance(0.2) else F_max * dr.uniform(0.0, 1.5)
    F_slip = F_stick * dr.uniform(0.0, 1.0)
    F_L = 0.0 if dr.chance(0.3) else F_max * dr.uniform(0.0, 1.5)
    model = dr.choice(MODELS)
    ov: dict[str, Any] = {
        "supply.Ps": Ps,
        "cylinder.D": D,
        "cylinder.d": d,
        "cylinder.L": L,
        "cylinder.V01": dr.log_uniform(1e-7, 5e-5),
        "cylinder.V02": dr.log_uniform(1e-7, 5e-5),
        "cylinder.M_p": dr.log_uniform(0.02, 3.0),
        "load.M_L": 0.0 if dr.chance(0.2) else dr.log_uniform(0.1, 50.0),
        "load.F_L": F_L,
        "friction.F_stick": F_stick,
        "friction.F_slip": F_slip,
        "friction.beta": 0.0 if dr.chance(0.3) else dr.log_uniform(1.0, 1000.0),
        "chamber.model": model,
        "chamber.h": dr.choice((0.0, 30.0, dr.log_uniform(1.0, 300.0))),
        "tube.L_t": 0.0 if dr.chance(0.25) else dr.log_uniform(0.05, 10.0),
        "tube.D_t": dr.log_uniform(0.002, 0.008),
        "tube.segments": dr.integer(2, 4),
        "valve.n_h": dr.integer(1, 6),
        "bridge.D_b": 0.0 if dr.chance(0.2) else dr.log_uniform(5e-4, 5e-3),
        "bridge.t_sw": dr.choice((0.0, 2e-3, dr.uniform(0.0, 0.01))),
    }

    def pressure() -> float | str:
        # Named, or anything from half the ambient (a chamber under vacuum) to above supply.
        return dr.choice(("ambient", "supply", dr.uniform(0.5 * PA, 1.2 * Ps)))

    x0 = dr.choice(("retracted", "extended", "mid", dr.uniform(-0.5 * L, 0.5 * L)))
    initial: dict[str, Any] = {
        "x": x0,
        "P1": pressure(),
        "P2": pressure(),
        "x_s": 0.0 if dr.chance(0.5) else dr.uniform(-X_S_MAX, X_S_MAX),
    }
    if dr.chance(0.2):
        # Any direction, also into the stop the piston starts on; from inside the stick
        # band (|v| < dV = 1 mm/s) to 1 m/s.
        v0 = dr.choice((-1.0, 1.0)) * dr.choice(
            (dr.log_uniform(1e-6, 1e-3), dr.log_uniform(1e-3, 1.0), dr.uniform(0.0, 1.0)))
        case = Case({"cylinder.L": L}, {"x": x0, "v": v0}, "closed", 0.0, False, 0.0)
        initial["v"] = 0.0 if case.hits_known_bug_1() and not known_bugs else v0
    if model == "thermal" and dr.chance(0.3):
        initial["T1"] = dr.uniform(250.0, 350.0)
        initial["T2"] = dr.uniform(250.0, 350.0)
    kind = dr.choice(KINDS)
    locked = kind == "locked"
    if kind == "extend":
        valve, bridge = 1.0, False
    elif kind == "retract":
        valve, bridge = -1.0, False
    elif kind == "bridge":
        valve, bridge = 0.0, True
    elif kind == "closed":
        valve, bridge = 0.0, False
    elif kind == "locked":
        valve, bridge = dr.choice((-1.0, 1.0)), dr.chance(0.3)
    else:
        valve, bridge = dr.uniform(-1.0, 1.0), dr.chance(0.5)
    duration = 0.05 if locked else dr.uniform(0.05, 0.3)
    if engine is None:
        engine = "scipy" if dr.chance(0.25) else "compiled"
    return Case(ov, initial, kind, valve, bridge, duration, locked, engine)


@st.composite
def cases(draw: Callable[[st.SearchStrategy], Any], engine: str = "compiled") -> Case:
    """Hypothesis strategy of :class:`Case` on ``engine``."""
    return draw_case(HypothesisDraw(draw), engine)


# --- bounds ----------------------------------------------------------------------------

WAVE_FACTOR = 2.0
"""Reflection in a tube: a step from ``P_lo`` up to ``P_src`` arriving at a closed end
doubles there, ``P_lo + 2 (P_src - P_lo) < 2 P_src``; a chamber at the end, the line's
resistance and the valve's orifice only damp it (the Mach-1 cap keeps every wave >= 0)."""
MARGIN = 1.25
"""Margin on the bound for what its derivation leaves out: the output grid samples the
kinetic energy between its peaks, a cold gas warms at the wall. Calibrated by
``scripts/property_soak.py``: no drawn case came within it."""


def compression_ratio(eps: float, n: float) -> float:
    """Largest ``P_peak / P_b`` when a gas at ``P_b`` absorbs the energy ``eps P_b V0``.

    The gas is compressed with ``P V^n`` constant (``n = 1`` isothermal, ``kappa``
    adiabatic; air leaving only lowers the pressure) from ``V_s`` to ``V_pk >= V0`` by a
    piston whose kinetic energy ``E_k`` pays for the work beyond ``P_b`` (the forces that
    push it are at most ``P_b A``): ``int (P - P_b) dV <= E_k``. With the volume ratio
    ``q = V_s / V_pk`` that is ``P_b V_s h(q) <= E_k``, ``h`` rising from 0, so the worst
    case starts from the smallest ``V_s = q V0``: ``q h(q) <= eps`` with
    ``q h(q) = q (q^(n-1) - 1) / (n - 1) - q + 1`` (``q ln q - q + 1`` for ``n = 1``), and
    ``P_peak / P_b = q^n``.
    """
    if eps <= 0.0:
        return 1.0

    def g(q: float) -> float:
        if n == 1.0:
            return q * math.log(q) - q + 1.0
        return q * (q ** (n - 1.0) - 1.0) / (n - 1.0) - q + 1.0

    lo, hi = 1.0, 2.0
    while g(hi) < eps:
        lo, hi = hi, hi * 2.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if g(mid) < eps:
            lo = mid
        else:
            hi = mid
    return hi**n


def pressure_bounds(system: pneusim.System, init: dict[str, float], E_k: float,
                    locked: bool = False) -> tuple[float, float, float, float]:
    """Upper bounds ``(P1, P2, p_v1, p_v2)`` that a correct model cannot exceed, Pa.

    ``init`` is the resolved initial state, ``E_k`` the largest kinetic energy of the
    moving mass in the run, J. The air comes from the supply or was there at the start, so
    no source is above ``P_src = max(Ps, P1(0), P2(0))`` (a chamber that starts colder than
    the wall counts at the pressure it warms to, ``P T_w / T``); the exhaust is below.
    What raises a chamber above its source:

    - wave reflection in a tube (:data:`WAVE_FACTOR`): a chamber's pressure stays below
      ``P_drive = 2 P_src``;
    - the piston pressing on the chamber: at rest against a closed chamber 2 it holds
      ``P2 A2 = P1 A1 - Pa Ar - F_L``, so ``P2 <= P_drive A1 / A2`` (``F_L >= 0`` opposes
      extension); against chamber 1, ``P1 <= (P_drive A2 + Pa Ar + F_L) / A1``. With
      ``P_drive`` these give the static bounds ``P_b1``, ``P_b2``;
    - a moving piston stopped by the gas (cushioning): its kinetic energy compresses the
      chamber beyond ``P_b``, at most by :func:`compression_ratio` of
      ``eps = E_k / (P_b V0)`` (``V0`` the dead volume), isothermal (``n = 1``) for the
      isothermal model, adiabatic (``n = kappa``) for the others (the polytropic
      exponents lie in ``[1, kappa]``).

    The valve end of a tube sees a chamber's pressure, raised by the piston, double at a
    closed edge, so its bound is :data:`WAVE_FACTOR` times the chamber's. A locked piston
    compresses nothing: every pressure stays below ``P_drive``. Every bound is multiplied
    by :data:`MARGIN`: for a locked piston all four are ``2.5 P_src``, and with the piston
    at rest (``E_k = 0``) the cap side's is ``2.5 P_src`` too, unless the load presses on
    it; a model that loses stability (the delayed-and-scaled eq. (3) swings beyond twice
    the supply, docs/model.md) or explodes is caught, and one that goes negative by the
    lower bound, 0.
    """
    c = system.cylinder
    T_w = system.chamber.T_w
    thermal = system.chamber.model == "thermal"
    warm1 = max(1.0, T_w / init["T1"]) if thermal else 1.0
    warm2 = max(1.0, T_w / init["T2"]) if thermal else 1.0
    P_src = max(system.supply.Ps, init["P1"] * warm1, init["P2"] * warm2)
    P_drive = WAVE_FACTOR * P_src
    if locked:
        return (MARGIN * P_drive,) * 4
    F_L = system.load.F_L
    P_b1 = max(P_drive, (P_drive * c.A2 + PA * c.Ar + max(F_L, 0.0)) / c.A1)
    P_b2 = max(P_drive, (P_drive * c.A1 + max(-F_L, 0.0)) / c.A2)
    n = 1.0 if system.chamber.model == "isothermal" else system.gas.kappa
    b1 = MARGIN * P_b1 * compression_ratio(E_k / (P_b1 * c.V01), n)
    b2 = MARGIN * P_b2 * compression_ratio(E_k / (P_b2 * c.V02), n)
    wave = WAVE_FACTOR if system.tube.L_t > 0.0 else 1.0
    return b1, b2, wave * b1, wave * b2


# --- the laws --------------------------------------------------------------------------

def mass_reference(system: pneusim.System) -> float:
    """Air the cylinder holds full at supply pressure, kg (the scale of the mass errors)."""
    c = system.cylinder
    return system.supply.Ps * (c.V01 + c.V02 + c.A1 * c.L) / (system.gas.R * system.chamber.T_w)


MASS_TOL = 1e-5
"""Mass balances hold to ``MASS_TOL x`` :func:`mass_reference`. The flow integrals are
integrated with ``atol = rtol m_ref`` (``rtol = 1e-6``), so each accepted step errs by
about ``1e-6 m_ref`` at most and a short run's errors stay well below ``1e-5 m_ref``
(measured: below ``1e-6``). A sign or a factor wrong in any flow errs by the order of the
flow moved, ``0.01-1 m_ref``."""
GEOM_TOL = 1e-6
"""Positions within ``GEOM_TOL L`` of the stroke, volumes within ``GEOM_TOL A L`` of the
dead volumes: the integrator's absolute tolerance on ``x`` (``rtol L``, ``rtol = 1e-6``).
The compiled engine keeps a held piston exactly on its stop; scipy's Radau lets it drift
by rounding in its Newton iterations (measured: up to ``8e-8 L``)."""


TUBE_AIR = "tube air negative"
"""The law a tube's air content (``m_t1``, ``m_t2``) obeys, >= 0 (also a test of its own)."""


def kinetic_energy(system: pneusim.System, v: np.ndarray) -> float:
    """Largest kinetic energy of piston and load over a velocity series, J."""
    M = system.cylinder.M_p + system.load.M_L
    return float(0.5 * M * np.max(np.square(v))) if len(v) else 0.0


def violations(case: Case, system: pneusim.System, result: pneusim.Result,
               facts: dict[str, Any] | None = None) -> list[str]:
    """Every law a finished run breaks, as messages (empty: all hold).

    ``facts``, if given, receives measured figures (ratios to the bounds, the mass gap).
    """
    facts = {} if facts is None else facts
    bad: list[str] = []
    d = result.timeseries
    c = system.cylinder
    init = case.scenario().initial.resolve(system)
    numeric = d.to_numpy(dtype=float)
    if not np.all(np.isfinite(numeric)):
        cols = [col for col in d.columns if not np.all(np.isfinite(d[col].to_numpy(float)))]
        return [f"non-finite values in {cols}"]
    for key, value in result.summary.items():
        if isinstance(value, float) and not math.isfinite(value):
            bad.append(f"summary {key} = {value}")
    t = d.t.to_numpy()
    if len(t) < 1 or t[0] != 0.0:
        return ["the time series does not start at t = 0"]
    if np.any(np.diff(t) < 0):
        bad.append("time goes backwards")

    # Pressures: positive and bounded (pressure_bounds).
    E_k = kinetic_energy(system, d.v.to_numpy())
    bounds = pressure_bounds(system, init, E_k, case.locked)
    ratio = 0.0
    for col, hi in zip(("P1", "P2", "p_v1", "p_v2"), bounds, strict=True):
        lo_v, hi_v = d[col].min(), d[col].max()
        ratio = max(ratio, hi_v / hi)
        if not lo_v > 0.0:
            bad.append(f"{col} falls to {lo_v:.6g} Pa")
        if not hi_v < hi:
            bad.append(f"{col} rises to {hi_v:.6g} Pa, above the bound {hi:.6g} Pa "
                       f"(E_k = {E_k:.3g} J)")
    facts["P_over_bound"] = ratio
    facts["P_over_src"] = max(d.P1.max(), d.P2.max()) / max(system.supply.Ps, init["P1"],
                                                            init["P2"])
    facts["P_min_over_Pa"] = min(d.P1.min(), d.P2.min(), d.p_v1.min(), d.p_v2.min()) / PA
    for col in ("T1", "T2"):
        if not d[col].min() > 0.0:
            bad.append(f"{col} falls to {d[col].min():.6g} K")
    facts["T_range"] = (float(min(d.T1.min(), d.T2.min())), float(max(d.T1.max(), d.T2.max())))

    # Piston within the stroke, volumes above the dead volumes and consistent with x.
    half = 0.5 * c.L
    x_tol = GEOM_TOL * c.L
    if d.x.min() < -half - x_tol or d.x.max() > half + x_tol:
        bad.append(f"x leaves the stroke: [{d.x.min():.9g}, {d.x.max():.9g}], L/2 = {half:g}")
    for col, V0 in (("V1", c.V01), ("V2", c.V02)):
        if d[col].min() < V0 - c.A1 * x_tol:
            bad.append(f"{col} = {d[col].min():.6g} m^3 below its dead volume {V0:.6g}")
    V1 = c.V01 + c.A1 * (half + d.x)
    V2 = c.V02 + c.A2 * (half - d.x)
    vscale = c.V01 + c.V02 + c.A1 * c.L
    if np.abs(V1 - d.V1).max() > 1e-12 * vscale or np.abs(V2 - d.V2).max() > 1e-12 * vscale:
        bad.append("V1, V2 disagree with x")
    if case.locked and (d.x.max() - d.x.min() > x_tol or np.abs(d.v).max() > 0.0):
        bad.append(f"a locked piston moved: x in [{d.x.min():.3g}, {d.x.max():.3g}], "
                   f"|v| <= {np.abs(d.v).max():.3g}")
    if np.abs(d.x_s).max() > system.valve.x_s_max * (1 + GEOM_TOL):
        bad.append(f"the spool leaves its stops: |x_s| = {np.abs(d.x_s).max():.6g}")
    if d.b.min() < 0.0 or d.b.max() > 1.0:
        bad.append(f"bridge opening outside [0, 1]: [{d.b.min():g}, {d.b.max():g}]")
    if d.m1.min() <= 0.0 or d.m2.min() <= 0.0:
        bad.append("a chamber holds no air")

    # Mass. The polytropic model (eq. 2 as printed) is documented to conserve no mass; it
    # is held to the bounds only.
    m_ref = mass_reference(system)
    tol = MASS_TOL * m_ref
    for col in ("m_t1", "m_t2"):
        if d[col].min() < -tol:
            bad.append(f"{TUBE_AIR}: {col} falls to {d[col].min():.6g} kg")
    facts["mass_gap"] = 0.0
    if system.chamber.model != "polytropic":
        # supply - exhaust = change of the air held in the chambers and the tubes
        held = d.m1 + d.m2 + d.m_t1 + d.m_t2
        gap = float(np.abs((held - held.iloc[0]) - (d.m_sup - d.m_ex)).max())
        facts["mass_gap"] = gap / m_ref
        if not gap <= tol:
            bad.append(f"supply - exhaust != change of air held: off by {gap:.3g} kg "
                       f"({gap / m_ref:.2g} m_ref)")
        # each chamber's air read from its state, P V / (R T), against its initial air
        # plus what its tube delivered and the bridge moved, at the end of every step
        R = system.gas.R
        pv1 = (d.P1 * d.V1 / (R * d.T1)).to_numpy()
        pv2 = (d.P2 * d.V2 / (R * d.T2)).to_numpy()
        for col, pv in (("m1", pv1), ("m2", pv2)):
            if np.abs(d[col].to_numpy() - pv).max() > tol:
                bad.append(f"{col} disagrees with P V / (R T)")
        for rec in result.steps:
            row = int(np.nonzero(t <= rec.t_end)[0][-1])
            y = rec.y_end
            e1 = pv1[row] - (pv1[0] + y[lay.I_MIN1] - y[lay.I_MBR])
            e2 = pv2[row] - (pv2[0] + y[lay.I_MIN2] + y[lay.I_MBR])
            if not max(abs(e1), abs(e2)) <= tol:
                bad.append(f"step {rec.name}: chamber air P V / (R T) != initial + integrated "
                           f"flows (off by {e1:.3g}, {e2:.3g} kg)")
    if system.chamber.model == "isothermal" and (
            np.abs(d.T1 - system.chamber.T_w).max() > 0 or
            np.abs(d.T2 - system.chamber.T_w).max() > 0):
        bad.append("isothermal chambers leave the wall temperature")

    # The summary agrees with the series; a step that timed out has no stroke time.
    s = result.summary
    supply = d.m_sup.iloc[-1] - d.m_sup.iloc[0]
    if abs(s["supply_air_kg"] - supply) > 1e-9 * m_ref:
        bad.append(f"summary supply air {s['supply_air_kg']:.6g} != series {supply:.6g}")
    rec = result.steps[-1]
    if rec.ended_by == "timeout" and (s["extension_time_s"] is not None
                                      or s["retraction_time_s"] is not None):
        bad.append("a timed-out stroke has a stroke time")
    if rec.ended_by == "timeout" and rec.name not in s["timed_out_steps"]:
        bad.append("a timed-out step is not listed in timed_out_steps")
    end = case.duration
    if not t[-1] <= end * (1 + 1e-9) + 1e-12:
        bad.append(f"the run ends at {t[-1]:.9g} s, after its step's {end:g} s")
    if rec.ended_by in ("duration", "timeout") and abs(t[-1] - end) > 1e-9 * max(end, 1.0):
        bad.append(f"a step of {end:g} s ended at {t[-1]:.9g} s")
    facts.update(
        x_min=float(d.x.min()), x_max=float(d.x.max()), v_absmax=float(np.abs(d.v).max()),
        P1_first=float(d.P1.iloc[0]), P1_last=float(d.P1.iloc[-1]), E_k=E_k,
        extension_time_s=s["extension_time_s"], timed_out_steps=list(s["timed_out_steps"]),
        ended_by=rec.ended_by, n_steps=result.n_steps)
    return bad


# --- running a case, in a worker process with a time limit -----------------------------

@dataclass
class Outcome:
    """What one run gave.

    ``status``: ``ok`` (finished, every law holds), ``simulation-error`` (the documented
    error), ``violation`` (finished, a law broken), ``hang`` (past its time limit) or
    ``crash`` (any other exception). ``detail`` says what; ``facts`` holds measured
    figures of a finished run.
    """

    status: str
    detail: list[str]
    seconds: float
    facts: dict[str, Any] = field(default_factory=dict)


def run_case(case: Case, max_steps: int = MAX_STEPS) -> Outcome:
    """Build and run ``case`` in this process; classify the outcome, check the laws."""
    t0 = time.perf_counter()
    try:
        system = case.system()
        scenario = case.scenario()
        result = pneusim.simulate(system, scenario, case.options(max_steps))
    except SimulationError as exc:
        text = str(exc)
        if "\n" in text or not text.startswith("simulation failed at t = "):
            return Outcome("crash", [f"malformed SimulationError: {text!r}"],
                           time.perf_counter() - t0)
        return Outcome("simulation-error", [text], time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001 - anything else is a finding
        return Outcome("crash", [f"{type(exc).__name__}: {exc}"], time.perf_counter() - t0)
    seconds = time.perf_counter() - t0
    facts: dict[str, Any] = {}
    try:
        bad = violations(case, system, result, facts)
    except Exception as exc:  # noqa: BLE001 - a result the checks cannot read
        bad = [f"the result cannot be checked: {type(exc).__name__}: {exc}"]
    return Outcome("violation" if bad else "ok", bad, seconds, facts)


def _serve(conn: Any) -> None:
    """Worker process: run the cases that come down ``conn``, send back the outcomes."""
    while True:
        try:
            job = conn.recv()
        except EOFError:
            return
        if job is None:
            return
        case, max_steps = job
        conn.send(run_case(case, max_steps))


class Worker:
    """A process that runs cases; one that runs past its limit is killed and replaced.

    A compiled (numba) run cannot be interrupted from inside the process, so the time limit
    is kept from outside.
    """

    def __init__(self) -> None:
        self.ctx = multiprocessing.get_context("spawn")
        self.proc: Any = None
        self.conn: Any = None

    def _start(self) -> None:
        self.conn, child = self.ctx.Pipe()
        self.proc = self.ctx.Process(target=_serve, args=(child,), daemon=True)
        self.proc.start()
        child.close()

    def run(self, case: Case, max_steps: int = MAX_STEPS,
            seconds: float = CASE_SECONDS) -> Outcome:
        if self.proc is None or not self.proc.is_alive():
            self._start()
        t0 = time.perf_counter()
        self.conn.send((case, max_steps))
        if self.conn.poll(seconds):
            try:
                return self.conn.recv()
            except EOFError:
                self.close()
                return Outcome("crash", ["the worker process died"], time.perf_counter() - t0)
        self.close()
        return Outcome("hang", [f"no result after {seconds:g} s"], time.perf_counter() - t0)

    def close(self) -> None:
        if self.proc is not None:
            if self.proc.is_alive():
                self.proc.kill()
            self.proc.join(5)
            self.conn.close()
        self.proc = None


def describe(case: Case) -> str:
    """The case as Python source, to reproduce a finding."""
    return (f"Case(overrides={case.overrides!r}, initial={case.initial!r}, kind={case.kind!r}, "
            f"valve={case.valve!r}, bridge={case.bridge!r}, duration={case.duration!r}, "
            f"locked={case.locked!r}, engine={case.engine!r}, "
            f"max_seconds={case.max_seconds!r})")


# --- the tests -------------------------------------------------------------------------

CI = settings(max_examples=30, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                     HealthCheck.filter_too_much])
NO_SHRINK = (Phase.explicit, Phase.reuse, Phase.generate)
"""For the slow scipy runs: report the first failing case as drawn."""


@pytest.fixture(scope="module")
def worker():
    w = Worker()
    # The first run of a fresh process loads (or compiles) the engine: not counted.
    w.run(draw_case(RandomDraw(random.Random(0)), "compiled"), seconds=600.0)
    yield w
    w.close()


def assert_clean(case: Case, outcome: Outcome) -> None:
    """Finished with every law holding, or the documented error."""
    assert outcome.status in ("ok", "simulation-error"), (
        f"{outcome.status}: {outcome.detail}\n{describe(case)}")


@settings(CI, max_examples=300)
@given(case=cases("compiled"))
def test_compiled_runs_finish_or_fail_cleanly_and_obey_the_laws(worker, case):
    assert_clean(case, worker.run(case))


@settings(CI, max_examples=6, phases=NO_SHRINK)
@given(case=cases("scipy"))
def test_scipy_runs_finish_or_fail_cleanly_and_obey_the_laws(worker, case):
    # scipy's runs with tubes take a second or more each: six here, thirty in the slow part
    assert_clean(case, worker.run(case))


@pytest.mark.slow
@settings(CI, max_examples=30, phases=NO_SHRINK)
@given(case=cases("scipy"))
def test_more_scipy_runs_finish_or_fail_cleanly_and_obey_the_laws(worker, case):
    assert_clean(case, worker.run(case))


@settings(CI, max_examples=60)
@given(case=cases("compiled").filter(lambda c: c.overrides["chamber.model"] == "isothermal"))
def test_isothermal_chambers_hold_exactly_their_integrated_flows(worker, case):
    # m = P V / (R T_w) exactly: each chamber's air read from its pressure equals its
    # initial air plus what its tube delivered and the bridge moved (checked by
    # violations() at every step's end), and supply - exhaust the change of air held.
    outcome = worker.run(case)
    assert_clean(case, outcome)
    if outcome.status == "ok":
        assert outcome.facts["mass_gap"] <= MASS_TOL


@st.composite
def stalled_cases(draw: Callable[[st.SearchStrategy], Any], engine: str) -> Case:
    """An extension the cylinder cannot make: load or breakaway friction above its force."""
    case = draw_case(HypothesisDraw(draw), engine)
    ov = dict(case.overrides)
    Ps, D = ov["supply.Ps"], ov["cylinder.D"]
    if ov["tube.L_t"] == 0.0:
        # Valve on the cylinder: chamber 1 fills to Ps at most.
        over = max_force(Ps, D) * draw(st.floats(1.05, 3.0))
    else:
        # A tube can reflect chamber 1 up to 2 Ps (WAVE_FACTOR) for a moment.
        over = max_force(WAVE_FACTOR * Ps, D) * draw(st.floats(1.05, 2.0))
    if draw(st.booleans()):
        ov["load.F_L"] = over
    else:
        ov["friction.F_stick"] = over
        ov["friction.F_slip"] = over * draw(st.floats(0.0, 1.0))
        ov["load.F_L"] = 0.0
    initial = {"x": "retracted", "P1": "ambient", "P2": "ambient"}
    return Case(ov, initial, "extend", 1.0, False, draw(st.floats(0.05, 0.2)), engine=engine)


@settings(CI, max_examples=20)
@given(case=stalled_cases("compiled") | stalled_cases("scipy"))
def test_a_stalled_cylinder_is_a_result_not_an_error(worker, case):
    # Chamber 2 at ambient, chamber 1 at most at P_drive: the net force never exceeds the
    # load or the breakaway friction, so the piston never leaves the retracted stop. The
    # step times out; the run is a valid result.
    outcome = worker.run(case)
    assert outcome.status == "ok", f"{outcome.status}: {outcome.detail}\n{describe(case)}"
    f = outcome.facts
    assert f["x_max"] == -0.5 * case.overrides["cylinder.L"]
    assert f["v_absmax"] == 0.0
    assert f["extension_time_s"] is None
    assert f["timed_out_steps"] == ["extend"]
    assert f["P1_last"] > f["P1_first"]  # the valve did fill chamber 1


# A starting velocity that a switch must act on at once (found by the soak, fixed in
# c5c3499, "A starting state gets a consistent mode"): before, the piston went through
# the stop it started on, or friction reversed a piston inside the stick band.

@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("x0,v0", [("retracted", -0.3), ("extended", 0.3)])
def test_a_piston_started_into_a_stop_stays_within_the_stroke(worker, engine, x0, v0):
    case = Case({"cylinder.L": 0.2}, {"x": x0, "v": v0, "P1": "supply", "P2": "supply"},
                "closed", 0.0, False, 0.05, engine=engine)
    outcome = worker.run(case)
    assert outcome.status == "ok", outcome.detail
    assert -0.1 <= outcome.facts["x_min"] and outcome.facts["x_max"] <= 0.1


@pytest.mark.parametrize("engine", ENGINES)
def test_a_piston_started_inside_the_stick_band_sticks(worker, engine):
    # Valve closed, both chambers at ambient, no tube, no load: nothing pushes the piston,
    # which can only slow down (before the fix the compiled engine ended up sliding back and
    # forth at 0.087 m/s, scipy's took 2000 steps for the first 0.18 ms).
    case = Case({"tube.L_t": 0.0}, {"x": "mid", "v": 5e-4, "P1": "ambient", "P2": "ambient"},
                "closed", 0.0, False, 0.1, engine=engine)
    outcome = worker.run(case, max_steps=2000)
    assert outcome.status == "ok", outcome.detail
    assert outcome.facts["v_absmax"] <= 5e-4


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("x0,v0,P1,P2", [("retracted", 1e-4, "ambient", "supply"),
                                         ("extended", -1e-4, "supply", "ambient")])
def test_a_piston_started_on_a_stop_inside_the_stick_band_stays_on_it(worker, engine, x0, v0,
                                                                      P1, P2):
    case = Case({"cylinder.L": 0.2}, {"x": x0, "v": v0, "P1": P1, "P2": P2}, "closed", 0.0,
                False, 0.05, engine=engine)
    assert case.hits_known_bug_1()
    outcome = worker.run(case)
    assert outcome.status == "ok", outcome.detail


TUBE_OSCILLATION_CASE = Case(
    overrides={"supply.Ps": 816056.8391983908, "cylinder.D": 0.07243618490728014,
               "cylinder.d": 0.04126069511209751, "cylinder.L": 0.14153283450761425,
               "cylinder.V01": 6.668623318471414e-06, "cylinder.V02": 2.9917727877113165e-05,
               "cylinder.M_p": 1.1312180478427127, "load.M_L": 0.0,
               "load.F_L": 3637.6941744771407, "friction.F_stick": 0.0, "friction.F_slip": 0.0,
               "friction.beta": 1.2820825032348, "chamber.model": "isothermal", "chamber.h": 30.0,
               "tube.L_t": 0.0612, "tube.D_t": 0.0052, "tube.segments": 3, "valve.n_h": 6,
               "bridge.D_b": 0.0, "bridge.t_sw": 0.0},
    initial={"x": "mid", "P1": 426759.6367246676, "P2": "supply", "x_s": 0.0},
    kind="closed", valve=0.0, bridge=False, duration=0.06)
"""A free piston (no friction, 3.6 kN load) oscillating between two closed chambers, a
6 cm tube of 5.2 mm bore (segment delay 70 us) on each. Found by the soak (seed 12)."""


TUBE_TRANSIENT_CASE = Case(
    overrides={"supply.Ps": 509232.0, "cylinder.D": 0.0820849986238988, "cylinder.d": 0.0,
               "cylinder.L": 1.0, "cylinder.V01": 2.2603294069810542e-06,
               "cylinder.V02": 2.2603294069810542e-06, "cylinder.M_p": 0.36787944117144233,
               "load.M_L": 0.0, "load.F_L": 0.0, "friction.F_stick": 0.0,
               "friction.F_slip": 0.0, "friction.beta": 0.0, "chamber.model": "isothermal",
               "chamber.h": 0.0, "tube.L_t": 1.0, "tube.D_t": 0.006737946999085467,
               "tube.segments": 2, "valve.n_h": 1, "bridge.D_b": 0.0, "bridge.t_sw": 0.0},
    initial={"x": 0.25, "P1": 597356.0, "P2": "ambient", "x_s": 0.0},
    kind="closed", valve=0.0, bridge=False, duration=0.25, engine="scipy")
"""A free piston pushed by 6 bar against 1 bar, valve closed, 1 m tubes of 6.7 mm bore
(segment delay 1.7 ms). Found by hypothesis on the scipy engine; the test runs it on the
compiled one (1 s; scipy's takes 27 s since the fix shortens its steps)."""


# Found by the soak and by hypothesis; at c5c3499 both examples failed (m_t2 fell to
# -1.5e-4 kg in a tube holding +1.25e-4 kg at 3 bar, scipy engine, default options; m_t1 to
# -1.4e-6 kg, compiled engine), as the delay history, linear between steps of a whole
# segment delay, lost and made air in transit; fixed by shortening the steps while the
# waves change fast (tubes.WAVE_STEP).
@settings(CI, max_examples=40)
@example(case=dataclasses.replace(TUBE_TRANSIENT_CASE, engine="compiled"))
@example(case=TUBE_OSCILLATION_CASE)
@given(case=cases("compiled"))
def test_a_tube_never_holds_negative_air(worker, case):
    # A tube's air is the integral of its end flows; its pressure waves stay >= 0 (the
    # Mach-1 cap), so what it holds, A_t/c^2 times the integral of p along it, is >= 0,
    # and the two agree up to the discretisation of the delay (docs: about 1 %).
    outcome = worker.run(case)
    broken = [m for m in outcome.detail if m.startswith(TUBE_AIR)]
    assert not broken, f"{broken}\n{describe(case)}"


WAVE_READ_CASE = Case(
    overrides={"supply.Ps": 223090.25987144827, "cylinder.D": 0.01383066499164375,
               "cylinder.d": 0.0007395179002620308, "cylinder.L": 0.17780715414967013,
               "cylinder.V01": 1.5461445239901942e-07, "cylinder.V02": 3.6019391714411416e-06,
               "cylinder.M_p": 2.6621395922047606, "load.M_L": 0.0, "load.F_L": 0.0,
               "friction.F_stick": 5.778082272366198, "friction.F_slip": 3.545052555583643,
               "friction.beta": 49.31640526505692, "chamber.model": "isothermal",
               "chamber.h": 30.0, "tube.L_t": 1.206436408189326,
               "tube.D_t": 0.0064486556013015174, "tube.segments": 4, "valve.n_h": 5,
               "bridge.D_b": 0.004263860693034551, "bridge.t_sw": 0.004425750491829291},
    initial={"x": 0.06673876381811278, "P1": 111256.57903736821, "P2": "ambient",
             "x_s": 0.0, "v": -0.2443827834114085},
    kind="random", valve=-0.6503585228541306, bridge=True, duration=0.14393423055558946)
"""Found by the soak (seed 21, case 1222)."""


def test_the_compiled_engine_never_reads_a_wave_not_yet_computed(worker):
    outcome = worker.run(WAVE_READ_CASE)
    assert outcome.status in ("ok", "simulation-error"), outcome.detail


def test_compression_ratio_limits():
    # No energy: no rise. The isothermal and adiabatic curves against closed forms.
    assert compression_ratio(0.0, 1.0) == 1.0
    q = compression_ratio(10.0, 1.0)
    assert q * math.log(q) - q + 1 == pytest.approx(10.0, rel=1e-9)
    p = compression_ratio(10.0, 1.4)
    qv = p ** (1 / 1.4)
    assert qv * (qv**0.4 - 1) / 0.4 - qv + 1 == pytest.approx(10.0, rel=1e-9)
    assert p > q  # adiabatic compression rises faster


def test_pressure_bound_is_not_vacuous():
    # A still piston on the reference system: the cap side may reach 2.5 Ps at most
    # (2 for reflection, 1.25 margin), the rod side A1 / A2 more. A model that swings beyond
    # that or explodes fails.
    system = pneusim.System()
    init = {"P1": PA, "P2": system.supply.Ps, "T1": 293.15, "T2": 293.15}
    Ps = system.supply.Ps
    assert pressure_bounds(system, init, 0.0, locked=True) == pytest.approx((2.5 * Ps,) * 4)
    b1, b2, bv1, _ = pressure_bounds(system, init, 0.0)
    assert b1 == pytest.approx(2.5 * Ps)
    assert b2 == pytest.approx(2.5 * Ps * system.cylinder.A1 / system.cylinder.A2)
    assert bv1 == pytest.approx(5.0 * Ps)
    # 1 J of kinetic energy into the 5 cm^3 dead volume at 14 bar: eps = 0.14, a few percent
    assert pressure_bounds(system, init, 1.0)[0] / b1 == pytest.approx(
        compression_ratio(1.0 / (2 * Ps * 5e-6), 1.4))


def test_a_case_is_reproducible_from_its_description():
    case = draw_case(RandomDraw(random.Random(5)))
    again = eval(describe(case), {"Case": Case})  # noqa: S307 - our own text
    assert again == case


# --- the extreme corners of the documented ranges --------------------------------------

CORNER_BUDGET = 20.0
"""The wall-clock budget of one corner run (``solver.max_seconds``)."""
CORNER_SECONDS = 40.0
"""Wall-clock bound of one corner run: it ends within it with a result or a diagnosis
(its budget, and the time to build its result)."""


@st.composite
def corner_cases(draw: Callable[[st.SearchStrategy], Any], engine: str = "compiled") -> Case:
    """A case at the edges of the ranges: every dimension at one of its extremes."""
    pick = lambda options: draw(st.sampled_from(options))  # noqa: E731
    Ps = pick((1.02 * PA, 7e5, 2e6))  # from barely above ambient to 20 bar
    D = pick((0.010, 0.100))
    L = pick((0.010, 1.0))
    tube = pick(((0.0, 2), (0.01, 2), (0.064, 64), (50.0, 2), (50.0, 64)))
    F_max = max_force(Ps, D)
    ov: dict[str, Any] = {
        "supply.Ps": Ps,
        "cylinder.D": D,
        "cylinder.d": pick((0.0, 0.7 * D)),
        "cylinder.L": L,
        "cylinder.V01": pick((1e-9, 1e-3)),
        "cylinder.V02": pick((1e-9, 1e-3)),
        "load.M_L": pick((0.0, 1000.0)),
        "load.F_L": pick((0.0, 2.0 * F_max)),  # none, or more than the cylinder can move
        "friction.F_stick": pick((0.0, 40.0)),
        "friction.F_slip": 0.0,
        "friction.beta": pick((0.0, 30.0)),
        "chamber.model": pick(MODELS),
        "tube.L_t": tube[0],
        "tube.segments": tube[1],
        "tube.D_t": pick((1e-3, 0.02)),
        "valve.n_h": pick((1, 24)),
        "bridge.D_b": pick((0.0, 0.01)),
    }
    kind = pick(("extend", "retract", "bridge", "closed"))
    valve, bridge = {"extend": (1.0, False), "retract": (-1.0, False), "bridge": (0.0, True),
                     "closed": (0.0, False)}[kind]
    x0 = "retracted" if kind != "retract" else "extended"
    initial = {"x": x0, "P1": pick(("ambient", "supply")), "P2": pick(("ambient", "supply"))}
    return Case(ov, initial, kind, valve, bridge, 0.2, False, engine, CORNER_BUDGET)


@settings(CI, max_examples=10, phases=NO_SHRINK)
@given(case=corner_cases())
def test_the_extreme_corners_end_in_bounded_time_with_a_result_or_a_diagnosis(worker, case):
    outcome = worker.run(case, max_steps=2_000_000, seconds=CORNER_SECONDS + 30.0)
    assert_clean(case, outcome)
    assert outcome.seconds < CORNER_SECONDS, f"{outcome.seconds:.1f} s\n{describe(case)}"
