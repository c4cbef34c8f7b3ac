"""Eq. (8)-(9): orifice flow constants and mass flow, against hand-computed values.

Every expected number below is computed from the printed formula (by hand / calculator),
never from the code under test. Reference gas: air, kappa = 1.4, R = 287 J/(kg K).
"""

import math

import pytest

from pneusim.orifice import flow_constants, mass_flow, signed_flow, subsonic_factor

KAPPA = 1.4
R_AIR = 287.0
# Seed's eq. (9) constants for air, computed by hand:
#   C1 = sqrt(1.4/287 * (2/2.4)^6) = sqrt(0.00487805 * 0.33489798) = 0.0404184 s K^0.5/m
#   C2 = sqrt(2*1.4 / (287*0.4)) = sqrt(2.8/114.8) = sqrt(0.0243902) = 0.1561738
#   p_cr = (2/2.4)^3.5 = 0.5282818
C1 = 0.0404184199
C2 = 0.1561737619
P_CR = 0.5282817877
B_LAM = 0.999

# ISO 8778 normal conditions: 20 C, 100 kPa. rho_n = 1e5 / (287 * 293.15) = 1.1885794 kg/m^3
RHO_N = 1.1885794


def _lpm(m_dot):
    """kg/s -> normal litres per minute (ISO 8778)."""
    return m_dot / RHO_N * 60000.0


def test_flow_constants_air_match_seed_digits():
    c1, c2, pcr = flow_constants(KAPPA, R_AIR)
    # The seed prints 0.040418, 0.156174, 0.528: agree to the digits printed.
    assert round(c1, 6) == 0.040418
    assert round(c2, 6) == 0.156174
    assert round(pcr, 3) == 0.528
    # and to the hand values above (rel 1e-9: only float rounding separates them)
    assert c1 == pytest.approx(C1, rel=1e-9)
    assert c2 == pytest.approx(C2, rel=1e-9)
    assert pcr == pytest.approx(P_CR, rel=1e-9)


def test_flow_constants_monatomic_gas():
    # Helium-like gas, kappa = 5/3, R = 2077 J/(kg K). By hand:
    #   2/(kappa+1) = 2/(8/3) = 3/4; (kappa+1)/(kappa-1) = (8/3)/(2/3) = 4; kappa/(kappa-1) = 5/2
    #   C1 = sqrt(5/3 / 2077 * (3/4)^4) = sqrt(0.52734375 / 2077) = sqrt(2.538969e-4) = 0.0159341
    #   C2 = sqrt(2*(5/3) / (2077*(2/3))) = sqrt(5 / 2077) = sqrt(2.407318e-3) = 0.0490644
    #   p_cr = (3/4)^2.5 = (9/16) * sqrt(3)/2 = 9 sqrt(3) / 32 = 0.4871393
    c1, c2, pcr = flow_constants(5.0 / 3.0, 2077.0)
    assert c1 == pytest.approx(math.sqrt(0.52734375 / 2077.0), rel=1e-12)
    assert c1 == pytest.approx(0.0159341, rel=1e-5)
    assert c2 == pytest.approx(math.sqrt(5.0 / 2077.0), rel=1e-12)
    assert c2 == pytest.approx(0.0490644, rel=1e-5)
    assert pcr == pytest.approx(9.0 * math.sqrt(3.0) / 32.0, rel=1e-12)
    assert pcr == pytest.approx(0.4871393, rel=1e-6)


def test_subsonic_factor_hand_values():
    # psi(r) = r^(1/1.4) sqrt(1 - r^(0.4/1.4)); by hand:
    #   r = 0.6:  0.6^0.714286 = 0.694283, 0.6^0.285714 = 0.864201 -> 0.694283*sqrt(0.135799)
    #             = 0.694283 * 0.368509 = 0.255850
    #   r = 6/7:  0.895738 * sqrt(1 - 0.956913) = 0.895738 * 0.207575 = 0.185932
    #   r = 1:    0;  r = 0: 0
    assert subsonic_factor(0.6, KAPPA) == pytest.approx(0.255850, rel=1e-4)
    assert subsonic_factor(6.0 / 7.0, KAPPA) == pytest.approx(0.185932, rel=1e-4)
    assert subsonic_factor(1.0, KAPPA) == 0.0
    assert subsonic_factor(0.0, KAPPA) == 0.0


