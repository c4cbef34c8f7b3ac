"""Tubes, eq. (3)-(6), as a transmission line: each piece against hand values.

Reference tube (REFERENCE_SYSTEM.md): L_t = 1 m, D_t = 4 mm, air at 293.15 K,
mu = 1.81e-5 Pa s. Hand values used throughout:
  R T = 287 * 293.15 = 84134.05 J/kg
  A_t = pi 0.004^2 / 4 = 1.2566371e-5 m^2
  c = sqrt(R T) = 290.0587 m/s (isothermal), sqrt(1.4 R T) = 343.2021 m/s (adiabatic)
  Z_c = c / A_t = 290.0587 / 1.2566371e-5 = 2.3082138e7 Pa/(kg/s)
  laminar R_t = 32 mu / D^2 = 32 * 1.81e-5 / 1.6e-5 = 36.2 Pa s/m^2
"""

import math
from collections import Counter

import numpy as np
import pytest
from scipy.optimize import brentq

import pneusim
from pneusim.model.constants import build_constants
from pneusim.model.orifice import ORIFICE, flow_constants, signed_flow, subsonic_factor
from pneusim.model.tubes import (
    HISTORY_BLOCKS,
    WaveHistory,
    attenuation,
    chamber_end_flow,
    history_misfit,
    junction_flow,
    line_resistance,
    resistance_coefficient,
    reynolds,
    valve_end_node,
    wave_speed,
)

R = 287.0
T = 293.15
KAPPA = 1.4
MU = 1.81e-5
D_T = 4.0e-3
A_T = math.pi * D_T**2 / 4.0
C_ISO = 290.0587
ZC = 2.3082138e7
RE_LAM, RE_TURB = 2300.0, 4000.0
# eq. (9) for air by hand (see test_orifice.py)
C1, C2, P_CR = 0.0404184199, 0.1561737619, 0.5282817877
B_LAM = 0.999


def _eq8(A, c_f, P_u, T_u, P_d):
    """Eq. (8) written independently (no laminar region needed: r stays below b_lam)."""
    r = P_d / P_u
    if r >= 1.0:
        return 0.0
    if r <= P_CR:
        return c_f * A * C1 * P_u / math.sqrt(T_u)
    psi = r ** (1.0 / KAPPA) * math.sqrt(1.0 - r ** ((KAPPA - 1.0) / KAPPA))
    return c_f * A * C2 * P_u / math.sqrt(T_u) * psi


def _r_lam(L_t, D_t, P, n):
    """A junction's laminar share of the line resistance at mean pressure P (hand formula)."""
    A_t = math.pi * D_t**2 / 4.0
    return (32.0 * MU / D_t**2) * L_t * R * T / (P * A_t * n)


# -- wave speed, resistance, attenuation ---------------------------------------------------


def test_wave_speed():
    assert wave_speed(R, T, KAPPA, False) == pytest.approx(290.0587, rel=1e-6)
    assert wave_speed(R, T, KAPPA, True) == pytest.approx(343.2021, rel=1e-6)
    # delays for 1 m: 3.448 ms and 2.914 ms ("about 3.4 ms" and "2.9 ms")
    assert 1.0 / wave_speed(R, T, KAPPA, False) == pytest.approx(3.4476e-3, rel=1e-4)
    assert 1.0 / wave_speed(R, T, KAPPA, True) == pytest.approx(2.9137e-3, rel=1e-4)


def test_reynolds():
    # Re = 4 q / (pi D mu): q = 1e-3 kg/s -> 4e-3 / (pi * 0.004 * 1.81e-5) = 17586.18
    assert reynolds(1e-3, D_T, MU) == pytest.approx(4e-3 / (math.pi * 0.004 * 1.81e-5))
    assert reynolds(1e-3, D_T, MU) == pytest.approx(17586.18, rel=1e-6)
    assert reynolds(-1e-3, D_T, MU) == reynolds(1e-3, D_T, MU)


def test_resistance_laminar():
    # 32 mu / D^2 = 36.2 Pa s/m^2 for every Re up to Re_lam
    for Re in (0.0, 100.0, 2300.0):
        assert resistance_coefficient(Re, MU, D_T, RE_LAM, RE_TURB) == pytest.approx(
            36.2, rel=1e-12
        )


def test_laminar_resistance_reproduces_hagen_poiseuille():
    # eq. (4) with f = 64/Re: dP = 64/Re L/D rho u^2/2 must equal R_t u L.
    # rho = 5 kg/m^3, u = 0.5 m/s: Re = 5 * 0.5 * 0.004 / 1.81e-5 = 552.49
    #   dP/L = 64/552.49 / 0.004 * 5 * 0.25 / 2 = 18.1 Pa/m;  R_t u = 36.2 * 0.5 = 18.1
    rho, u = 5.0, 0.5
    Re = rho * u * D_T / MU
    dP_per_L = 64.0 / Re / D_T * rho * u**2 / 2.0
    assert dP_per_L == pytest.approx(18.1, rel=1e-12)
    R_t = resistance_coefficient(Re, MU, D_T, RE_LAM, RE_TURB)
    assert R_t * u == pytest.approx(dP_per_L, rel=1e-12)


def test_turbulent_resistance_reproduces_blasius():
    # R_t = 0.158 mu Re^0.75 / D^2; Re = 1e4: 0.158 * 1.81e-5 * 1000 / 1.6e-5 = 178.7375
    R_t = resistance_coefficient(1e4, MU, D_T, RE_LAM, RE_TURB)
    assert R_t == pytest.approx(178.7375, rel=1e-12)
    # Blasius: f = 0.316 Re^-0.25 = 0.0316; rho = 5 kg/m^3 -> u = Re mu / (rho D) = 9.05 m/s
    #   dP/L = f / D * rho u^2 / 2 = 0.0316 / 0.004 * 5 * 81.9025 / 2 = 1617.574 Pa/m
    #   R_t u = 178.7375 * 9.05 = 1617.574 Pa/m
    rho = 5.0
    for Re in (4000.0, 1e4, 5e4, 2e5):
        u = Re * MU / (rho * D_T)
        f = 0.316 * Re**-0.25
        dP_per_L = f / D_T * rho * u**2 / 2.0
        R_t = resistance_coefficient(Re, MU, D_T, RE_LAM, RE_TURB)
        assert R_t * u == pytest.approx(dP_per_L, rel=1e-12)
    u = 1e4 * MU / (rho * D_T)
    assert u == pytest.approx(9.05, rel=1e-12)
    assert resistance_coefficient(1e4, MU, D_T, RE_LAM, RE_TURB) * u == pytest.approx(
        1617.574, rel=1e-6
    )


