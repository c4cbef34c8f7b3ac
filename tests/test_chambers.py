"""Chamber models: thermal (mass + energy balance), isothermal and the seed's eq. (2).

Air: R = 287 J/(kg K), kappa = 1.4, c_v = R/(kappa-1) = 717.5, c_p = 1004.5 J/(kg K).
The expected rates are derived by hand from the balances written in MODEL.md:
  m' = m_in - m_out,  (m c_v T)' = c_p H_in - c_p T m_out - P V' + Q,  P V = m R T.
"""

import pytest

from pneusim.model.chambers import (
    ISOTHERMAL,
    MODELS,
    POLYTROPIC,
    THERMAL,
    heat_flow,
    mass_energy_rates,
    polytropic_rate,
    state_of,
)

R = 287.0
K = 1.4
CV = 717.5
CP = 1004.5


# The model integrates each chamber's mass m and internal energy U = m c_v T. The hand
# values below are pressure and temperature rates; these wrappers turn the model's (m', U')
# into them: P = (kappa - 1) U / V gives P' = ((kappa - 1) U' - P V') / V, and
# T = U / (m c_v) gives T' = (U' - c_v T m') / (m c_v).
def chamber_rates(model, P, T, V, Vdot, m_in, H_in, m_out, Q, R, kappa, T_w, a_in, a_out, a):
    dm, dU = mass_energy_rates(model, P, T, V, Vdot, m_in, H_in, m_out, Q, R, kappa, T_w,
                               a_in, a_out, a)
    c_v = R / (kappa - 1)
    m = P * V / (R * T)
    if model == THERMAL:
        return ((kappa - 1) * dU - P * Vdot) / V, (dU - c_v * T * dm) / (m * c_v)
    T_fixed = T_w if model == ISOTHERMAL else T  # the polytropic model runs at its T
    assert dU == pytest.approx(c_v * T_fixed * dm, rel=1e-12)  # U = m c_v T at constant T
    return (R * T_fixed * dm - P * Vdot) / V, 0.0


def thermal_rates(P, T, V, Vdot, m_in, H_in, m_out, Q, R, kappa):
    return chamber_rates(THERMAL, P, T, V, Vdot, m_in, H_in, m_out, Q, R, kappa, 293.15,
                         1.4, 1.0, 1.2)


def isothermal_rate(P, V, Vdot, m_in, m_out, R, T_w):
    return chamber_rates(ISOTHERMAL, P, T_w, V, Vdot, m_in, 0.0, m_out, 0.0, R, K, T_w,
                         1.4, 1.0, 1.2)[0]


def test_state_of_inverts_mass_and_energy():
    # m = 1e-3 kg, T = 350 K in 1e-4 m^3: U = m c_v T = 1e-3 * 717.5 * 350 = 251.125 J,
    # P = m R T / V = 1e-3 * 287 * 350 / 1e-4 = 1.0045e6 Pa
    P, T = state_of(THERMAL, 1e-3, 251.125, 1e-4, R, K, 293.15)
    assert (P, T) == (pytest.approx(1.0045e6), pytest.approx(350.0))
    # isothermal and polytropic: T = T_w = 293.15 K, P = 1e-3 * 287 * 293.15 / 1e-4
    for model in (ISOTHERMAL, POLYTROPIC):
        P, T = state_of(model, 1e-3, 0.0, 1e-4, R, K, 293.15)
        assert (P, T) == (pytest.approx(841340.5), 293.15)


def test_adiabatic_compression():
    # No flow, no heat: P' = -kappa P V'/V, T' = -(kappa-1) T V'/V (P V^k, T V^(k-1) const).
    # P = 2 bar, T = 293.15 K, V = 1e-4 m^3, V' = -1e-3 m^3/s (V'/V = -10 1/s):
    #   P' = -1.4 * 2e5 * (-10) = 2.8e6 Pa/s;  T' = -0.4 * 293.15 * (-10) = 1172.6 K/s
    dP, dT = thermal_rates(2e5, 293.15, 1e-4, -1e-3, 0.0, 0.0, 0.0, 0.0, R, K)
    assert dP == pytest.approx(2.8e6, rel=1e-12)
    assert dT == pytest.approx(1172.6, rel=1e-12)
    # d ln(P V^kappa)/dt = P'/P + kappa V'/V = 14 - 14 = 0
    assert dP / 2e5 + K * (-10.0) == pytest.approx(0.0, abs=1e-9)
    # d ln(T V^(kappa-1))/dt = T'/T + 0.4 V'/V = 4 - 4 = 0
    assert dT / 293.15 + (K - 1.0) * (-10.0) == pytest.approx(0.0, abs=1e-9)


