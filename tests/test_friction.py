"""Stick-slip friction of Fig. 3 (Karnopp, and the Stribeck curve): forces, accelerations, events,
mode changes.

Reference piston values (REFERENCE_SYSTEM.md): F_stick = 40 N, F_slip = 25 N,
dV = 1 mm/s, moving mass M_L + M_p = 2.3 kg; stops at x = -0.1 m and +0.1 m.
"""

import math

import pytest

from pneusim.model.friction import (
    BAND,
    HELD,
    INACTIVE,
    LOCKED,
    N_EVENTS,
    SLIP,
    acceleration,
    event_values,
    friction_force,
    karnopp_force,
    restart_mode,
    settle,
    transition,
)

F_STICK = 40.0
F_SLIP = 25.0
DV = 1.0e-3
M = 2.3
X_LO, X_HI = -0.1, 0.1


def test_friction_force_per_mode():
    # SLIP: F_slip sign(v), independent of F_net
    assert friction_force(SLIP, 1.0, 0.2, 100.0, F_STICK, F_SLIP) == 25.0
    assert friction_force(SLIP, 1.0, -0.2, 100.0, F_STICK, F_SLIP) == -25.0
    # BAND: F_stick in the breakaway direction s
    assert friction_force(BAND, 1.0, 0.5e-3, 55.0, F_STICK, F_SLIP) == 40.0
    assert friction_force(BAND, -1.0, -0.5e-3, -55.0, F_STICK, F_SLIP) == -40.0
    # HELD and LOCKED: friction balances F_net up to F_stick; a stop or the lock takes the
    # rest (-300 N against a stop: 40 N friction, 260 N from the stop)
    assert friction_force(HELD, 1.0, 0.0, 33.0, F_STICK, F_SLIP) == 33.0
    assert friction_force(HELD, 1.0, 0.0, 300.0, F_STICK, F_SLIP) == 40.0
    assert friction_force(LOCKED, 1.0, 0.0, -300.0, F_STICK, F_SLIP) == -40.0


def test_acceleration_per_mode():
    # HELD / LOCKED: 0 whatever the force
    assert acceleration(HELD, 1.0, 0.0, 35.0, F_STICK, F_SLIP, M) == 0.0
    assert acceleration(LOCKED, 1.0, 0.0, 500.0, F_STICK, F_SLIP, M) == 0.0
    # BAND, s = +1, F_net = 52 N: (52 - 40) / 2.3 = 5.2173913 m/s^2
    assert acceleration(BAND, 1.0, 0.3e-3, 52.0, F_STICK, F_SLIP, M) == pytest.approx(
        12.0 / 2.3, rel=1e-12
    )
    # SLIP forwards, F_net = 100 N: (100 - 25) / 2.3 = 32.608696 m/s^2
    assert acceleration(SLIP, 1.0, 0.05, 100.0, F_STICK, F_SLIP, M) == pytest.approx(
        75.0 / 2.3, rel=1e-12
    )
    # SLIP backwards with a forward force of 10 N: (10 + 25) / 2.3 = 15.217391 m/s^2
    assert acceleration(SLIP, -1.0, -0.05, 10.0, F_STICK, F_SLIP, M) == pytest.approx(
        35.0 / 2.3, rel=1e-12
    )
    # SLIP forwards with no force: decelerates at F_slip / M = 10.869565 m/s^2
    assert acceleration(SLIP, 1.0, 0.05, 0.0, F_STICK, F_SLIP, M) == pytest.approx(
        -25.0 / 2.3, rel=1e-12
    )


def test_karnopp_force_inside_and_outside_band():
    # inside |v| < dV: F_net saturated at +-F_stick
    assert karnopp_force(0.0, 30.0, F_STICK, F_SLIP, DV) == 30.0
    assert karnopp_force(0.5e-3, -39.0, F_STICK, F_SLIP, DV) == -39.0
    assert karnopp_force(0.0, 70.0, F_STICK, F_SLIP, DV) == 40.0
    assert karnopp_force(-0.9e-3, -70.0, F_STICK, F_SLIP, DV) == -40.0
    # outside (|v| >= dV): F_slip sign(v), regardless of F_net
    assert karnopp_force(DV, 70.0, F_STICK, F_SLIP, DV) == 25.0
    assert karnopp_force(0.3, -70.0, F_STICK, F_SLIP, DV) == 25.0
    assert karnopp_force(-0.3, 70.0, F_STICK, F_SLIP, DV) == -25.0