def test_resistance_blend_continuous():
    # turbulent value at Re_turb = 4000: 0.158 * 1.81e-5 * 4000^0.75 / 1.6e-5
    #   4000^0.75 = 502.97337 -> 89.90020 Pa s/m^2
    turb = 89.90020
    eps = 1e-6
    at_lam_lo = resistance_coefficient(RE_LAM - eps, MU, D_T, RE_LAM, RE_TURB)
    at_lam_hi = resistance_coefficient(RE_LAM + eps, MU, D_T, RE_LAM, RE_TURB)
    assert at_lam_hi == pytest.approx(at_lam_lo, rel=1e-7)
    at_t_lo = resistance_coefficient(RE_TURB - eps, MU, D_T, RE_LAM, RE_TURB)
    at_t_hi = resistance_coefficient(RE_TURB + eps, MU, D_T, RE_LAM, RE_TURB)
    assert at_t_lo == pytest.approx(turb, rel=1e-6)
    assert at_t_hi == pytest.approx(turb, rel=1e-6)
    # linear in between: at Re = 3150 (midway) (36.2 + 89.9002) / 2 = 63.0501
    mid = resistance_coefficient(3150.0, MU, D_T, RE_LAM, RE_TURB)
    assert mid == pytest.approx(63.0501, rel=1e-6)


def test_line_resistance():
    # R_t L R T / (P A_t) = 36.2 * 1 * 84134.05 / (5e5 * 1.2566371e-5) = 484730.7 Pa/(kg/s)
    assert line_resistance(36.2, 1.0, R, T, 5e5, A_T) == pytest.approx(484730.7, rel=1e-6)
    # equivalently: the steady pressure drop of eq. (4) for a mass flow q:
    # u = q / (rho A_t), rho = P / (R T): dP = R_t u L. q = 1e-4 kg/s, P = 5e5:
    #   rho = 5.942897 kg/m^3, u = 1.339 m/s, dP = 36.2 * 1.339 = 48.47 Pa
    q, P = 1e-4, 5e5
    u = q / (P / (R * T) * A_T)
    assert line_resistance(36.2, 1.0, R, T, P, A_T) * q == pytest.approx(36.2 * u * 1.0)
    assert 36.2 * u == pytest.approx(48.473, rel=1e-4)


def test_attenuation_reference_tube():
    # laminar, 1 m, 4 mm, 5 bar: exponent 36.2 * 84134.05 * 1 / (2 * 5e5 * 290.0587)
    #   = 3045652.6 / 2.900587e8 = 0.0105001  ->  exp(-0.0105001) = 0.989555
    a = attenuation(36.2, R, T, 1.0, 5e5, C_ISO)
    assert a == pytest.approx(0.989555, rel=1e-6)
    assert a == pytest.approx(0.99, abs=0.001)
    # at the adiabatic speed 343.2021 m/s: exp(-0.0088741) = 0.991165
    assert attenuation(36.2, R, T, 1.0, 5e5, 343.2021) == pytest.approx(0.991165, rel=1e-6)
    # the T belongs in the exponent (MODEL.md): doubling T squares the factor
    assert attenuation(36.2, R, 2 * T, 1.0, 5e5, C_ISO) == pytest.approx(a**2, rel=1e-12)


# -- junction, chamber end, valve end -------------------------------------------------------


def test_junction_flow_laminar_closed_form():
    # small difference of arriving waves: laminar, j = (c_l - c_r) / (2 Z_c + r),
    # r = 36.2 * L R T / (P A_t n) at P = (c_l + c_r) / 2
    for c_l, c_r, n in ((5.0005e5, 5.0e5, 1), (3.0e5, 3.0008e5, 3), (2.0e5, 1.999e5, 7)):
        P = 0.5 * (c_l + c_r)
        expected = (c_l - c_r) / (2.0 * ZC + _r_lam(1.0, D_T, P, n))
        j = junction_flow(c_l, c_r, ZC, n, 1.0, D_T, A_T, MU, R, T, RE_LAM, RE_TURB)
        assert reynolds(j, D_T, MU) < RE_LAM
        assert j == pytest.approx(expected, rel=1e-10, abs=0.0)
    # first case by hand: P = 500025, r = 36.2 * 84134.05 / (500025 * 1.2566371e-5)
    #   = 484706.4;  j = 50 / (4.6164276e7 + 484706.4) = 1.071835e-6 kg/s
    j = junction_flow(5.0005e5, 5.0e5, ZC, 1, 1.0, D_T, A_T, MU, R, T, RE_LAM, RE_TURB)
    assert j == pytest.approx(1.071835e-6, rel=1e-6, abs=0.0)
    assert junction_flow(4e5, 4e5, ZC, 1, 1.0, D_T, A_T, MU, R, T, RE_LAM, RE_TURB) == 0.0


@pytest.mark.parametrize(("c_l", "c_r"), [(6.0e5, 4.0e5), (3.0e5, 5.5e5), (7.0e5, 1.5e5)])
def test_junction_flow_turbulent_satisfies_balance(c_l, c_r):
    n = 1
    j = junction_flow(c_l, c_r, ZC, n, 1.0, D_T, A_T, MU, R, T, RE_LAM, RE_TURB)
    Re = 4.0 * abs(j) / (math.pi * D_T * MU)
    assert Re > RE_TURB  # turbulent
    # r(j) from the Blasius form by hand: 0.158 mu Re^0.75 / D^2 * L R T / (P A_t n)
    P = 0.5 * (c_l + c_r)
    r = 0.158 * MU * Re**0.75 / D_T**2 * 1.0 * R * T / (P * A_T * n)
    assert j * (2.0 * ZC + r) == pytest.approx(c_l - c_r, rel=1e-9)
    assert math.copysign(1.0, j) == math.copysign(1.0, c_l - c_r)


def test_junction_flow_turbulent_in_blend_region():
    # a difference that lands in 2300 < Re < 4000 still satisfies the balance
    c_l, c_r = 5.0e5 + 9.0e3, 5.0e5
    j = junction_flow(c_l, c_r, ZC, 1, 1.0, D_T, A_T, MU, R, T, RE_LAM, RE_TURB)
    Re = reynolds(j, D_T, MU)
    assert RE_LAM < Re < RE_TURB
    lam, turb = 36.2, 0.158 * MU * RE_TURB**0.75 / D_T**2
    R_t = lam + (turb - lam) * (Re - RE_LAM) / (RE_TURB - RE_LAM)
    P = 0.5 * (c_l + c_r)
    r = R_t * R * T / (P * A_T)
    assert j * (2.0 * ZC + r) == pytest.approx(c_l - c_r, rel=1e-9)


def _junction_balance(j, c_l, c_r, n, L_t, D_t):
    """``j (2 Z_c + r(j)) - |c_l - c_r|`` of a junction, ``r`` by hand from eq. (4)-(6)."""
    A_t = math.pi * D_t**2 / 4.0
    Zc = C_ISO / A_t
    Re = 4.0 * j / (math.pi * D_t * MU)
    lam = 32.0 * MU / D_t**2

    def turb(re):
        return 0.158 * MU * re**0.75 / D_t**2

    if Re <= RE_LAM:
        R_t = lam
    elif Re >= RE_TURB:
        R_t = turb(Re)
    else:
        R_t = lam + (turb(RE_TURB) - lam) * (Re - RE_LAM) / (RE_TURB - RE_LAM)
    P = 0.5 * (c_l + c_r)
    return j * (2.0 * Zc + R_t * L_t * R * T / (P * A_t * n)) - abs(c_l - c_r)


