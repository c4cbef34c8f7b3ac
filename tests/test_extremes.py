"""Extreme but valid uses: each runs, with bounded memory, or is refused up front."""

import numpy as np
import pytest

import pneusim
from pneusim.model import layout
from pneusim.scenario import STROKE_END, Initial, Scenario, Step

PS = 7.0e5


def balance(r):
    d = r.timeseries
    held = d.m1 + d.m2 + d.m_t1 + d.m_t2
    return np.abs((held - held.iloc[0]) - (d.m_sup - d.m_ex)).max() / held.max()


def test_a_locked_piston_held_for_ten_seconds_fills_to_supply():
    task = Scenario("locked", (Step("fill", valve=1.0, duration=10.0),),
                    Initial(x="mid", P1="ambient", P2="supply"), locked=True)
    r = pneusim.simulate(scenario=task, options=pneusim.SolverOptions(dt_out=0.01))
    d = r.timeseries
    assert (d.x == 0.0).all()
    assert d.P1.iloc[-1] == pytest.approx(PS, rel=1e-3)
    assert d.P2.iloc[-1] == pytest.approx(101325.0, rel=1e-3)
    assert balance(r) < 1e-9


def test_a_valve_dithering_at_200_hz():
    steps = tuple(Step(f"d{i}", valve=(1.0 if i % 2 else -1.0), duration=2.5e-3)
                  for i in range(200))
    task = Scenario("dither", steps, Initial(x="mid", P1="ambient", P2="ambient"))
    r = pneusim.simulate(scenario=task)
    d = r.timeseries
    assert np.isfinite(d[["x", "P1", "P2", "x_s"]].to_numpy()).all()
    assert abs(d.x_s).max() <= 2.1e-3
    assert balance(r) < 1e-9


def test_a_bridge_left_open_for_a_whole_cycle():
    end = f"{STROKE_END}"
    task = Scenario("open-bridge", (
        Step("extend", "extend", valve=1.0, bridge=True, until=f"x >= extended - {end}",
             timeout=2.0),
        Step("dwell", "dwell", duration=0.5),
        Step("retract", "retract", valve=-1.0, until=f"x <= retracted + {end}", timeout=2.0),
        Step("dwell2", "dwell", duration=0.5),
    ))
    r = pneusim.simulate(scenario=task)
    assert balance(r) < 1e-9
    # The bridge (about 200 l/min) leaks the supplied chamber into the exhausting one all
    # cycle long, so both strokes are slower than with the bridge closed, and every stroke
    # costs more air.
    plain = pneusim.simulate().summary
    s = r.summary
    assert s["extension_time_s"] > plain["extension_time_s"]
    assert s["retraction_time_s"] > plain["retraction_time_s"]
    assert s["supply_air_kg"] > plain["supply_air_kg"]


@pytest.mark.slow
def test_an_hour_of_cycles_runs_with_bounded_memory():
    cycle = pneusim.reference_task(False).steps
    task = Scenario("hour", cycle * 2740)  # 2,740 cycles of 1.32 s: just over an hour
    # About 4 million steps: more than the default solver.max_steps allows.
    opt = pneusim.SolverOptions(dt_out=1.0, max_steps=10_000_000)
    r = pneusim.simulate(scenario=task, options=opt)
    assert r.timeseries.t.iloc[-1] > 3600.0
    assert len(r.timeseries) < 3700 + 2 * len(task.steps)  # rows on the 1 s grid + steps
    assert not r.summary["timed_out_steps"]
    # each cycle takes the same air once the thermal start-up has passed
    per_cycle = np.diff([s.y_end[8] + s.y_end[10] for s in r.steps[3::4]])
    assert np.ptp(per_cycle[10:]) < 1e-3 * per_cycle[10:].mean()


CATALOGUE = {"cylinder.D": 0.063, "cylinder.d": 0.02, "cylinder.L": 0.05,
             "valve.n_h": 24, "chamber.model": "isothermal", "tube.L_t": 0.0}


@pytest.mark.parametrize(("engine", "V0"), [("compiled", 1e-9), ("compiled", 1e-8),
                                             ("compiled", 1e-6), ("scipy", 1e-8),
                                             ("scipy", 1e-6)])