def test_mode_forces_agree_with_karnopp_function():
    # sliding: the SLIP force is Karnopp's outside the band
    for v in (DV, 0.01, -0.01, -0.5):
        assert friction_force(SLIP, 1.0, v, 12.0, F_STICK, F_SLIP) == karnopp_force(
            v, 12.0, F_STICK, F_SLIP, DV
        )
    # held with |F_net| <= F_stick: Karnopp at v = 0
    for F in (-40.0, -10.0, 0.0, 39.9):
        assert friction_force(HELD, 1.0, 0.0, F, F_STICK, F_SLIP) == karnopp_force(
            0.0, F, F_STICK, F_SLIP, DV
        )
    # breaking away (s F_net > F_stick): the saturated Karnopp force
    assert friction_force(BAND, 1.0, 0.2e-3, 60.0, F_STICK, F_SLIP) == karnopp_force(
        0.2e-3, 60.0, F_STICK, F_SLIP, DV
    )


def test_event_values_held():
    # free on both sides, F_net = 50 N: forward breakaway g0 = 50 - 40 = 10 (crossed),
    # backward g1 = -50 - 40 = -90
    g = event_values(HELD, 1.0, 0.0, 0.0, 50.0, X_LO, X_HI, F_STICK, DV)
    assert len(g) == N_EVENTS
    assert g == [10.0, -90.0, INACTIVE, INACTIVE, INACTIVE]
    # F_net = -45 N: g0 = -85, g1 = 45 - 40 = 5
    g = event_values(HELD, 1.0, 0.0, 0.0, -45.0, X_LO, X_HI, F_STICK, DV)
    assert g[:2] == [-85.0, 5.0]
    # resting at the upper stop: it cannot break away forwards (into the stop)
    g = event_values(HELD, 1.0, X_HI, 0.0, 500.0, X_LO, X_HI, F_STICK, DV)
    assert g[0] == INACTIVE and g[1] == pytest.approx(-540.0)
    # resting at the lower stop: no backward breakaway
    g = event_values(HELD, 1.0, X_LO, 0.0, -500.0, X_LO, X_HI, F_STICK, DV)
    assert g[1] == INACTIVE and g[0] == pytest.approx(-540.0)


def test_event_values_band():
    # s = +1, v = 0.4 mm/s, F_net = 45 N, x = 0.02 m
    g = event_values(BAND, 1.0, 0.02, 0.4e-3, 45.0, X_LO, X_HI, F_STICK, DV)
    assert g[0] == pytest.approx(0.4e-3 - 1e-3)  # reach +dV
    assert g[1] == pytest.approx(-0.4e-3 - 1e-3)  # reach -dV
    assert g[2] == pytest.approx(40.0 - 45.0)  # sticks when s F_net falls to F_stick
    assert g[3] == pytest.approx(0.02 - 0.1)  # upper stop
    assert g[4] == pytest.approx(-0.1 - 0.02)  # lower stop
    # s = -1 with F_net = -38 N: s F_net = 38 < 40, the stick event has crossed (+2)
    g = event_values(BAND, -1.0, 0.0, -0.2e-3, -38.0, X_LO, X_HI, F_STICK, DV)
    assert g[2] == pytest.approx(2.0)


def test_event_values_slip_and_locked():
    # SLIP: only |v| falling to dV and the stops
    g = event_values(SLIP, 1.0, 0.05, 0.02, 100.0, X_LO, X_HI, F_STICK, DV)
    assert g[0] == pytest.approx(1e-3 - 0.02)
    assert g[1] == INACTIVE and g[2] == INACTIVE
    assert g[3] == pytest.approx(0.05 - 0.1) and g[4] == pytest.approx(-0.1 - 0.05)
    g = event_values(SLIP, -1.0, 0.05, -0.02, 100.0, X_LO, X_HI, F_STICK, DV)
    assert g[0] == pytest.approx(1e-3 - 0.02)
    # at the band edge the event is at zero
    g = event_values(SLIP, 1.0, 0.0, DV, 0.0, X_LO, X_HI, F_STICK, DV)
    assert g[0] == 0.0
    # LOCKED: nothing can happen
    assert event_values(LOCKED, 1.0, 0.0, 0.0, 1e4, X_LO, X_HI, F_STICK, DV) == [INACTIVE] * 5