def test_junction_flow_matches_brentq_in_every_regime_and_at_its_bounds():
    # random lines and wave differences, and roots placed a hair either side of Re_lam and
    # Re_turb (where the resistance's slope jumps and Newton's error bound changes): the
    # flow to 1e-12 of the balance's root found by brentq to the last bits
    rng = np.random.default_rng(11)
    cases = []
    for _ in range(400):
        L_t, D_t, n = float(rng.uniform(0.05, 20.0)), float(rng.uniform(1e-3, 12e-3)), int(
            rng.integers(1, 8))
        c_r = float(rng.uniform(1e5, 9e5))
        cases.append((c_r * float(1.0 + 10.0 ** rng.uniform(-5.0, -0.3)), c_r, n, L_t, D_t))
    bounds = []
    for _ in range(300):
        bounds.append((RE_TURB if rng.random() < 0.7 else RE_LAM,
                       float(rng.choice([-1.0, 1.0]) * 10.0 ** rng.uniform(-12.0, -5.0)),
                       float(rng.uniform(0.1, 20.0)), float(rng.uniform(1e-3, 1e-2)),
                       int(rng.integers(1, 5)), float(rng.uniform(1.5e5, 8e5))))
    # roots a hair below Re_turb where Newton's last step crosses it: without the check that
    # a step stays in one regime, these erred by 5.6e-10 and 5.8e-11
    bounds += [(RE_TURB, -6.71787402531447e-09, 18.436406494472255, 0.006066298583917631, 1,
                633541.6347778556),
               (RE_TURB, -2.746251017338345e-10, 3.964943481241336, 0.0010204795930104401, 3,
                320761.4452697808)]
    for Re_at, rel, L_t, D_t, n, c_r in bounds:
        j = (1.0 + rel) * Re_at * math.pi * D_t * MU / 4.0
        # c_l from the balance at j (the mean pressure moves with c_l: a fixed point)
        c_l = c_r
        for _ in range(60):
            c_l = c_r + _junction_balance(j, c_l, c_r, n, L_t, D_t) + (c_l - c_r)
        cases.append((c_l, c_r, n, L_t, D_t))
    seen = Counter()
    for c_l, c_r, n, L_t, D_t in cases:
        A_t = math.pi * D_t**2 / 4.0
        j = junction_flow(c_l, c_r, C_ISO / A_t, n, L_t, D_t, A_t, MU, R, T, RE_LAM, RE_TURB)
        cap = c_l / (2.0 * C_ISO / A_t)
        ref = brentq(_junction_balance, 0.0, abs(c_l - c_r) / (2.0 * C_ISO / A_t),
                     args=(c_l, c_r, n, L_t, D_t), xtol=1e-300, rtol=4.0 * np.finfo(float).eps)
        assert j == pytest.approx(min(ref, cap), rel=1e-12, abs=0.0), (c_l, c_r, n, L_t, D_t)
        Re = reynolds(j, D_t, MU)
        seen["laminar" if Re <= RE_LAM else "turbulent" if Re >= RE_TURB else "between"] += 1
    assert min(seen["laminar"], seen["between"], seen["turbulent"]) >= 20, seen


def test_junction_flow_mach_cap():
    # short line (1 mm, tiny r) with a negative arriving wave on the right: the balance
    # would give j ~ 1.5e5 / (2 Z_c) = 3.249e-3, above the cap c_l / (2 Z_c) = 2.166e-3
    cap = 1.0e5 / (2.0 * ZC)
    assert cap == pytest.approx(2.166176e-3, rel=1e-6)
    j = junction_flow(1.0e5, -5.0e4, ZC, 1, 1e-3, D_T, A_T, MU, R, T, RE_LAM, RE_TURB)
    assert j == pytest.approx(cap, rel=1e-12, abs=0.0)
    j = junction_flow(-5.0e4, 1.0e5, ZC, 1, 1e-3, D_T, A_T, MU, R, T, RE_LAM, RE_TURB)
    assert j == pytest.approx(-cap, rel=1e-12, abs=0.0)
    # no wave sent from the junction goes negative: c_l - 2 Z_c j >= 0
    assert 1.0e5 - 2.0 * ZC * cap == pytest.approx(0.0, abs=1e-6)


def test_chamber_end_flow():
    # (c_arr - P) / Z_c: 1e4 / 2.3082138e7 = 4.332354e-4 kg/s into the chamber
    assert chamber_end_flow(5.1e5, 5.0e5, ZC) == pytest.approx(4.332354e-4, rel=1e-6, abs=0.0)
    assert chamber_end_flow(4.9e5, 5.0e5, ZC) == pytest.approx(-4.332354e-4, rel=1e-6, abs=0.0)
    assert chamber_end_flow(3e5, 3e5, ZC) == 0.0
    # capped at Mach 1 into the chamber: c_arr / (2 Z_c); 2e5 into 0.5e5 would be 1.5e5/Z_c
    assert chamber_end_flow(2e5, 0.5e5, ZC) == pytest.approx(1e5 / ZC, rel=1e-12, abs=0.0)
    # out of a chamber at high pressure: no cap needed (the wave sent, 2P - c_arr, is > 0)
    assert chamber_end_flow(1e5, 7e5, ZC) == pytest.approx(-6e5 / ZC, rel=1e-12, abs=0.0)


VALVE_A = 6.0 * math.pi * 1.0e-3**2  # fully open 5/3 edge, 1.8849556e-5 m^2
CF = 0.62
PS, PA = 7.0e5, 101325.0


def _orifice_node(c_arr, Zc, A_sup, A_ex, c_f, Ps, Ts, Pa, Ta, T_line, kappa, c1, c2, p_cr,
                  b_lam):
    """:func:`valve_end_node` of a valve of the orifice law (no ISO 6358 figures)."""
    return valve_end_node(c_arr, Zc, ORIFICE, A_sup, A_ex, c_f, 0.0, 0.0, 0.5, 0.5, 0.5, Ps, Ts,
                          Pa, Ta, T_line, kappa, 287.0, c1, c2, p_cr, b_lam, 0.0)


def _node(c_arr, A_sup, A_ex):
    return _orifice_node(c_arr, ZC, A_sup, A_ex, CF, PS, T, PA, T, T, KAPPA, C1, C2, P_CR,
                         B_LAM)


def test_valve_end_closed_returns_arriving_wave():
    assert _node(3.3e5, 0.0, 0.0) == (3.3e5, 0.0, 0.0)


