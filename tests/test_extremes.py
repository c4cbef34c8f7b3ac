"""Extreme but valid uses: each runs, with bounded memory, or is refused up front."""

import numpy as np
import pytest

import pneusim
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