def test_event_values_reuses_output_list():
    out = [123.0] * N_EVENTS
    g = event_values(SLIP, 1.0, 0.0, 0.5, 0.0, X_LO, X_HI, F_STICK, DV, out)
    assert g is out
    assert out[1] == INACTIVE and out[2] == INACTIVE and out[0] == pytest.approx(1e-3 - 0.5)


def test_transition_from_held_breaks_away():
    assert transition(HELD, 1.0, 0, 0.0, 50.0, F_STICK) == (BAND, 1.0, False)
    assert transition(HELD, 1.0, 1, 0.0, -50.0, F_STICK) == (BAND, -1.0, False)


def test_transition_from_band():
    # reaching +-dV: slides, keeps its direction
    assert transition(BAND, 1.0, 0, DV, 50.0, F_STICK) == (SLIP, 1.0, False)
    assert transition(BAND, -1.0, 1, -DV, -50.0, F_STICK) == (SLIP, -1.0, False)
    # force fell back to F_stick: sticks, velocity set to 0
    mode, _, stop = transition(BAND, 1.0, 2, 0.3e-3, 40.0, F_STICK)
    assert (mode, stop) == (HELD, True)
    # reaching a stop: held there, velocity set to 0
    mode, _, stop = transition(BAND, 1.0, 3, 0.3e-3, 50.0, F_STICK)
    assert (mode, stop) == (HELD, True)


def test_transition_from_slip():
    # |v| fell to dV with |F_net| <= F_stick: sticks (v -> 0)
    mode, _, stop = transition(SLIP, 1.0, 0, DV, 30.0, F_STICK)
    assert (mode, stop) == (HELD, True)
    mode, _, stop = transition(SLIP, 1.0, 0, DV, -40.0, F_STICK)  # |F_net| = F_stick: sticks
    assert (mode, stop) == (HELD, True)
    # |F_net| > F_stick: re-enters the band in F_net's direction, velocity kept
    assert transition(SLIP, 1.0, 0, DV, 45.0, F_STICK) == (BAND, 1.0, False)
    assert transition(SLIP, 1.0, 0, DV, -45.0, F_STICK) == (BAND, -1.0, False)
    # a stop while sliding: held, v -> 0
    for ev in (3, 4):
        mode, _, stop = transition(SLIP, 1.0, ev, 0.5, 100.0, F_STICK)
        assert (mode, stop) == (HELD, True)


def test_transition_locked_is_final():
    assert transition(LOCKED, 1.0, 0, 0.0, 1e4, F_STICK) == (LOCKED, 1.0, False)


def test_settle():
    # held, free, |F_net| > F_stick: breaks away at once in F_net's direction
    assert settle(HELD, 1.0, 0.0, 41.0, X_LO, X_HI, F_STICK) == (BAND, 1.0)
    assert settle(HELD, 1.0, 0.0, -41.0, X_LO, X_HI, F_STICK) == (BAND, -1.0)
    # |F_net| <= F_stick: stays held
    assert settle(HELD, 1.0, 0.0, 40.0, X_LO, X_HI, F_STICK) == (HELD, 1.0)
    assert settle(HELD, -1.0, 0.0, -12.0, X_LO, X_HI, F_STICK) == (HELD, -1.0)
    # pushed into the stop it rests on: stays held; pulled away from it: breaks away
    assert settle(HELD, 1.0, X_HI, 500.0, X_LO, X_HI, F_STICK) == (HELD, 1.0)
    assert settle(HELD, 1.0, X_LO, -500.0, X_LO, X_HI, F_STICK) == (HELD, 1.0)
    assert settle(HELD, 1.0, X_HI, -500.0, X_LO, X_HI, F_STICK) == (BAND, -1.0)
    assert settle(HELD, 1.0, X_LO, 500.0, X_LO, X_HI, F_STICK) == (BAND, 1.0)
    # other modes are left alone
    assert settle(SLIP, 1.0, 0.0, 500.0, X_LO, X_HI, F_STICK) == (SLIP, 1.0)
    assert settle(LOCKED, 1.0, 0.0, 500.0, X_LO, X_HI, F_STICK) == (LOCKED, 1.0)