def test_adiabatic_expansion():
    # V'/V = +5 1/s at 6 bar, 320 K: P' = -1.4 * 6e5 * 5 = -4.2e6; T' = -0.4 * 320 * 5 = -640
    dP, dT = thermal_rates(6e5, 320.0, 2e-4, 1e-3, 0.0, 0.0, 0.0, 0.0, R, K)
    assert dP == pytest.approx(-4.2e6, rel=1e-12)
    assert dT == pytest.approx(-640.0, rel=1e-12)


def test_inflow_at_chamber_temperature_into_fixed_volume():
    # V fixed, air of the chamber's own temperature T enters at m_in:
    #   m' = m_in;  c_v (m' T + m T') = c_p T m_in  =>  m c_v T' = R T m_in
    #   =>  T' = (kappa - 1) T m_in / m;   P' = kappa R T m_in / V
    # P = 3 bar, T = 300 K, V = 1e-4 m^3: m = 3e5 * 1e-4 / (287 * 300) = 3.4843206e-4 kg
    # m_in = 1e-3 kg/s: T' = 0.4 * 300 * 1e-3 / 3.4843206e-4 = 344.4 K/s
    #                   P' = 1.4 * 287 * 300 * 1e-3 / 1e-4 = 1.2054e6 Pa/s
    dP, dT = thermal_rates(3e5, 300.0, 1e-4, 0.0, 1e-3, 300.0 * 1e-3, 0.0, 0.0, R, K)
    assert dP == pytest.approx(1.2054e6, rel=1e-12)
    assert dT == pytest.approx(344.4, rel=1e-10)


def test_inflow_from_cooler_supply_into_hot_chamber():
    # Upstream temperature T_s = 293.15 K, chamber at 350 K, fixed volume:
    #   m c_v T' = c_p T_s m_in - c_v T m_in  =>  T' = (m_in / m) (kappa T_s - T)
    # m = 3e5 * 1e-4 / (287 * 350) = 2.9865605e-4 kg; m_in = 1e-3 kg/s
    #   T' = 3.3483333 * (410.41 - 350) = 202.2728 K/s
    #   P' = kappa R T_s m_in / V = 1.4 * 287 * 293.15 * 1e-3 / 1e-4 = 1.1778767e6 Pa/s
    dP, dT = thermal_rates(3e5, 350.0, 1e-4, 0.0, 1e-3, 293.15e-3, 0.0, 0.0, R, K)
    assert dP == pytest.approx(1.1778767e6, rel=1e-7)
    assert dT == pytest.approx(202.2728, rel=1e-6)


def test_outflow_is_isentropic_for_the_gas_left():
    # m_out = 1e-3 kg/s leaves at T = 300 K from 3 bar, 1e-4 m^3 (m = 3.4843206e-4 kg):
    #   P' = -kappa R T m_out / V = -1.2054e6 Pa/s;  T' = -(kappa-1) T m_out / m = -344.4 K/s
    dP, dT = thermal_rates(3e5, 300.0, 1e-4, 0.0, 0.0, 0.0, 1e-3, 0.0, R, K)
    assert dP == pytest.approx(-1.2054e6, rel=1e-12)
    assert dT == pytest.approx(-344.4, rel=1e-10)
    # isentropic: P'/P = kappa T'/((kappa-1) T)  (P ~ T^(kappa/(kappa-1)))
    assert dP / 3e5 == pytest.approx(K / (K - 1.0) * dT / 300.0, rel=1e-12)


def test_heat_only():
    # Q = 10 W into 3 bar, 300 K, 1e-4 m^3 (m = 3.4843206e-4 kg, m c_v = 0.25 J/K):
    #   P' = (kappa - 1) Q / V = 0.4 * 10 / 1e-4 = 4e4 Pa/s;  T' = Q / (m c_v) = 40 K/s
    dP, dT = thermal_rates(3e5, 300.0, 1e-4, 0.0, 0.0, 0.0, 0.0, 10.0, R, K)
    assert dP == pytest.approx(4e4, rel=1e-12)
    assert dT == pytest.approx(40.0, rel=1e-10)


def test_thermal_rates_satisfy_energy_and_mass_balance_with_every_term():
    # A mixed case, checked against the balances rather than a formula for P':
    P, T, V, Vdot = 4.2e5, 310.0, 8e-5, -3e-4
    m_in, T_in, m_out, Q = 2e-3, 293.15, 5e-4, -7.0
    H_in = m_in * T_in
    dP, dT = thermal_rates(P, T, V, Vdot, m_in, H_in, m_out, Q, R, K)
    m = P * V / (R * T)
    # energy: U = m c_v T = P V / (kappa - 1); U' = (P' V + P V') / 0.4
    U_dot = (dP * V + P * Vdot) / (K - 1.0)
    assert U_dot == pytest.approx(CP * H_in - CP * T * m_out - P * Vdot + Q, rel=1e-10)
    # mass: m' = d(P V / (R T))/dt = m (P'/P + V'/V - T'/T) = m_in - m_out
    m_dot = m * (dP / P + Vdot / V - dT / T)
    assert m_dot == pytest.approx(m_in - m_out, rel=1e-10)


