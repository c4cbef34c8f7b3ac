"""Physics of the assembled model: laws that must hold, against closed forms."""

import math

import numpy as np
import pytest

import pneusim
from pneusim.model import assembly as S
from pneusim.model import layout as lay
from pneusim.model.constants import build_constants
from pneusim.model.orifice import flow_constants, mass_flow
from pneusim.scenario import Initial, Scenario, Step

REF = pneusim.System()
PA = REF.ambient.Pa
PS = REF.supply.Ps
R = REF.gas.R
KAPPA = REF.gas.kappa
T0 = 293.15


ENGINES = ["scipy", "compiled"]


@pytest.fixture(params=ENGINES)
def engine(request):
    """Every physics check holds on both engines: scipy's Radau and the compiled one."""
    return request.param


def opts(engine, **kw):
    return pneusim.SolverOptions(engine=engine, **kw)


def run(system, steps, initial=None, locked=False, engine="scipy", **opt):
    scen = Scenario("test", tuple(steps), initial or Initial(), locked=locked)
    return pneusim.simulate(system, scen, opts(engine, **opt))


@pytest.fixture(scope="module", params=[
    ("thermal", "scipy"),
    # scipy's Radau takes 10-15 s for this cycle with its tubes; one model is enough for the
    # default run, the other is in the slow part.
    pytest.param(("isothermal", "scipy"), marks=pytest.mark.slow),
    ("thermal", "compiled"), ("isothermal", "compiled")], ids=lambda p: "-".join(p))
def bridging_run(request, reference_run):
    model, engine = request.param
    if model == REF.chamber.model:
        return reference_run(engine, True)
    system = REF.with_overrides({"chamber.model": model})
    return pneusim.simulate(system, pneusim.reference_task(True), opts(engine))


# --- mass conservation ----------------------------------------------------------------

def test_each_chamber_holds_its_initial_mass_plus_its_integrated_flows(bridging_run):
    d, y = bridging_run.timeseries, bridging_run.y_end
    m1_0, m2_0 = d.m1.iloc[0], d.m2.iloc[0]
    scale = d.m1.max()
    # m1 = m1(0) + delivered by tube 1 - moved across the bridge to chamber 2
    assert d.m1.iloc[-1] == pytest.approx(m1_0 + y[lay.I_MIN1] - y[lay.I_MBR], abs=1e-6 * scale)
    assert d.m2.iloc[-1] == pytest.approx(m2_0 + y[lay.I_MIN2] + y[lay.I_MBR], abs=1e-6 * scale)


def test_supply_minus_exhaust_equals_change_of_air_held(bridging_run):
    d = bridging_run.timeseries
    held = d.m1 + d.m2 + d.m_t1 + d.m_t2
    balance = (held - held.iloc[0]) - (d.m_sup - d.m_ex)
    # The chamber masses come from the integrated P and T (thermal) or P (isothermal), the
    # flows from their own integrals: they agree to the integrator's tolerance, rtol = 1e-6.
    assert np.abs(balance).max() < 1e-6 * held.max()
    # The bridge moved air in the bridging phase, so the check is not vacuous.
    assert abs(d.m_br.iloc[-1]) > 1e-4


def test_tube_at_rest_holds_its_volume_of_air(bridging_run):
    # After the final dwell the tubes are at rest at their chambers' pressures; the air
    # they hold (integrated end flows) must be P V_t / (R T_w) up to the discretisation of
    # the transport delay: at most 0.075 % since the history's misfit is held to the
    # tolerance (0.19 % on the compiled engine and 0.39 % on scipy's before).
    d = bridging_run.timeseries
    V_t = math.pi * 0.004**2 / 4 * 1.0
    for m_t, P in ((d.m_t1, d.P1), (d.m_t2, d.P2)):
        assert m_t.iloc[-1] == pytest.approx(P.iloc[-1] * V_t / (R * T0), rel=1.5e-3)


def no_tube(**kw):
    return REF.with_overrides({"tube.L_t": 0.0, **kw})