def test_initial_mode_makes_a_starting_state_consistent():
    from pneusim.model.friction import initial_mode

    # on the upper stop moving into it: held there, velocity zeroed
    assert initial_mode(X_HI, 0.3, 0.0, X_LO, X_HI, F_STICK, DV) == (HELD, 1.0, X_HI, 0.0)
    # on the lower stop moving into it
    assert initial_mode(X_LO, -0.3, 0.0, X_LO, X_HI, F_STICK, DV)[0::2] == (HELD, X_LO)
    # on the lower stop moving away: free, sliding
    assert initial_mode(X_LO, 0.3, 0.0, X_LO, X_HI, F_STICK, DV)[:2] == (SLIP, 1.0)
    # inside the band with |F_net| <= F_stick: sticks (v := 0)
    assert initial_mode(0.0, 0.5e-3, 30.0, X_LO, X_HI, F_STICK, DV) == (HELD, 1.0, 0.0, 0.0)
    # inside the band with |F_net| > F_stick: breaking away in F_net's direction
    assert initial_mode(0.0, 0.5e-3, -60.0, X_LO, X_HI, F_STICK, DV)[:2] == (BAND, -1.0)
    # beyond the band: sliding in the direction of v
    assert initial_mode(0.0, -0.2, 100.0, X_LO, X_HI, F_STICK, DV)[:2] == (SLIP, -1.0)


# --- Stribeck curve and pressure-dependent seal friction ---------------------------------

def test_friction_levels_by_hand() -> None:
    from pneusim.model.friction import KARNOPP, STRIBECK, levels

    PA = 101325.0
    # Karnopp: the seed's constant levels
    assert levels(KARNOPP, 0.3, 6e5, 2e5, PA, 40.0, 25.0, 0.01, 0.0) == (40.0, 25.0)
    # Stribeck: from F_stick at rest to F_slip fast; at v_st, 25 + 15 / e = 30.518192
    assert levels(STRIBECK, 0.0, PA, PA, PA, 40.0, 25.0, 0.01, 0.0) == (40.0, 40.0)
    assert levels(STRIBECK, -0.01, PA, PA, PA, 40.0, 25.0, 0.01, 0.0)[1] == pytest.approx(
        30.518192, rel=1e-7)
    assert levels(STRIBECK, 1.0, PA, PA, PA, 40.0, 25.0, 0.01, 0.0)[1] == pytest.approx(
        25.0, rel=1e-12)
    # seal friction: 2e-5 N/Pa over chamber 1's 6 bar abs (chamber 2 below ambient adds
    # nothing): 2e-5 * (6e5 - 101325) = 9.9735 N on both levels
    F_s, F_c = levels(KARNOPP, 0.3, 6e5, 0.9e5, PA, 40.0, 25.0, 0.01, 2e-5)
    assert (F_s, F_c) == (pytest.approx(49.9735, rel=1e-12), pytest.approx(34.9735, rel=1e-12))


@pytest.mark.parametrize("law", ["karnopp", "stribeck"])
def test_the_sliding_piston_decelerates_by_its_friction_law(law: str) -> None:
    # Both chambers at ambient: no pressure force; sliding at 20 mm/s the piston decelerates
    # by (F_c(v) + beta v) / M.
    import numpy as np

    import pneusim
    from pneusim.model import assembly, layout
    from pneusim.model.constants import build_constants
    from pneusim.model.friction import SLIP

    system = pneusim.System().with_overrides({"friction.model": law, "tube.L_t": 0.0})
    k = build_constants(system)
    y = np.zeros(layout.NY)
    y[layout.I_V] = 0.02
    assembly.initial_state(y, k, 101325.0, 293.15, 101325.0, 293.15)
    d = np.zeros(layout.ND)
    d[layout.D_PMODE], d[layout.D_PS] = SLIP, 1.0
    dy, out = np.empty(layout.NY), np.empty(layout.NO)
    assembly.evaluate(0.0, y, k, d, np.zeros(1), np.zeros(1), 0, dy, out)
    F_c = 25.0 + (15.0 * math.exp(-4.0) if law == "stribeck" else 0.0)  # (0.02 / 0.01)^2
    assert dy[layout.I_V] == pytest.approx(-(F_c + 30.0 * 0.02) / 2.3, rel=1e-9)
    assert out[layout.O_FF] == pytest.approx(F_c, rel=1e-12)