def test_branches_meet_at_critical_ratio():
    # Continuity of eq. (8) at p_cr is a property of eq. (9): C1 = C2 * psi(p_cr).
    # psi(0.5282818) = 0.5282818^0.714286 * sqrt(1 - 0.5282818^0.285714)
    #               = 0.633938 * sqrt(1 - 0.833333) = 0.633938 * 0.408248 = 0.258804
    # and C1 / C2 = 0.0404184 / 0.1561738 = 0.258804.
    assert C2 * subsonic_factor(P_CR, KAPPA) == pytest.approx(C1, rel=1e-9)
    # the same for the monatomic gas: C1/C2 = sqrt(0.52734375/5) = 0.324760
    c1, c2, pcr = flow_constants(5.0 / 3.0, 2077.0)
    assert c2 * subsonic_factor(pcr, 5.0 / 3.0) == pytest.approx(c1, rel=1e-9)
    # and the function's two branches meet there (values just either side of p_cr)
    Pu = 6.0e5
    below = mass_flow(1e-5, 1.0, Pu, 300.0, Pu * (P_CR - 1e-9), KAPPA, C1, C2, P_CR, B_LAM)
    above = mass_flow(1e-5, 1.0, Pu, 300.0, Pu * (P_CR + 1e-9), KAPPA, C1, C2, P_CR, B_LAM)
    assert above == pytest.approx(below, rel=1e-7)


def test_choked_flow_hand_value():
    # A = 1e-5 m^2, c_f = 1, P_u = 6 bar abs, T = 300 K, P_d = 1 bar (r = 0.167 < p_cr):
    #   m = c_f A C1 P_u / sqrt(T) = 1e-5 * 0.0404184 * 6e5 / 17.320508 = 0.01400135 kg/s
    for Pd in (0.0, 1.0e5, 3.0e5, 6.0e5 * P_CR):
        m = mass_flow(1e-5, 1.0, 6.0e5, 300.0, Pd, KAPPA, C1, C2, P_CR, B_LAM)
        assert m == pytest.approx(0.01400135, rel=1e-6)
    # c_f scales linearly: c_f = 0.62 -> 0.00868084
    m = mass_flow(1e-5, 0.62, 6.0e5, 300.0, 1.0e5, KAPPA, C1, C2, P_CR, B_LAM)
    assert m == pytest.approx(0.00868084, rel=1e-6)


@pytest.mark.parametrize(
    ("r", "expected"),
    [
        # m = 1e-5 * 6e5 / 17.320508 * 0.1561738 * psi(r) = 0.0541002 * psi(r)
        (0.6, 0.0541002 * 0.255850),   # = 0.0138415 kg/s
        (0.8, 0.0541002 * 0.211910),   # psi(0.8) = 0.852665*sqrt(1-0.938235)=0.211910
        (0.95, 0.0541002 * 0.116277),  # psi(0.95) = 0.964025*sqrt(1-0.985452)=0.116277
    ],
)
def test_subsonic_flow_hand_values(r, expected):
    m = mass_flow(1e-5, 1.0, 6.0e5, 300.0, 6.0e5 * r, KAPPA, C1, C2, P_CR, B_LAM)
    # rel 2e-4: the hand values carry 6 significant digits
    assert m == pytest.approx(expected, rel=2e-4)


def test_zero_flow_at_equal_pressure_and_reverse_and_zero_area():
    args = (KAPPA, C1, C2, P_CR, B_LAM)
    assert mass_flow(1e-5, 0.62, 5e5, 293.15, 5e5, *args) == 0.0
    assert mass_flow(1e-5, 0.62, 5e5, 293.15, 6e5, *args) == 0.0  # downstream higher
    assert mass_flow(0.0, 0.62, 7e5, 293.15, 1e5, *args) == 0.0
    assert signed_flow(1e-5, 0.62, 5e5, 293.15, 5e5, 350.0, *args) == 0.0