def test_bridge_alone_conserves_total_mass_and_internal_energy(engine):
    # h = 0, piston held, valve closed: the bridge moves air and internal energy between the
    # chambers only, so m1 + m2 and P1 V1 + P2 V2 (= (kappa - 1) U) stay constant, and the
    # common pressure is (P1 V1 + P2 V2) / (V1 + V2).
    system = no_tube(**{"chamber.h": 0.0})
    r = run(system, [Step("bridge", valve=0.0, bridge=True, duration=0.2)],
            Initial(x=0.03, P1=PA, P2=PS), locked=True, engine=engine)
    d = r.timeseries
    mass = d.m1 + d.m2
    # Both masses are derived from the integrated P and T: conserved to rtol = 1e-6.
    assert np.abs(mass - mass.iloc[0]).max() < 1e-6 * mass.iloc[0]
    assert abs(d.m_br.iloc[-1]) > 0.3 * d.m2.iloc[0]  # the bridge did move air
    pv = d.P1 * d.V1 + d.P2 * d.V2
    assert np.abs(pv - pv.iloc[0]).max() < 1e-6 * pv.iloc[0]
    V1, V2 = d.V1.iloc[0], d.V2.iloc[0]
    p_common = (PA * V1 + PS * V2) / (V1 + V2)
    assert d.P1.iloc[-1] == pytest.approx(p_common, rel=1e-4)
    assert d.P2.iloc[-1] == pytest.approx(p_common, rel=1e-4)


# --- flows against closed forms --------------------------------------------------------

@pytest.mark.parametrize("model", ["thermal", "isothermal"])
def test_locked_piston_fill_starts_at_the_choked_flow_slope(model, engine):
    # Spool held fully open against its stop, chamber 1 at ambient, no tube: the flow is
    # choked, m' = c_f A C1 Ps / sqrt(Ts). The thermal model charges at
    # P1' = kappa R Ts m' / V1 (air enters at Ts, no heat yet since T1 = T_w), the
    # isothermal at P1' = R T_w m' / V1.
    system = no_tube(**{"chamber.model": model})
    x0 = -0.05
    r = run(system, [Step("fill", valve=1.0, duration=2e-4)],
            Initial(x=x0, P1=PA, P2=PA, x_s=2.1e-3), locked=True, dt_out=1e-5,
            engine=engine)
    d = r.timeseries
    C1, _, _ = flow_constants(KAPPA, R)
    A = 6 * math.pi * 1e-3**2
    mdot = 0.62 * A * C1 * PS / math.sqrt(T0)
    V1 = 5e-6 + math.pi * 0.032**2 / 4 * (0.1 + x0)
    slope = (KAPPA if model == "thermal" else 1.0) * R * T0 * mdot / V1
    measured = (d.P1.iloc[5] - d.P1.iloc[0]) / (d.t.iloc[5] - d.t.iloc[0])
    assert measured == pytest.approx(slope, rel=5e-3)


def test_first_pressure_rise_behind_a_1m_tube_arrives_after_L_over_c(engine):
    # Wave speed sqrt(R T) = 290 m/s: the chamber feels the opened valve 3.45 ms later.
    delay = 1.0 / math.sqrt(R * T0)
    r = run(REF, [Step("fill", valve=1.0, duration=8e-3)],
            Initial(x=-0.05, P1=PA, P2=PA, x_s=2.1e-3), locked=True, dt_out=5e-5,
            max_step=5e-5, engine=engine)
    d = r.timeseries
    before = d[d.t < 0.97 * delay]
    after = d[d.t > 1.1 * delay]
    assert np.abs(before.P1 - PA).max() < 1e-3 * PA
    assert after.P1.iloc[0] - PA > 0.01 * PA
    # the valve end has risen long before
    assert d[d.t < 0.2 * delay].p_v1.iloc[-1] - PA > 0.5 * PA


def test_steady_flow_through_a_tube_drops_the_pressure_of_eq_4_to_6(engine):
    # Supply -> tube 1 -> chamber 1 -> bridge -> chamber 2 -> tube 2 -> exhaust, piston
    # held. In steady flow both ends of tube 1 carry the same flow q and the drop is
    # R_t u L_t with u = q / (rho A_t), rho at the mean pressure, R_t of eq. (5)/(6).
    system = REF.with_overrides({"chamber.model": "isothermal"})
    r = run(system, [Step("flow", valve=1.0, bridge=True, duration=0.3)],
            Initial(x=0.0, P1=PA, P2=PA, x_s=2.1e-3), locked=True, engine=engine)
    last = r.timeseries.iloc[-1]
    q = last.mdot_in1
    assert last.mdot_sup1 - last.mdot_ex1 == pytest.approx(q, rel=1e-3)
    assert last.mdot_br == pytest.approx(q, rel=1e-3)
    D_t, mu = 0.004, 1.81e-5
    A_t = math.pi * D_t**2 / 4
    Re = 4 * q / (math.pi * D_t * mu)
    assert Re > 4000  # fully turbulent: eq. (6)
    R_t = 0.158 * mu * Re**0.75 / D_t**2
    P_mean = 0.5 * (last.p_v1 + last.P1)
    u = q / (P_mean / (R * T0) * A_t)
    assert last.p_v1 - last.P1 == pytest.approx(R_t * u * 1.0, rel=0.01)