@pytest.mark.parametrize(
    ("c_arr", "A_sup", "A_ex"),
    [
        (3.0e5, VALVE_A, 0.0),  # charging from the supply
        (9.0e5, VALVE_A, 0.0),  # line above supply: air flows back into the supply
        (3.0e5, 0.0, VALVE_A),  # venting to the exhaust
        (4.0e5, 0.3 * VALVE_A, 0.2 * VALVE_A),  # both edges partly open (underlap)
    ],
)
def test_valve_end_node_satisfies_line_equation(c_arr, A_sup, A_ex):
    p, q_sup, q_ex = _node(c_arr, A_sup, A_ex)
    # bounds of the bracket: [c_arr / 2, max(Ps, c_arr)]
    assert 0.5 * c_arr <= p <= max(PS, c_arr)
    # each edge's flow is eq. (8) at the node pressure (line air at T)
    exp_sup = _eq8(A_sup, CF, PS, T, p) if PS >= p else -_eq8(A_sup, CF, p, T, PS)
    exp_ex = _eq8(A_ex, CF, p, T, PA) if p >= PA else -_eq8(A_ex, CF, PA, T, p)
    assert q_sup == pytest.approx(exp_sup, rel=1e-9, abs=1e-15)
    assert q_ex == pytest.approx(exp_ex, rel=1e-9, abs=1e-15)
    # the line's characteristic: p = c_arr + Z_c (q_sup - q_ex), to 1 Pa in ~5 bar
    assert p == pytest.approx(c_arr + ZC * (q_sup - q_ex), abs=1.0)


def test_valve_end_node_directions():
    p, q_sup, q_ex = _node(3.0e5, VALVE_A, 0.0)
    assert q_sup > 0.0 and q_ex == 0.0 and 3.0e5 < p < PS
    p, q_sup, q_ex = _node(9.0e5, VALVE_A, 0.0)
    assert q_sup < 0.0 and PS < p < 9.0e5
    p, q_sup, q_ex = _node(3.0e5, 0.0, VALVE_A)
    assert q_ex > 0.0 and q_sup == 0.0 and 1.5e5 < p < 3.0e5


def test_valve_end_node_exhaust_capped_at_mach_one():
    # A huge exhaust edge (1e-4 m^2) would draw more than the line can deliver:
    # at p = c_arr/2 = 1.5e5 eq. (8) gives 0.0208 kg/s > c_arr / (2 Z_c) = 6.498531e-3 kg/s.
    # The node sits at p = c_arr / 2 and the exhaust passes exactly the capped flow.
    c_arr = 3.0e5
    assert _eq8(1e-4, CF, 0.5 * c_arr, T, PA) > c_arr / (2.0 * ZC)
    p, q_sup, q_ex = _node(c_arr, 0.0, 1e-4)
    assert p == pytest.approx(0.5 * c_arr, rel=1e-12)
    assert q_sup == 0.0
    assert q_ex == pytest.approx(c_arr / (2.0 * ZC), rel=1e-12)
    assert q_ex == pytest.approx(6.498531e-3, rel=1e-6)



def test_the_nodes_psi_lam_is_the_subsonic_shape_at_b_lam():
    # by hand for air at b_lam = 0.999: 0.999^(1/1.4) = 0.9992856, 0.999^(2/7) = 0.9997142,
    # sqrt(1 - 0.9997142) = 0.0169061: psi = 0.9992856 * 0.0169061 = 0.0168940
    k = build_constants(pneusim.System())
    assert k.psi_lam == pytest.approx(0.0168940, rel=1e-5, abs=0.0)
    # and it follows the gas and the valve (a monatomic gas, b_lam = 0.99: 0.0629601)
    k = build_constants(pneusim.System().with_overrides({"gas.kappa": 5.0 / 3.0,
                                                         "valve.b_lam": 0.99}))
    assert k.psi_lam == pytest.approx(0.0629601, rel=1e-5, abs=0.0)
    assert k.psi_lam == subsonic_factor(0.99, 5.0 / 3.0)


def _brentq_node(c_arr, Zc, A_sup, A_ex, c_f, Ps, Ts, Pa, Ta, T_line, kappa, C1, C2, p_cr,
                 b_lam):
    """The root of p = c_arr + Z_c max(q_sup - q_ex, -c_arr / (2 Z_c)) by scipy's brentq, to
    the last bits, in the bracket [c_arr / 2, max(Ps, c_arr)]."""
    cap = -c_arr / (2.0 * Zc)

    def f(p):
        q = (signed_flow(A_sup, c_f, Ps, Ts, p, T_line, kappa, C1, C2, p_cr, b_lam)
             - signed_flow(A_ex, c_f, p, T_line, Pa, Ta, kappa, C1, C2, p_cr, b_lam))
        return c_arr + Zc * max(q, cap) - p

    lo, hi = 0.5 * c_arr, max(Ps, c_arr)
    if f(lo) <= 0.0:
        return lo
    if f(hi) >= 0.0:
        return hi
    return brentq(f, lo, hi, xtol=1e-9, rtol=4.0 * np.finfo(float).eps, maxiter=500)


def _random_nodes(n, seed):
    """Random valve-end nodes: air or a monatomic gas, any b_lam, supply 1.05-10 x ambient,
    arriving waves around the supply or the ambient pressure, thin to wide lines, each edge
    closed (a quarter of the cases) or open from 1e-8 to 3e-4 m^2."""
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(n):
        kappa, R_gas = (1.4, 287.0) if rng.random() < 0.8 else (5.0 / 3.0, 2077.0)
        c1, c2, p_cr = flow_constants(kappa, R_gas)
        b_lam = 0.999 if rng.random() < 0.6 else float(rng.uniform(0.61, 0.9999))
        Pa = float(rng.uniform(0.8e5, 1.2e5))
        Ps = Pa * float(rng.uniform(1.05, 10.0))
        near = Ps if rng.random() < 0.6 else Pa
        c_arr = near * float(rng.uniform(0.3, 1.3) if rng.random() < 0.7
                             else rng.uniform(0.998, 1.002))
        Zc = 10.0 ** float(rng.uniform(6.0, 8.6))
        A_sup, A_ex = (0.0 if rng.random() < 0.25 else 10.0 ** float(rng.uniform(-8.0, -3.5))
                       for _ in range(2))
        if A_sup == 0.0 and A_ex == 0.0:
            A_sup = 1e-5
        c_f = float(rng.uniform(0.5, 1.0))
        Ts, Ta, T_line = (float(t) for t in rng.uniform(250.0, 400.0, 3))
        cases.append((c_arr, Zc, A_sup, A_ex, c_f, Ps, Ts, Pa, Ta, T_line, kappa, c1, c2,
                      p_cr, b_lam))
    return cases


def _regime(A, P_1, P_2, p_cr, b_lam):
    if A <= 0.0:
        return "closed"
    r = min(P_1, P_2) / max(P_1, P_2)
    return "choked" if r <= p_cr else "subsonic" if r <= b_lam else "linear"