def test_heat_flow():
    # Q = h A_w (T_w - T) = 30 * 0.02 * (293.15 - 343.15) = -30 W (hot gas loses heat)
    assert heat_flow(30.0, 0.02, 293.15, 343.15) == pytest.approx(-30.0, rel=1e-10)
    assert heat_flow(0.0, 0.02, 293.15, 400.0) == 0.0


def test_isothermal_rate():
    # P' = (R T_w (m_in - m_out) - P V') / V; P = 3e5, V = 1e-4, V' = 2e-4,
    # m_in = 1e-3, m_out = 2e-4, T_w = 293.15:  R T_w = 84134.05
    #   (84134.05 * 8e-4 - 3e5 * 2e-4) / 1e-4 = (67.30724 - 60) / 1e-4 = 73072.4 Pa/s
    dP = isothermal_rate(3e5, 1e-4, 2e-4, 1e-3, 2e-4, R, 293.15)
    assert dP == pytest.approx(73072.4, rel=1e-9)
    # m = P V / (R T_w) exactly: m' = (P' V + P V') / (R T_w) = m_in - m_out
    assert (dP * 1e-4 + 3e5 * 2e-4) / (R * 293.15) == pytest.approx(8e-4, rel=1e-12)


def test_polytropic_rate_is_seed_eq2_term_by_term():
    # alpha_in = 1.4, alpha_out = 1.0, alpha = 1.2, T = 293.15 (R T = 84134.05)
    # chamber 1: P1 = 4e5, V1 = 1e-4, V1' = A1 x' = 5e-4 m^3/s, m_in = 2e-3, m_out = 5e-4
    #   flow term  R T / V (1.4 * 2e-3 - 1.0 * 5e-4) = 8.413405e8 * 2.3e-3 = 1.9350832e6
    #   motion     -alpha P A1 x' / V = -1.2 * 4e5 * 5e-4 / 1e-4    = -2.4e6
    #   P1' = -464916.85 Pa/s
    dP1 = polytropic_rate(4e5, 1e-4, 5e-4, 2e-3, 5e-4, R, 293.15, 1.4, 1.0, 1.2)
    assert dP1 == pytest.approx(-464916.85, rel=1e-9)
    # chamber 2 of eq. (2): "+ alpha P2 A2 x' / V2" with V2' = -A2 x'.
    # A2 = 6.9115038e-4, x' = 0.5 m/s: V2' = -3.4557519e-4; P2 = 3e5, V2 = 7.4115038e-5,
    # m_in = 0, m_out = 1e-3:
    #   flow term  84134.05 / 7.4115038e-5 * (-1.0e-3) = -1.1351819e6
    #   motion     +1.2 * 3e5 * 3.4557519e-4 / 7.4115038e-5 = +1.6785672e6
    #   P2' = 5.433852e5 Pa/s
    A2, xd, V2 = 6.9115038e-4, 0.5, 7.4115038e-5
    dP2 = polytropic_rate(3e5, V2, -A2 * xd, 0.0, 1e-3, R, 293.15, 1.4, 1.0, 1.2)
    assert dP2 == pytest.approx(5.433852e5, rel=1e-6)
    # with every alpha = 1 it is the isothermal rate
    assert polytropic_rate(4e5, 1e-4, 5e-4, 2e-3, 5e-4, R, 293.15, 1.0, 1.0, 1.0) == (
        pytest.approx(isothermal_rate(4e5, 1e-4, 5e-4, 2e-3, 5e-4, R, 293.15), rel=1e-12)
    )


def test_chamber_rates_dispatch():
    assert MODELS == {"thermal": THERMAL, "isothermal": ISOTHERMAL, "polytropic": POLYTROPIC}
    args = (3e5, 300.0, 1e-4, 0.0, 1e-3, 0.3, 0.0, 0.0, R, K, 293.15, 1.4, 1.0, 1.2)
    # thermal: as test_inflow_at_chamber_temperature_into_fixed_volume
    dP, dT = chamber_rates(THERMAL, *args)
    assert (dP, dT) == (pytest.approx(1.2054e6), pytest.approx(344.4))
    # isothermal: R T_w m_in / V = 84134.05 * 1e-3 / 1e-4 = 8.413405e5, T' = 0
    dP, dT = chamber_rates(ISOTHERMAL, *args)
    assert dP == pytest.approx(8.413405e5, rel=1e-9) and dT == 0.0
    # polytropic: the seed's eq. (2) at T = T (its argument): 1.4 * 287 * 300 * 1e-3 / 1e-4
    dP, dT = chamber_rates(POLYTROPIC, *args)
    assert dP == pytest.approx(1.2054e6, rel=1e-9) and dT == 0.0