def test_tiny_chamber_behind_a_long_tube_stays_stable(engine):
    # 0.1 cm^3 dead volume at the retracted end behind a 10 m tube, valve fully open.
    system = REF.with_overrides({"cylinder.V01": 1e-7, "tube.L_t": 10.0})
    r = run(system, [Step("fill", valve=1.0, duration=0.4)],
            Initial(x="retracted", P1=PA, P2=PA), locked=True, engine=engine)
    d = r.timeseries
    assert np.all(np.isfinite(d.P1))
    assert d.P1.min() > 0.5 * PA
    assert d.P1.max() < 2.0 * PS
    assert d.P1.iloc[-1] == pytest.approx(PS, rel=0.01)
    assert (d.m1 > 0).all()


def test_spool_step_response_has_the_natural_frequency_sqrt_2ks_over_Ms(engine):
    # Without Coulomb friction the spool is a damped oscillator:
    # M_s x'' + c_s x' + 2 k_s x = K_f u, wn = sqrt(2 k_s / M_s), zeta = c_s / (2 sqrt(2 k_s M_s)).
    system = no_tube(**{"valve.F_fs": 0.0})
    u = 0.5
    r = run(system, [Step("cmd", valve=u, duration=0.02)], Initial(x=0.0, P1=PA, P2=PA),
            locked=True, dt_out=1e-4, rtol=1e-8, engine=engine)
    d = r.timeseries
    k_s, M_s, c_s, K_f = 5685.0, 0.02, 21.1, 24.0
    wn = math.sqrt(2 * k_s / M_s)
    assert wn / (2 * math.pi) == pytest.approx(120.0, rel=0.01)
    zeta = c_s / (2 * math.sqrt(2 * k_s * M_s))
    wd = wn * math.sqrt(1 - zeta**2)
    x_ss = K_f * u / (2 * k_s)
    t = d.t.to_numpy()
    envelope = np.exp(-zeta * wn * t)
    shape = np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t)
    closed = x_ss * (1 - envelope * shape)
    assert np.abs(d.x_s.to_numpy() - closed).max() < 2e-3 * x_ss


@pytest.mark.parametrize("force,moves", [(35.0, False), (45.0, True)])
def test_piston_sticks_below_F_stick_and_moves_above(force, moves, engine):
    # Valve closed, chamber 2 at ambient: the net force is (P1 - Pa) A1 with P1 set to give
    # 35 N (below F_stick = 40 N) or 45 N (above).
    A1 = math.pi * 0.032**2 / 4
    P1 = PA + force / A1
    system = no_tube()
    r = run(system, [Step("hold", valve=0.0, duration=0.1)], Initial(x=0.0, P1=P1, P2=PA),
            engine=engine)
    d = r.timeseries
    if moves:
        assert d.x.iloc[-1] > 1e-4
    else:
        assert np.abs(d.x).max() == 0.0
        assert np.abs(d.v).max() == 0.0


def test_polytropic_derivative_is_eq_2_term_by_term():
    system = no_tube(**{"chamber.model": "polytropic"})
    k = build_constants(system)
    y = np.zeros(lay.NY)
    x, v, x_s = 0.02, 0.3, 1.6e-3
    P1, P2 = 3.0e5, 4.0e5
    y[[lay.I_X, lay.I_V, lay.I_XS]] = [x, v, x_s]
    S.initial_state(y, k, P1, T0, P2, T0)
    d = np.zeros(lay.ND)
    d[lay.D_PMODE] = 2  # sliding
    d[lay.D_PS] = 1.0
    d[lay.D_SMODE] = 0
    dy, out = np.zeros(lay.NY), np.zeros(lay.NO)
    S.evaluate(0.0, y, k, d, np.zeros(1), np.zeros((1, 1)), 0, dy, out)
    C1, C2, pcr = flow_constants(KAPPA, R)
    # Metering edges at x_s = 1.6 mm: chamber 1 supply d = p_w - x_s = -0.55 mm,
    # chamber 2 exhaust d = -0.55 mm; the other two closed.
    Rh, dd = 1e-3, 1.05e-3 - 1.6e-3
    A = 6 * (Rh**2 * math.acos(dd / Rh) - dd * math.sqrt(Rh**2 - dd**2))
    m_in1 = mass_flow(A, 0.62, PS, T0, P1, KAPPA, C1, C2, pcr, 0.999)  # choked: 3/7 < 0.528
    assert m_in1 == pytest.approx(0.62 * A * C1 * PS / math.sqrt(T0))
    m_out2 = mass_flow(A, 0.62, P2, T0, PA, KAPPA, C1, C2, pcr, 0.999)
    A1 = math.pi * 0.032**2 / 4
    A2 = A1 - math.pi * 0.012**2 / 4
    V1 = 5e-6 + A1 * (0.1 + x)
    V2 = 5e-6 + A2 * (0.1 - x)
    a_in, a_out, a = 1.4, 1.0, 1.2
    dP1 = R * T0 / V1 * (a_in * m_in1) - a * P1 * A1 * v / V1
    dP2 = R * T0 / V2 * (-a_out * m_out2) + a * P2 * A2 * v / V2
    # The state is m = P V / (R T_w), so P' = (R T_w m' - P V') / V.
    assert (R * T0 * dy[lay.I_M1] - P1 * A1 * v) / V1 == pytest.approx(dP1, rel=1e-12)
    assert (R * T0 * dy[lay.I_M2] + P2 * A2 * v) / V2 == pytest.approx(dP2, rel=1e-12)