def test_valve_end_node_matches_brentq_on_the_cases_above():
    for c_arr, A_sup, A_ex in ((3.0e5, VALVE_A, 0.0), (9.0e5, VALVE_A, 0.0),
                               (3.0e5, 0.0, VALVE_A), (4.0e5, 0.3 * VALVE_A, 0.2 * VALVE_A),
                               (3.0e5, 0.0, 1e-4)):
        args = (c_arr, ZC, A_sup, A_ex, CF, PS, T, PA, T, T, KAPPA, C1, C2, P_CR, B_LAM)
        assert _node(c_arr, A_sup, A_ex)[0] == pytest.approx(_brentq_node(*args), rel=1e-12)


def test_valve_end_node_matches_brentq_on_random_cases():
    seen = Counter()
    for args in _random_nodes(3000, seed=7):
        c_arr, Zc, A_sup, A_ex, c_f, Ps, Ts, Pa, Ta, T_line, kappa, c1, c2, p_cr, b_lam = args
        p, q_sup, q_ex = _orifice_node(*args)
        assert p == pytest.approx(_brentq_node(*args), rel=1e-12), args
        # the flows returned are eq. (8) at the returned pressure (the exhaust edge passing
        # what the line delivers where the Mach cap holds)
        assert q_sup == signed_flow(A_sup, c_f, Ps, Ts, p, T_line, kappa, c1, c2, p_cr, b_lam)
        q_ex8 = signed_flow(A_ex, c_f, p, T_line, Pa, Ta, kappa, c1, c2, p_cr, b_lam)
        cap = -c_arr / (2.0 * Zc)
        if q_sup - q_ex8 < cap:
            assert q_ex == q_sup - cap
            seen["Mach cap"] += 1
        else:
            assert q_ex == q_ex8
        # which cases were met
        seen["supply edge closed" if A_sup == 0.0 else "exhaust edge closed" if A_ex == 0.0
             else "both edges open"] += 1
        seen["from the supply" if q_sup > 0.0 else "into the supply" if q_sup < 0.0
             else "no supply flow"] += 1
        seen["to the exhaust" if q_ex > 0.0 else "from the exhaust" if q_ex < 0.0
             else "no exhaust flow"] += 1
        seen[_regime(A_sup, Ps, p, p_cr, b_lam)] += 1
        seen[_regime(A_ex, p, Pa, p_cr, b_lam)] += 1
    for case in ("Mach cap", "supply edge closed", "exhaust edge closed", "both edges open",
                 "from the supply", "into the supply", "to the exhaust", "from the exhaust",
                 "choked", "subsonic", "linear"):
        assert seen[case] >= 30, (case, seen)


# -- one line built from these pieces ---------------------------------------------------------


def _drive_line(N, L_t, D_t, P0, q0, m_sub, n_steps):
    """Fixed-step TLM of one line: flow source q0 (from t = 0) at the valve end, matched
    termination (p - P0 = Z_c q_out) at the far end. The step is tau / m_sub, so the delay
    is an exact whole number of steps. Returns (t, q_out, p_source, Zc, c)."""
    A_t = math.pi * D_t**2 / 4.0
    c = math.sqrt(R * T)
    Zc = c / A_t
    tau = L_t / (N * c)
    dt = tau / m_sub
    # wr[n, k]: wave segment k sends rightwards from its left end at step n;
    # wl[n, k]: wave it sends leftwards from its right end.
    wr = np.full((n_steps + 1, N), P0)
    wl = np.full((n_steps + 1, N), P0)
    q_out = np.zeros(n_steps + 1)
    p_src = np.zeros(n_steps + 1)
    for n in range(n_steps + 1):
        i = n - m_sub  # the step whose waves arrive now

        def at_right(k, i=i):
            return wr[i, k] if i >= 0 else P0

        def at_left(k, i=i):
            return wl[i, k] if i >= 0 else P0

        # valve end: p = c_arr + Z_c q0; sends c_arr + 2 Z_c q0
        p_src[n] = at_left(0) + Zc * q0
        wr[n, 0] = at_left(0) + 2.0 * Zc * q0
        for k in range(N - 1):
            c_l, c_r = at_right(k), at_left(k + 1)
            j = junction_flow(c_l, c_r, Zc, N - 1, L_t, D_t, A_t, MU, R, T, RE_LAM, RE_TURB)
            wl[n, k] = c_l - 2.0 * Zc * j
            wr[n, k + 1] = c_r + 2.0 * Zc * j
        # matched far end: q_out = (c_arr - P0) / (2 Z_c), sends P0 (no reflection)
        q_out[n] = (at_right(N - 1) - P0) / (2.0 * Zc)
        wl[n, N - 1] = P0
    return np.arange(n_steps + 1) * dt, q_out, p_src, Zc, c


def _front_product(N, L_t, D_t, P0, q0, Zc):
    """Front amplitude by hand: through each junction a flow front a keeps
    1 / (1 + r / (2 Z_c)), r evaluated at the mean of the waves arriving there."""
    a = q0
    for _ in range(N - 1):
        P_mean = P0 + Zc * a  # arriving waves P0 + 2 Z_c a and P0
        a = a / (1.0 + _r_lam(L_t, D_t, P_mean, N - 1) / (2.0 * Zc))
    return a


@pytest.mark.parametrize("N", [2, 4, 8])
def test_line_front_arrives_after_L_over_c_with_junction_attenuation(N):
    # reference tube at 5 bar, a small (laminar) flow step of 1e-5 kg/s
    L_t, P0, q0, m_sub = 1.0, 5.0e5, 1.0e-5, 2
    n_front = N * m_sub
    t, q_out, _, Zc, c = _drive_line(N, L_t, D_T, P0, q0, m_sub, n_front + 2 * m_sub)
    # the front arrives at t = L_t / c = 3.4476 ms, not before
    assert t[n_front] == pytest.approx(L_t / c, rel=1e-12)
    assert t[n_front] == pytest.approx(3.4476e-3, rel=1e-4)
    assert np.all(q_out[:n_front] == 0.0)
    # its amplitude is the product of the junction factors, held until the first echo
    # (2 segment delays later)
    front = _front_product(N, L_t, D_T, P0, q0, Zc)
    assert q_out[n_front] == pytest.approx(front, rel=1e-9)
    assert np.allclose(q_out[n_front:n_front + 2 * m_sub], front, rtol=1e-9, atol=0.0)
    # close to eq. (3): exp(-36.2 * 84134.05 * 1 / (2 * 5e5 * 290.0587)) = 0.989555
    assert front / q0 == pytest.approx(0.989555, rel=2e-4)