def test_linear_region_above_b_lam():
    # Above r = b_lam the flow is the straight line from m(b_lam) to 0 at r = 1.
    # With b_lam = 0.99, P_u = 6e5, T = 300, A = 1e-5, c_f = 1:
    #   psi(0.99) = 0.99^0.714286 * sqrt(1 - 0.99^0.285714) = 0.992847 * sqrt(0.00286741)
    #            = 0.992847 * 0.0535482 = 0.0531651
    #   m(b_lam) = 0.0541002 * 0.0531651 = 0.00287624 kg/s
    b_lam = 0.99
    args = (KAPPA, C1, C2, P_CR, b_lam)
    Pu = 6.0e5
    m_b = mass_flow(1e-5, 1.0, Pu, 300.0, Pu * b_lam, *args)
    assert m_b == pytest.approx(0.00287624, rel=2e-4)
    # continuous at b_lam from both sides
    just_above = mass_flow(1e-5, 1.0, Pu, 300.0, Pu * (b_lam + 1e-10), *args)
    assert just_above == pytest.approx(m_b, rel=1e-6)
    # linear: at r = 0.995 (half way) exactly half, at 0.9975 a quarter
    half = mass_flow(1e-5, 1.0, Pu, 300.0, Pu * 0.995, *args)
    quarter = mass_flow(1e-5, 1.0, Pu, 300.0, Pu * 0.9975, *args)
    assert half == pytest.approx(0.5 * m_b, rel=1e-9)
    assert quarter == pytest.approx(0.25 * m_b, rel=1e-9)
    # below b_lam the true subsonic branch is used (psi(0.985) = 0.0649372 by hand:
    # 0.985^0.714286 = 0.989263, 1 - 0.985^0.285714 = 0.00430887, sqrt = 0.0656420)
    m = mass_flow(1e-5, 1.0, Pu, 300.0, Pu * 0.985, *args)
    assert m == pytest.approx(0.0541002 * 0.989263 * 0.0656420, rel=2e-4)
    # and the linear region lies below the (steeper) subsonic curve it replaces
    assert half < 0.0541002 * subsonic_factor(0.995, KAPPA)


def test_signed_flow_antisymmetric_and_uses_upstream_temperature():
    args = (KAPPA, C1, C2, P_CR, B_LAM)
    A, cf = 1e-5, 1.0
    # a -> b, a upstream at 300 K: 0.0541002 * psi(0.8) = 0.0114644 kg/s
    fwd = signed_flow(A, cf, 6e5, 300.0, 4.8e5, 450.0, *args)
    assert fwd == pytest.approx(0.0541002 * 0.211910, rel=2e-4)
    # swap sides (and temperatures): same magnitude, opposite sign
    rev = signed_flow(A, cf, 4.8e5, 450.0, 6e5, 300.0, *args)
    assert rev == pytest.approx(-fwd, rel=1e-12)
    # b upstream at 450 K instead: flow scales with 1/sqrt(T_upstream):
    #   sqrt(300/450) = 0.8164966
    rev_hot = signed_flow(A, cf, 4.8e5, 300.0, 6e5, 450.0, *args)
    assert rev_hot == pytest.approx(-fwd * math.sqrt(300.0 / 450.0), rel=1e-12)
    # the downstream temperature does not matter
    assert signed_flow(A, cf, 6e5, 300.0, 4.8e5, 200.0, *args) == pytest.approx(fwd, rel=1e-15)


def test_reference_valve_passes_about_700_normal_lpm():
    # Fully open 5/3 valve: A = 6 pi (1 mm)^2 = 1.8849556e-5 m^2, c_f = 0.62,
    # 7 bar -> 6 bar absolute, 293.15 K (REFERENCE_SYSTEM.md). By hand:
    #   c_f A = 1.1686725e-5 m^2;  c_f A P_u / sqrt(T) = 1.1686725e-5 * 7e5 / 17.121624 = 0.477800
    #   r = 6/7 = 0.857143, psi(r) = 0.185932
    #   m = 0.477800 * 0.1561738 * 0.185932 = 0.0138742 kg/s
    #   Q_n = 0.0138742 / 1.1885794 * 60000 = 700.4 normal l/min
    A = 6.0 * math.pi * 1.0e-3**2
    m = mass_flow(A, 0.62, 7.0e5, 293.15, 6.0e5, KAPPA, C1, C2, P_CR, B_LAM)
    assert m == pytest.approx(0.0138742, rel=2e-4)
    assert _lpm(m) == pytest.approx(700.0, rel=0.01)


def test_reference_bridge_passes_about_200_normal_lpm():
    # Bridge: D_b = 2.5 mm, A_b = pi (1.25 mm)^2 = 4.9087385e-6 m^2, c_f = 0.7:
    #   c_f A_b = 3.4361170e-6;  m = 3.4361170e-6 * 7e5 / 17.121624 * 0.1561738 * 0.185932
    #         = 0.140483 * 0.0290379 = 0.00407929 kg/s  ->  205.9 normal l/min
    A = math.pi * 1.25e-3**2
    m = mass_flow(A, 0.7, 7.0e5, 293.15, 6.0e5, KAPPA, C1, C2, P_CR, B_LAM)
    assert m == pytest.approx(0.00407929, rel=2e-4)
    assert _lpm(m) == pytest.approx(205.9, rel=0.01)
    # "about 200 l/min" of REFERENCE_SYSTEM.md: within 5 %
    assert _lpm(m) == pytest.approx(200.0, rel=0.05)