# --- the hybrid solver ---------------------------------------------------------------

def test_reference_run_keeps_piston_within_stroke_and_volumes_above_dead_volumes(
        engine, reference_run):
    r = reference_run(engine)
    d = r.timeseries
    assert d.x.min() >= -0.1 and d.x.max() <= 0.1
    assert d.V1.min() >= 5e-6 and d.V2.min() >= 5e-6
    s = r.summary
    # the stroke ends where the piston first reaches 0.5 mm short of the stop (the task's
    # condition), between the output rows on either side of it
    t_reached = d.t[d.x >= 0.1 - 0.0005].iloc[0]
    assert t_reached - 1e-3 <= s["extension_time_s"] <= t_reached + 1e-12
    assert 0.05 < s["extension_time_s"] < 0.5
    assert s["cycle_time_s"] == pytest.approx(
        s["extension_time_s"] + s["retraction_time_s"] + 1.0, rel=1e-9)


@pytest.mark.parametrize("engine", ["compiled", pytest.param("scipy", marks=pytest.mark.slow)])
def test_stroke_times_and_supply_air_converge_with_the_tolerance(engine):
    base = pneusim.simulate(options=opts(engine, rtol=1e-6)).summary
    tight = pneusim.simulate(options=opts(engine, rtol=1e-7)).summary
    for key in ("supply_air_kg", "extension_time_s", "retraction_time_s"):
        assert tight[key] == pytest.approx(base[key], rel=5e-3)


def test_a_failed_integration_names_the_time_and_the_state(engine):
    with pytest.raises(pneusim.SimulationError, match=r"at t = .* s: .*state x="):
        pneusim.simulate(options=opts(engine, max_steps=20))


@pytest.mark.parametrize("engine", ["compiled", pytest.param("scipy", marks=pytest.mark.slow)])
def test_a_vanishing_wide_tube_tends_to_no_tube(engine):
    # A tube of 10 mm bore (78.5 mm^2, far above the valve's 11.7 mm^2 effective area):
    # as L_t -> 0 the stroke tends to that of a valve mounted on the cylinder, the gap
    # shrinking in proportion to L_t (the tube's volume and delay).
    task = Scenario("ext", (Step("extend", "extend", valve=1.0,
                                 until="x >= extended - 0.0005"),))
    t0 = pneusim.simulate(no_tube(), task, opts(engine)).summary["extension_time_s"]
    gaps = []
    for L_t in (0.04, 0.02):
        system = REF.with_overrides({"tube.L_t": L_t, "tube.D_t": 0.01})
        summary = pneusim.simulate(system, task, opts(engine)).summary
        gaps.append(summary["extension_time_s"] / t0 - 1)
    assert 0 < gaps[1] < 0.01
    assert gaps[1] / gaps[0] == pytest.approx(0.5, abs=0.1)


def test_bridge_equalisation_converges_as_the_laminar_region_shrinks(engine):
    # The linear region above b_lam regularises the subsonic flow's infinite slope at equal
    # pressures; the equalising pressures must converge as it shrinks (b_lam -> 1).
    def trace(b_lam):
        system = no_tube(**{"valve.b_lam": b_lam})
        r = run(system, [Step("bridge", valve=0.0, bridge=True, duration=0.3)],
                Initial(x=0.03, P1=PA, P2=PS), locked=True, dt_out=1e-4, engine=engine)
        return r.timeseries.P1.to_numpy()

    p90, p99, p999, p9999 = (trace(b) for b in (0.9, 0.99, 0.999, 0.9999))
    gaps = [np.abs(a - p9999).max() for a in (p90, p99, p999)]
    assert gaps[0] > gaps[1] > gaps[2]
    assert gaps[2] < 1e-3 * PS