def test_line_attenuation_tends_to_eq3_as_segments_grow():
    # a lossy line so that the difference shows: 10 m of 2 mm bore at 2 bar
    #   R_t = 32 * 1.81e-5 / 4e-6 = 144.8; exponent = 144.8 * 84134.05 * 10 / (2 * 2e5 * 290.0587)
    #   = 1.0500125; eq. (3): exp(-1.0500125) = 0.349933
    #   (1 + 1.05/(N-1))^-(N-1): N=2 0.48780, N=4 0.40644, N=8 0.37593, N=16 0.36244
    L_t, D_t, P0, q0 = 10.0, 2.0e-3, 2.0e5, 1.0e-6
    eq3 = 0.349933
    hand = {2: 0.48780, 4: 0.40644, 8: 0.37593, 16: 0.36244}
    errors = []
    for N, expected in hand.items():
        _, q_out, _, Zc, _ = _drive_line(N, L_t, D_t, P0, q0, 1, N)
        ratio = q_out[N] / q0
        # exactly the product of the junction factors (each r at its local mean pressure)
        front = _front_product(N, L_t, D_t, P0, q0, Zc)
        assert ratio == pytest.approx(front / q0, rel=1e-9)
        # and the constant-pressure hand values to rel 1e-3: the flow step raises the local
        # pressure by ~Z_c q0 = 92 Pa in 2 bar (4.6e-4), which lowers r by as much
        assert ratio == pytest.approx(expected, rel=1e-3)
        errors.append(abs(ratio - eq3))
    assert all(b < a for a, b in zip(errors, errors[1:], strict=False))
    # first-order gap exp(a^2 / (2 (N-1))) - 1 = 3.7 % at N = 16
    assert errors[-1] / eq3 < 0.04


def test_line_steady_flow_loses_nothing_and_drops_eq4():
    # after the echoes die out the far end delivers what the source feeds, and the source
    # pressure exceeds the termination's P0 + Z_c q0 by the line's steady drop R_l q0.
    # 10 m, 2 mm, 2 bar: R_l = 144.8 * 10 * 84134.05 / (2e5 * 3.1415927e-6) = 1.9390e8
    #   R_l q0 = 193.90 Pa for q0 = 1e-6 kg/s
    L_t, D_t, P0, q0, N = 10.0, 2.0e-3, 2.0e5, 1.0e-6, 6
    _, q_out, p_src, Zc, _ = _drive_line(N, L_t, D_t, P0, q0, 1, 1500)
    assert q_out[-1] == pytest.approx(q0, rel=1e-6)
    drop = p_src[-1] - (P0 + Zc * q0)
    # rel 3e-3: r is evaluated at the local pressure, up to ~290 Pa above 2 bar (0.15 %)
    assert drop == pytest.approx(193.90, rel=3e-3)


# -- heat exchange of air passing through a tube ------------------------------------------------

K_GAS, CP = 0.0257, 1004.5  # W/(m K), J/(kg K)
PR = MU * CP / K_GAS  # 1.81e-5 * 1004.5 / 0.0257 = 0.707449
PR_04 = PR**0.4  # 0.870719


def test_nusselt_laminar_turbulent_and_blend():
    from pneusim.model.tubes import nusselt

    # laminar, uniform wall temperature: 3.66
    assert nusselt(0.0, PR_04, RE_LAM, RE_TURB) == 3.66
    assert nusselt(2300.0, PR_04, RE_LAM, RE_TURB) == 3.66
    # Dittus-Boelter at Re = 1e4: 0.023 * 1e4^0.8 * 0.707449^0.4 = 0.023 * 1584.893 * 0.870719
    #   = 31.7399
    assert nusselt(1e4, PR_04, RE_LAM, RE_TURB) == pytest.approx(31.7399, rel=1e-5)
    # blend: continuous at both ends; at Re_turb 0.023 * 761.4616 * 0.870719 = 15.2494
    eps = 1e-6
    assert nusselt(RE_LAM + eps, PR_04, RE_LAM, RE_TURB) == pytest.approx(3.66, rel=1e-7)
    assert nusselt(RE_TURB - eps, PR_04, RE_LAM, RE_TURB) == pytest.approx(15.2494, rel=1e-5)
    assert nusselt(RE_TURB + eps, PR_04, RE_LAM, RE_TURB) == pytest.approx(15.2494, rel=1e-5)
    # midway (Re = 3150): (3.66 + 15.2494) / 2 = 9.4547
    assert nusselt(3150.0, PR_04, RE_LAM, RE_TURB) == pytest.approx(9.4547, rel=1e-4)


def test_exit_temperature():
    from pneusim.model.tubes import exit_temperature

    def t_out(T_in, q, L_t):
        return exit_temperature(T_in, 293.15, q, L_t, D_T, MU, CP, K_GAS, PR_04, RE_LAM,
                                RE_TURB)

    # T_w + (T_in - T_w) exp(-NTU), NTU = pi Nu k L_t / (|q| c_p)
    # laminar, q = 1e-4 kg/s (Re = 1758.6), 1 m: NTU = pi * 3.66 * 0.0257 / (1e-4 * 1004.5)
    #   = 2.941807 -> exp(-NTU) = 0.0527703 -> 293.15 + 56.85 * 0.0527703 = 296.1500 K
    assert t_out(350.0, 1e-4, 1.0) == pytest.approx(296.1500, rel=1e-6)
    # the direction of the flow does not matter
    assert t_out(350.0, -1e-4, 1.0) == pytest.approx(296.1500, rel=1e-6)
    # turbulent, q = 2e-3 kg/s (Re = 35172.4, Nu = 0.023 * 4334.72 * 0.870719 = 86.8095):
    #   NTU = pi * 86.8095 * 0.0257 / (2e-3 * 1004.5) = 3.488754 -> 0.0305389 -> 294.8861 K
    assert t_out(350.0, 2e-3, 1.0) == pytest.approx(294.8861, rel=1e-6)
    #   and a 5 cm tube: NTU = 0.1744377 -> 0.839929 -> 340.9000 K
    assert t_out(350.0, 2e-3, 0.05) == pytest.approx(340.9000, rel=1e-6)
    # no tube: the air passes unchanged; a very long one delivers it at the wall temperature
    assert t_out(350.0, 2e-3, 0.0) == pytest.approx(350.0, rel=1e-15)
    assert t_out(350.0, 1e-4, 50.0) == pytest.approx(293.15, rel=1e-12)
    # air already at the wall temperature stays there; no flow: wall temperature
    assert t_out(293.15, 2e-3, 1.0) == pytest.approx(293.15, rel=1e-15)
    assert t_out(350.0, 0.0, 1.0) == 293.15


# -- wave history -------------------------------------------------------------------------------


def _one(x: float) -> np.ndarray:
    return np.array([x])