def test_a_near_zero_dead_volume_runs_in_seconds_and_matches_the_closed_form(engine, V0):
    # A 63/20 x 50 mm cylinder behind a large valve, dead volumes down to 1e-9 m^3: the
    # venting chamber holds 1e-9 kg, its pressure moves 8e13 Pa per kg. Once ground for
    # minutes (Newton failing step after step: the Jacobian's difference on the chamber's
    # air straddled the orifice's linear region; then, with 1e-9 m^3, Newton converging on
    # stages of negative pressure, held only to the whole cylinder's air); now two cycles
    # take well under a second. The compiled engine holds each chamber's pressure to a
    # bound of its own (layout.tolerance_weights) and meets the closed form to 1e-8 at
    # rtol 1e-6; scipy's atol is the whole cylinder's air, so it runs at 1e-7.
    import time

    rtol, rel = (1e-6, 1e-8) if engine == "compiled" else (1e-7, 1e-5)
    system = pneusim.System().with_overrides({**CATALOGUE, "cylinder.V01": V0,
                                              "cylinder.V02": V0})
    cycle = pneusim.reference_task(False, dwell=3.0).steps
    t0 = time.perf_counter()
    r = pneusim.simulate(system, Scenario("two", cycle + cycle),
                         pneusim.SolverOptions(engine=engine, dt_out=0.01, rtol=rtol))
    assert time.perf_counter() - t0 < 60.0
    assert r.summary["completed"]
    assert r.n_steps < 10_000
    # Isothermal, dwells long enough to equalise: each cycle fills chamber 1 from ambient
    # to supply at full extension, then chamber 2 likewise at full retraction.
    c, Pa, RT = system.cylinder, system.ambient.Pa, system.gas.R * system.chamber.T_w
    closed = (PS * (c.V01 + c.A1 * c.L) - Pa * c.V01 + PS * (c.V02 + c.A2 * c.L)
              - Pa * c.V02) / RT
    second = layout.supply_air(r.steps[7].y_end) - layout.supply_air(r.steps[3].y_end)
    assert second == pytest.approx(closed, rel=rel)
    assert balance(r) < 1e-9


NEAR_ZERO = {"cylinder.V01": 1e-8, "cylinder.V02": 1e-8}
"""Dead volumes of 10 mm^3, a thousandth of the reference ones."""


@pytest.mark.parametrize("engine,rtol", [
    ("compiled", 1e-8),
    # scipy's Radau takes 15-20 s for this task: the independent check is in the slow part
    pytest.param("scipy", 1e-6, marks=pytest.mark.slow)])
def test_the_default_engine_runs_the_reference_task_with_near_zero_dead_volumes(engine, rtol):
    # Once failed at 0.142 s ("a chamber pressure fell to zero or below") where scipy ran.
    # The default run agrees with scipy's and with a run at rtol 1e-8 within 3e-6.
    system = pneusim.System().with_overrides(NEAR_ZERO)
    fast = pneusim.simulate(system).summary
    ref = pneusim.simulate(system, options=pneusim.SolverOptions(engine=engine,
                                                                 rtol=rtol)).summary
    assert fast["completed"] and ref["completed"]
    for key in ("extension_time_s", "retraction_time_s", "supply_air_kg"):
        assert fast[key] == pytest.approx(ref[key], rel=2e-5), key


@pytest.mark.parametrize("scheme", ["trbdf2", "esdirk3", "esdirk4", "bdf"])
def test_a_tiny_dead_volume_behind_a_short_tube_keeps_its_air_balance(scheme):
    # A 1e-9 m^3 dead volume behind a 1 cm tube, polytropic: held only to the whole
    # cylinder's air, esdirk3 ended this cycle with a tube holding -0.17 % of the cylinder's
    # air at rtol 1e-6 (and its supply air 7e-5 off the rtol 1e-8 run). With each chamber's
    # own bound it was 1.4e-5 off; since the tubes' history is held to the tolerance too
    # (10 % more steps, some 3,800 of them retried shorter where the 17 us delay line
    # rings), 2.6e-5 off a run at rtol 1e-10 (TR-BDF2 2e-7; the two agree within 1e-9 at
    # rtol 1e-10).
    system = pneusim.System().with_overrides({"cylinder.V01": 1e-9, "cylinder.V02": 1e-9,
                                              "tube.L_t": 0.01,
                                              "chamber.model": "polytropic"})
    c = system.cylinder
    m_ref = PS * (c.V01 + c.V02 + c.A1 * c.L) / (system.gas.R * system.chamber.T_w)
    runs = [pneusim.simulate(system, options=pneusim.SolverOptions(rtol=rtol, scheme=scheme))
            for rtol in (1e-6, 1e-8)]
    for r in runs:
        d = r.timeseries
        assert min(d.m_t1.min(), d.m_t2.min()) > 0.5e-4 * m_ref
    assert runs[0].summary["supply_air_kg"] == pytest.approx(
        runs[1].summary["supply_air_kg"], rel=3.5e-5)
