"""Leakage across the piston seal and past the valve's lands: the law, the balance, the rating.

Hand values: rho0 = 1e5 / (287 * 293.15) = 1.1885794 kg/m^3; a leak of 10 l/min of free air
(1.6666667e-4 m^3/s, 1.9809657e-4 kg/s) from 7 bar abs to 101325 Pa has
k = 1.9809657e-4 / (7e5^2 - 101325^2) = 4.1293488e-16 kg/(s Pa^2).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import pneusim
from pneusim.errors import ParameterError
from pneusim.model.orifice import leak_coefficient, leak_flow
from pneusim.scenario import Initial, Scenario, Step

PA, PS = 101325.0, 7.0e5
RHO0 = 1e5 / (287.0 * 293.15)
ENGINES = ("scipy", "compiled")


def test_the_leak_law_by_hand() -> None:
    k = leak_coefficient(10e-3 / 60, PS, PA, 287.0)
    # by hand: rho0 = 1e5 / (287 * 293.15) = 1.188579 kg/m^3, rho0 q = 1.980966e-4 kg/s,
    # PS^2 - PA^2 = 4.797332e11 Pa^2: k = 4.129307e-16 kg/(s Pa^2)
    assert k == pytest.approx(4.129307e-16, rel=1e-6, abs=0.0)
    assert leak_flow(k, PS, PA) == pytest.approx(RHO0 * 10e-3 / 60, rel=1e-12)
    assert leak_flow(k, 3e5, 5e5) == pytest.approx(-k * (5e5**2 - 3e5**2), rel=1e-15)
    assert leak_flow(0.0, PS, PA) == 0.0


def _run(system: pneusim.System, initial: Initial, duration: float, engine: str,
         valve: float = 0.0) -> pneusim.Result:
    task = Scenario("leak", (Step("hold", valve=valve, duration=duration),), initial,
                    locked=True)
    return pneusim.simulate(system, task, pneusim.SolverOptions(engine=engine))


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("tube", [0.0, 1.0])
def test_a_centred_valve_leaks_its_rated_flow(engine: str, tube: float) -> None:
    # Ports closed, chambers at the pressure the leaks hold them at in steady state,
    # p^2 = (Ps^2 + Pa^2) / 2: each port's two lands in series pass k (Ps^2 - Pa^2) / 2, the
    # two ports together the rated 10 l/min of free air from the supply to the exhaust.
    system = pneusim.System().with_overrides({"valve.q_leak": "10 l/min", "tube.L_t": tube})
    p = math.sqrt((PS**2 + PA**2) / 2)
    r = _run(system, Initial(x=0.0, P1=p, P2=p), 1.0, engine)
    d = r.timeseries
    rated = RHO0 * 10e-3 / 60  # kg/s
    assert d.m_sup.iloc[-1] == pytest.approx(rated * 1.0, rel=1e-3)
    assert d.m_ex.iloc[-1] == pytest.approx(rated * 1.0, rel=1e-3)
    # every bit of it leakage, counted as such
    assert d.m_lks.iloc[-1] == pytest.approx(d.m_sup.iloc[-1], rel=1e-12)
    assert d.m_lke.iloc[-1] == pytest.approx(d.m_ex.iloc[-1], rel=1e-12)
    assert np.abs(d.P1 - p).max() < 1e-3 * p


@pytest.mark.parametrize("engine", ENGINES)
def test_the_piston_seal_equalises_two_chambers_as_the_closed_form_says(engine: str) -> None:
    # Isothermal chambers of equal volume V, piston locked, valve closed and tight: with
    # q = k (P1^2 - P2^2) the sum S = P1 + P2 stays and the difference D = P1 - P2 decays as
    # dD/dt = -2 (R T / V) k S D, so D(t) = D(0) exp(-2 R T k S t / V).
    ref = pneusim.System()
    A1, A2 = ref.cylinder.A1, ref.cylinder.A2
    x = 0.1 * (A2 - A1) / (A1 + A2)  # V1 = V2 (the dead volumes are equal)
    V = A1 * (0.1 + x) + ref.cylinder.V01
    system = ref.with_overrides({"cylinder.q_leak": "5 l/min", "tube.L_t": 0.0,
                                 "chamber.model": "isothermal"})
    r = _run(system, Initial(x=x, P1=6e5, P2=PA), 2.0, engine)
    d = r.timeseries
    k = leak_coefficient(5e-3 / 60, 7e5, PA, 287.0)
    rate = 2.0 * 287.0 * 293.15 * k * (6e5 + PA) / V
    for t in (0.5, 1.0, 2.0):
        row = d.iloc[int(np.argmin(np.abs(d.t - t)))]
        assert row.P1 - row.P2 == pytest.approx((6e5 - PA) * math.exp(-rate * row.t),
                                                rel=1e-4), t
    mass = d.m1 + d.m2
    assert np.abs(mass - mass.iloc[0]).max() < 1e-6 * mass.iloc[0]
    assert d.m_sup.abs().max() == 0.0 and d.m_ex.abs().max() == 0.0
    # the air moved is counted
    assert d.m_lkp.iloc[-1] == pytest.approx(d.m2.iloc[-1] - d.m2.iloc[0], rel=1e-6)
    assert r.summary["leak_piston_kg"] == pytest.approx(d.m_lkp.iloc[-1], rel=1e-12)


@pytest.mark.parametrize("engine", [pytest.param("scipy", marks=pytest.mark.slow),
                                    "compiled"])  # scipy: two runs with tubes, 17 s
def test_leakage_keeps_the_air_balance_of_the_reference_cycle(engine: str) -> None:
    system = pneusim.System().with_overrides({"valve.q_leak": "10 l/min",
                                              "cylinder.q_leak": "2 l/min"})
    r = pneusim.simulate(system, pneusim.reference_task(True),
                         pneusim.SolverOptions(engine=engine))
    d = r.timeseries
    held = d.m1 + d.m2 + d.m_t1 + d.m_t2
    balance = (held - held.iloc[0]) - (d.m_sup - d.m_ex)
    assert np.abs(balance).max() < 1e-6 * held.max()
    tight = pneusim.simulate(pneusim.System(), pneusim.reference_task(True),
                             pneusim.SolverOptions(engine=engine)).summary
    s = r.summary
    # leaks cost supply air, at least what leaked from the supply itself
    assert s["supply_air_kg"] - tight["supply_air_kg"] > s["leak_valve_supply_kg"] > 0.0
    assert s["leak_valve_exhaust_kg"] > 0.0 and s["leak_piston_kg"] > 0.0
    assert tight["leak_valve_supply_kg"] == tight["leak_piston_kg"] == 0.0


def test_a_leak_rating_must_lie_above_ambient() -> None:
    with pytest.raises(ParameterError,
                       match=r"valve.p_leak = 100000 Pa: must exceed ambient.Pa = 101325 Pa"):
        pneusim.System().with_overrides({"valve.p_leak": 1e5})
    with pytest.raises(ParameterError, match="cylinder.q_leak"):
        pneusim.System().with_overrides({"cylinder.q_leak": -1.0})
    s = pneusim.System().with_overrides({"cylinder.q_leak": "30 l/h", "cylinder.p_leak": "6 barg"})
    assert s.cylinder.q_leak == pytest.approx(30e-3 / 3600, rel=1e-12)
    assert s.cylinder.p_leak == pytest.approx(6e5 + PA, rel=1e-12)