def test_wave_history_is_the_cubic_hermite_interpolant():
    # Any cubic that is monotone between the stored times is reproduced exactly from its
    # values and slopes at uneven times, and a history of two waves keeps them apart.
    def w(t):
        return 2.0 + 3.0 * t - 1.5 * t**2 + 0.7 * t**3

    def dw(t):
        return 3.0 - 3.0 * t + 2.1 * t**2  # > 0 everywhere

    times = [0.0, 0.3, 1.0, 1.1, 2.5]
    h = WaveHistory(0.0, np.array([w(0.0), 5.0]))
    h.restart(np.array([dw(0.0), 0.0]))
    for t in times[1:]:
        h.append(t, np.array([w(t), 5.0]), np.array([dw(t), 0.0]))
    for t in np.linspace(0.0, 2.5, 37):
        assert h.at(t, 0) == pytest.approx(w(t), rel=1e-13, abs=1e-13)
        assert h.at(t, 1) == pytest.approx(5.0, rel=1e-15)
    # by hand, on (0.3, 1.0) at s = 0.5: the mean of the ends plus dt/8 (w'0 - w'1)
    s_mid = 0.5 * (w(0.3) + w(1.0)) + 0.7 / 8.0 * (dw(0.3) - dw(1.0))
    assert h.at(0.65, 0) == pytest.approx(s_mid, rel=1e-14)
    assert h.t_last == 2.5


def test_wave_history_error_is_fourth_order():
    # A sine sampled every dt with its slopes, where it rises: the largest error falls 16
    # times for each halving of dt (a linear history's would fall 4 times), below
    # dt^4 / 384 (the bound of the cubic Hermite interpolant, max |sin''''| = 1).
    def worst(dt):
        ts = np.arange(0.0, 1.4 + dt / 2, dt)
        h = WaveHistory(0.0, _one(0.0))
        h.restart(_one(1.0))
        for t in ts[1:]:
            h.append(float(t), _one(math.sin(t)), _one(math.cos(t)))
        fine = np.linspace(0.0, ts[-1], 4001)
        return max(abs(h.at(float(t), 0) - math.sin(t)) for t in fine)

    e1, e2 = worst(0.2), worst(0.1)
    assert e1 <= 0.2**4 / 384.0
    assert e2 <= 0.1**4 / 384.0
    assert 14.0 < e1 / e2 < 18.0


def test_wave_history_keeps_the_slopes_on_either_side_of_a_switch():
    # w = |t - 1|: the slope -1 before the switch at t = 1, +1 after it; both intervals are
    # straight lines, read exactly.
    h = WaveHistory(0.0, _one(1.0))
    h.restart(_one(-1.0))
    h.append(1.0, _one(0.0), _one(-1.0))
    h.restart(_one(1.0))
    h.append(2.0, _one(1.0), _one(1.0))
    for t in (0.25, 0.5, 0.9, 1.0, 1.1, 1.5, 1.75):
        assert h.at(t, 0) == pytest.approx(abs(t - 1.0), rel=1e-14, abs=1e-15)


def test_wave_history_is_monotone_between_its_times():
    # Slopes against the change, or far too steep, are limited (Fritsch-Carlson): the
    # wave stays between its values at the interval's ends, and a wave at rest stays put
    # whatever slopes were stored (a stiff chamber's can be huge).
    h = WaveHistory(0.0, _one(1e5))
    h.restart(_one(-5e8))
    h.append(1e-3, _one(2e5), _one(9e9))
    h.append(2e-3, _one(2e5), _one(-3e9))
    h.append(3e-3, _one(1e5), _one(4e7))
    fine = np.linspace(0.0, 3e-3, 301)
    got = np.array([h.at(float(t), 0) for t in fine])
    assert got.min() >= 1e5 and got.max() <= 2e5 * (1.0 + 1e-15)  # (rounding)
    assert np.all(np.diff(got[:101]) >= -1e-9) and np.all(np.diff(got[200:]) <= 1e-9)
    assert got[100:201] == pytest.approx(2e5, rel=1e-15)
    # a sine across its crest: the interval holding the crest is read as flat as a linear
    # history, no higher than the values at its ends
    ts = np.arange(0.0, 3.01, 0.25)
    s = WaveHistory(0.0, _one(0.0))
    s.restart(_one(1.0))
    for t in ts[1:]:
        s.append(float(t), _one(math.sin(t)), _one(math.cos(t)))
    crest = [s.at(float(t), 0) for t in np.linspace(1.5, 1.75, 11)]
    assert max(crest) <= max(math.sin(1.5), math.sin(1.75))


def test_wave_history_before_start_is_rest_value():
    h = WaveHistory(0.2, np.array([5e5]))
    h.restart(_one(1e6))
    h.append(0.3, np.array([6e5]), _one(1e6))
    assert h.at(0.0, 0) == 5e5
    assert h.at(-1.0, 0) == 5e5
    assert h.at(0.2, 0) == 5e5


def test_wave_history_refuses_the_future():
    h = WaveHistory(0.0, np.array([1.0]))
    h.append(1.0, np.array([2.0]), _one(0.0))
    with pytest.raises(RuntimeError, match="transport delay"):
        h.at(1.001, 0)
    with pytest.raises(ValueError, match="precedes"):
        h.append(0.5, np.array([0.0]), _one(0.0))


def test_wave_history_same_time_replaces_and_grows():
    h = WaveHistory(0.0, np.array([0.0]), capacity=2)
    h.restart(_one(10.0))
    h.append(1.0, np.array([1.0]), _one(10.0))
    h.append(1.0, np.array([10.0]), _one(10.0))  # replaces
    assert h.at(1.0, 0) == 10.0
    for k in range(2, 10):  # beyond the initial capacity
        h.append(float(k), np.array([10.0 * k]), _one(10.0))
    assert h.t_last == 9.0
    assert h.at(8.5, 0) == pytest.approx(85.0)
    assert h.at(0.5, 0) == pytest.approx(5.0)


def test_wave_slopes_at_the_chamber_end_are_twice_the_chamber_pressure_rate():
    # With the arriving wave steady (the line held 1 bar above the chambers before t = 0),
    # the chamber end sends w = 2 P1 - c_arr (p = c_arr + Z_c q, w = p + Z_c q, p = P1), so
    # its slope is 2 dP1/dt, forwards and backwards alike, while the line fills chamber 1.
    import pneusim
    from pneusim.engines.setup import set_up
    from pneusim.model import assembly
    from pneusim.model.layout import NO, NY

    st = set_up(pneusim.System(), pneusim.reference_task(False), pneusim.SolverOptions())
    k, y, d = st.k, st.y0.copy(), st.d0.copy()
    hist = WaveHistory(0.0, st.w0 + 1e5)
    n = st.w0.size
    f, out = np.empty(NY), np.empty(NO)
    assembly.evaluate(0.0, y, k, d, hist.t, hist.w, hist.n, f, out)
    w = np.zeros(2 * n)
    assembly.emitted_waves(0.0, k, hist.t, hist.w, hist.n, out, w)
    P1 = assembly.chamber_states(y, k)[0]
    assert w[2 * k.n_seg - 1] == pytest.approx(2.0 * P1 - (st.w0[2 * k.n_seg - 1] + 1e5),
                                                abs=1e-10 * P1)
    eps = 1e-9
    dP1 = (assembly.chamber_states(y + eps * f, k)[0]
           - assembly.chamber_states(y - eps * f, k)[0]) / (2.0 * eps)
    assert dP1 > 1e5  # the line fills the chamber
    for delta in (1e-9, -1e-9):
        # the difference both engines take: from (t + dt, y + dt f)
        yp, wp = np.empty(NY), np.empty(n)
        dt = assembly.slope_point(0.0, y, f, delta, yp)
        assert dt == delta and np.array_equal(yp, y + dt * f)
        assembly.evaluate(dt, yp, k, d, hist.t, hist.w, hist.n, np.empty(NY), out)
        assembly.emitted_waves(dt, k, hist.t, hist.w, hist.n, out, wp)
        assembly.difference_slopes(w, wp, dt)
        assert w[n + 2 * k.n_seg - 1] == pytest.approx(2.0 * dP1, rel=1e-5)
        # the junctions' waves read the history alone: steady
        assert w[n + k.n_seg - 1] == 0.0