@pytest.mark.parametrize("law, c_p", [("stribeck", 0.0), ("karnopp", 2e-6)])
@pytest.mark.parametrize("force, moves", [(35.0, False), (45.0, True)])
def test_a_piston_of_either_law_sticks_below_its_static_friction(law, c_p, force,
                                                                 moves) -> None:
    import numpy as np

    import pneusim
    from pneusim.scenario import Initial, Scenario, Step

    A1 = math.pi * 0.032**2 / 4
    P1 = 101325.0 + force / A1
    # the seal friction adds c_p (P1 - Pa) to the static level: less than 1 N here
    system = pneusim.System().with_overrides({"friction.model": law, "friction.c_p": c_p,
                                              "tube.L_t": 0.0})
    extra = c_p * (P1 - 101325.0)
    assert extra < 1.0
    task = Scenario("hold", (Step("hold", valve=0.0, duration=0.1),),
                    Initial(x=0.0, P1=P1, P2=101325.0))
    for engine in ("scipy", "compiled"):
        d = pneusim.simulate(system, task, pneusim.SolverOptions(engine=engine)).timeseries
        if moves:
            assert d.x.iloc[-1] > 1e-4
        else:
            assert np.abs(d.x).max() == 0.0 and np.abs(d.v).max() == 0.0


def test_seal_friction_slows_the_strokes() -> None:
    import pneusim

    task = pneusim.reference_task(False)
    plain = pneusim.simulate(pneusim.System(), task).summary
    sealed = pneusim.simulate(pneusim.System().with_overrides({"friction.c_p": 2e-5}),
                              task).summary
    assert sealed["extension_time_s"] > plain["extension_time_s"] * 1.02
    assert sealed["retraction_time_s"] > plain["retraction_time_s"] * 1.02


@pytest.mark.parametrize("engine", ["compiled", "scipy"])
def test_a_spool_centred_by_its_springs_comes_to_rest_in_a_few_switches(engine) -> None:
    # After a stroke the valve is centred (u = 0): the springs pull the spool back, and it
    # creeps in the band towards the point where their force falls to its friction F_fs,
    # where it sticks for good. Judged with its viscous damping, it stuck, broke away at
    # once (the damping gone with the speed) and stuck again: 168 switches at rtol 1e-6,
    # 340-470 at 1e-9, each a restart. Judged at rest, as a held body is, it sticks once.
    import pneusim
    from pneusim.scenario import Scenario, Step

    system = pneusim.System().with_overrides({"tube.L_t": 0.0})
    task = pneusim.reference_task(False)
    hold = Scenario("extend-centre", [task.steps[0], Step("hold", "dwell", valve=0.0,
                                                           duration=0.5)], task.initial)
    opt = (pneusim.SolverOptions(rtol=1e-6) if engine == "compiled" else
           pneusim.SolverOptions(engine="scipy", rtol=1e-6, max_step=1e-3))
    res = pneusim.simulate(system, hold, opt)
    assert res.n_events <= 15, res.n_events
    end = res.timeseries.iloc[-1]
    v = system.valve
    assert end["v_s"] == 0.0
    # held where the springs' pull has fallen to the friction, 2 k_s |x_s| = F_fs
    assert 2.0 * v.k_s * abs(end["x_s"]) == pytest.approx(v.F_fs, rel=1e-6)


def test_a_restart_judges_sticking_at_rest_and_sliding_by_the_bands_acceleration() -> None:
    damped = F_STICK - 2.0  # the force at the body's speed, its viscous damping included
    rest = F_STICK + 2.0  # the same at rest
    # in the band, breaking away forwards: the force at rest still exceeds F_stick
    assert restart_mode(BAND, 1.0, 0.5 * DV, damped, rest, F_STICK, F_SLIP, DV) == (
        BAND, 1.0, 0.5 * DV)
    # ... and no longer does: it sticks, as event 2 would
    assert restart_mode(BAND, 1.0, 0.5 * DV, rest - 5.0, F_STICK - 1.0, F_STICK, F_SLIP,
                        DV) == (HELD, 1.0, 0.0)
    # at the band's edge it slides only if it still accelerates there
    assert restart_mode(BAND, 1.0, DV, rest, rest, F_STICK, F_SLIP, DV) == (SLIP, 1.0, DV)
    assert restart_mode(BAND, 1.0, DV, damped, rest, F_STICK, F_SLIP, DV) == (BAND, 1.0, DV)
    # slowing back into the band, sliding: held where the force at rest is below F_stick,
    # else breaking away in its direction
    assert restart_mode(SLIP, 1.0, 0.5 * DV, 30.0, 39.0, F_STICK, F_SLIP, DV) == (
        HELD, 1.0, 0.0)
    assert restart_mode(SLIP, 1.0, 0.5 * DV, 30.0, -41.0, F_STICK, F_SLIP, DV) == (
        BAND, -1.0, 0.5 * DV)