def test_the_compiled_history_keeps_both_slopes_where_the_piston_hits_its_stop():
    # Only a switch's row holds two slopes; where the piston stops dead, the chamber end's
    # wave turns at once (its slope 2 dP/dt jumps with the volume's rate), and that row's
    # two slopes differ by a large part of the largest slope in the history.
    import pneusim
    from pneusim.engines import integrate
    from pneusim.engines.compiled import J_HN
    from pneusim.model.tubes import HISTORY_BLOCKS
    from pneusim.scenario import Scenario, Step

    task = Scenario("extend", (Step("extend", valve=1.0, duration=0.3),),
                    pneusim.reference_task(False).initial)
    run = integrate(pneusim.System(), task, pneusim.SolverOptions(), record=False)
    hn = int(run.iv[J_HN])
    n = run.hw.shape[1] // HISTORY_BLOCKS
    assert hn == run.n_steps + 1  # one row a step after the first: nothing trimmed yet
    rows, times = run.hw[:hn], run.ht[:hn]
    jump = np.max(np.abs(rows[:, n:2 * n] - rows[:, 2 * n:3 * n]), axis=1)
    assert 0 < np.count_nonzero(jump) <= run.n_events + 1  # switches and the start only
    stop = pneusim.simulate(pneusim.System(), task).timeseries
    t_stop = stop.t[stop.x >= 0.1 - 1e-9].iloc[0]  # the first row at the stop (L = 0.2 m)
    i = int(np.argmax(jump))
    assert jump[i] > 0.3 * np.max(np.abs(rows[:, n:2 * n]))
    assert t_stop - 1e-3 <= times[i] <= t_stop


def test_history_misfit_by_hand():
    # One wave, from 1e5 Pa to 1.02e5 Pa over 1 ms with zero slopes at both ends: the
    # cubic at the middle is the mean, 1.01e5 Pa. A stage that sent 40 Pa more misses it by
    # 40 / (rtol (30 Ps + |w_s|)) = 40 / (1e-6 (30 * 6e5 + 101040)) tolerances.
    last = np.zeros(HISTORY_BLOCKS)
    last[0] = 1e5
    w = np.array([1.02e5, 0.0])
    got = history_misfit(last, w, 1, 1e-3, 0.5, np.array([1.01e5 + 40.0]), 30.0, 1e-6, 6e5)
    assert got == pytest.approx(40.0 / (1e-6 * (30.0 * 6e5 + 101040.0)), rel=1e-12)
    # a straight wave with its true slopes at both ends is met exactly anywhere
    last[2] = 2e7  # the slope after the row, Pa/s
    w = np.array([1.2e5, 2e7])
    for s in (0.2, 0.5, 0.8):
        assert history_misfit(last, w, 1, 1e-3, s, np.array([1e5 + 2e4 * s]), 30.0, 1e-6,
                              6e5) < 1e-9
    # the limiter is the history's own: a slope against the change counts as none, so the
    # stage that follows that slope is missed by what the limited cubic says (the mean of
    # the ends, both tangents zero)
    last[2] = -2e7
    w = np.array([1.2e5, 0.0])
    got = history_misfit(last, w, 1, 1e-3, 0.5, np.array([1.1e5 - 500.0]), 30.0, 1e-6, 6e5)
    assert got == pytest.approx(500.0 / (1e-6 * (18.0e6 + 1.1e5 - 500.0)), rel=1e-12)


def _ringing_error(task, tight, options):
    """Largest difference of the recorded P1 from a tight run's in the retracted dwell, Pa."""
    import pneusim

    run = pneusim.simulate(pneusim.System(), task, options).timeseries
    t = run.t.to_numpy()
    dwell = (t > 0.85) & (t < 1.3)
    assert dwell.sum() > 400
    return np.abs(run.P1.to_numpy()[dwell] - np.interp(
        t[dwell], tight.t.to_numpy(), tight.P1.to_numpy())).max()


def test_the_tubes_ringing_in_a_dwell_is_held_to_the_tolerance():
    # After the retraction the cap chamber and its tube ring about 1 kPa either side of
    # ambient, with fronts that the steps at the delay's bound would not resolve: the
    # chamber's step error stays within its tolerance while the history's cubic smears the
    # fronts, which no error estimate sees, and the recorded P1 was 650 Pa off a tight run
    # at rtol 1e-6. The history's misfit to the stages' waves is held to the chamber's
    # tolerance now: 141 Pa at rtol 1e-6, 19 Pa at 1e-7 (docs/model.md, the tubes).
    import pneusim

    task = pneusim.reference_task(False)
    tight = pneusim.simulate(pneusim.System(), task,
                             pneusim.SolverOptions(rtol=1e-9, scheme="esdirk4")).timeseries
    off = {rtol: _ringing_error(task, tight, pneusim.SolverOptions(rtol=rtol))
           for rtol in (1e-6, 1e-7)}
    assert off[1e-6] < 250.0 and off[1e-7] < 40.0, off


def test_the_misfit_rules_by_hand():
    # A misfit of e tolerances scales the step by 0.9 e^(-1/4) (the cubic's error is of
    # fourth order), between 0.2 and 5; it rejects a step only when over one tolerance
    # and while the step is longer than 1/64 of a segment's delay.
    from pneusim.engines import rules

    assert rules.misfit_factor(16.0) == pytest.approx(0.45, rel=1e-12)
    assert rules.misfit_factor(0.0) == 5.0
    assert rules.misfit_factor(1e-6) == 5.0
    assert rules.misfit_factor(1e6) == 0.2
    tau = 1e-3
    assert rules.misfit_rejects(2.0, 0.5 * tau, tau)
    assert not rules.misfit_rejects(0.99, tau, tau)
    assert not rules.misfit_rejects(2.0, tau / 100.0, tau)
