"""Eq. (8)-(9): orifice flow constants and mass flow, against hand-computed values.

Every expected number below is computed from the printed formula (by hand / calculator),
never from the code under test. Reference gas: air, kappa = 1.4, R = 287 J/(kg K).
"""

import math

import pytest

from pneusim.model.orifice import (
    flow_constants,
    mass_flow,
    mass_flow_gradient,
    signed_flow,
    signed_flow_gradient,
    subsonic_factor,
)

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



# -- slopes of eq. (8): mass_flow_gradient, signed_flow_gradient ------------------------------


def _grad(b_lam=B_LAM):
    """Gas arguments of the slope functions: (kappa, C1, C2, p_cr, b_lam, psi_lam)."""
    return (KAPPA, C1, C2, P_CR, b_lam, subsonic_factor(b_lam, KAPPA))


def test_mass_flow_gradient_hand_values():
    # A = 1e-5 m^2, c_f = 1, P_u = 6 bar, T_u = 300 K: K = c_f A / sqrt(T) = 5.7735027e-7
    #   K C1 = 2.3335586e-8, K C2 = 9.0166963e-8 (kg/s per Pa)
    g = _grad()
    Pu = 6.0e5
    # choked (r = 0.3): m = K C1 P_u, dm/dP_u = K C1 = 0.01400135 / 6e5, dm/dP_d = 0
    m, dmu, dmd = mass_flow_gradient(1e-5, 1.0, Pu, 300.0, 0.3 * Pu, *g)
    assert m == pytest.approx(0.01400135, rel=1e-6)
    assert dmu == pytest.approx(2.3335586e-8, rel=1e-7)
    assert dmd == 0.0
    # subsonic, r = 0.8: differentiating psi = r^(1/k) (1 - r^((k-1)/k))^(1/2) term by term,
    #   psi' = r^(1/k - 1) sqrt(1 - a) / k - (k - 1) / (2 k sqrt(1 - a)),  a = r^((k-1)/k)
    #   a = 0.9382346, sqrt(1 - a) = 0.2485265, r^(1/k - 1) = 0.8^(-2/7) = 1.0658316
    #   psi' = 1.0658316 * 0.2485265 / 1.4 - 0.4 / (2.8 * 0.2485265)
    #        = 0.1892053 - 0.5748164 = -0.3856111
    #   psi(0.8) = 0.2119099;  psi - r psi' = 0.2119099 + 0.8 * 0.3856111 = 0.5203989
    #   dm/dP_d = K C2 psi' = -3.476938e-8;  dm/dP_u = K C2 (psi - r psi') = 4.692278e-8
    m, dmu, dmd = mass_flow_gradient(1e-5, 1.0, Pu, 300.0, 0.8 * Pu, *g)
    assert m == pytest.approx(0.0541002 * 0.211910, rel=2e-4)
    assert dmd == pytest.approx(-3.476938e-8, rel=1e-6)
    assert dmu == pytest.approx(4.692278e-8, rel=1e-6)
    # linear region (b_lam = 0.99, r = 0.995): m(b_lam) = 0.00287624 kg/s (see above), and the
    #   straight line to zero at r = 1 has dm/dP_u = -dm/dP_d = m(b_lam) / (P_u (1 - b_lam))
    #   = 0.00287624 / (6e5 * 0.01) = 4.79373e-7
    g99 = _grad(0.99)
    m, dmu, dmd = mass_flow_gradient(1e-5, 1.0, Pu, 300.0, 0.995 * Pu, *g99)
    assert m == pytest.approx(0.5 * 0.00287624, rel=2e-4)
    assert dmu == pytest.approx(4.79373e-7, rel=2e-4)
    assert dmd == -dmu
    # at equal pressures no flow, and the slopes of the linear region (the side r < 1)
    assert mass_flow_gradient(1e-5, 1.0, Pu, 300.0, Pu, *g99) == (0.0, dmu, dmd)
    # no flow: downstream higher, no area, no upstream pressure
    assert mass_flow_gradient(1e-5, 1.0, Pu, 300.0, 1.01 * Pu, *g) == (0.0, 0.0, 0.0)
    assert mass_flow_gradient(0.0, 1.0, Pu, 300.0, 0.5 * Pu, *g) == (0.0, 0.0, 0.0)
    assert mass_flow_gradient(1e-5, 1.0, 0.0, 300.0, 0.0, *g) == (0.0, 0.0, 0.0)


def test_subsonic_slope_vanishes_at_the_critical_ratio():
    # psi'(p_cr) = 0: at a = 2 / (k + 1) the numerator 1 - (k + 1) / 2 a vanishes, so the
    # slopes meet the choked ones (dm/dP_d = 0, dm/dP_u = K C1) at r = p_cr.
    Pu = 6.0e5
    _, dmu, dmd = mass_flow_gradient(1e-5, 1.0, Pu, 300.0, Pu * (P_CR + 1e-9), *_grad())
    assert dmd == pytest.approx(0.0, abs=1e-14)
    assert dmu == pytest.approx(2.3335586e-8, rel=1e-6)


REGIONS = [
    # (P_u, P_d, b_lam): choked, subsonic (several ratios), linear region
    (6.0e5, 1.0e5, B_LAM),
    (6.0e5, 3.5e5, B_LAM),
    (6.0e5, 4.8e5, B_LAM),
    (6.0e5, 5.9e5, B_LAM),
    (6.0e5, 5.99e5, B_LAM),
    (7.0e5, 6.9965e5, B_LAM),
    (3.0e5, 2.95e5, 0.97),
]


@pytest.mark.parametrize(("Pu", "Pd", "b_lam"), REGIONS)
def test_mass_flow_gradient_matches_finite_differences(Pu, Pd, b_lam):
    args = (KAPPA, C1, C2, P_CR, b_lam)
    A, cf, T = 1.3e-5, 0.62, 310.0
    m, dmu, dmd = mass_flow_gradient(A, cf, Pu, T, Pd, *_grad(b_lam))
    # the value is mass_flow's, to the last bit
    assert m == mass_flow(A, cf, Pu, T, Pd, *args)
    h = 1e-3  # Pa; central differences, O(h^2)
    fd_u = (mass_flow(A, cf, Pu + h, T, Pd, *args) - mass_flow(A, cf, Pu - h, T, Pd, *args)) / (
        2 * h)
    fd_d = (mass_flow(A, cf, Pu, T, Pd + h, *args) - mass_flow(A, cf, Pu, T, Pd - h, *args)) / (
        2 * h)
    assert dmu == pytest.approx(fd_u, rel=1e-6)
    assert dmd == pytest.approx(fd_d, rel=1e-6, abs=1e-18)
    # eq. (8) is homogeneous of degree one in (P_u, P_d): P_u dm/dP_u + P_d dm/dP_d = m
    assert Pu * dmu + Pd * dmd == pytest.approx(m, rel=1e-12)


@pytest.mark.parametrize(("Pa", "Pb"), [(6.0e5, 4.8e5), (4.8e5, 6.0e5), (2.0e5, 6.0e5),
                                        (6.0e5, 5.999e5), (5.999e5, 6.0e5)])
def test_signed_flow_gradient_matches_finite_differences(Pa, Pb):
    args = (KAPPA, C1, C2, P_CR, B_LAM)
    A, cf, Ta, Tb = 1e-5, 0.62, 300.0, 450.0
    q, dqa, dqb = signed_flow_gradient(A, cf, Pa, Ta, Pb, Tb, *_grad())
    assert q == signed_flow(A, cf, Pa, Ta, Pb, Tb, *args)
    h = 1e-3
    fd_a = (signed_flow(A, cf, Pa + h, Ta, Pb, Tb, *args)
            - signed_flow(A, cf, Pa - h, Ta, Pb, Tb, *args)) / (2 * h)
    fd_b = (signed_flow(A, cf, Pa, Ta, Pb + h, Tb, *args)
            - signed_flow(A, cf, Pa, Ta, Pb - h, Tb, *args)) / (2 * h)
    assert dqa == pytest.approx(fd_a, rel=1e-6, abs=1e-18)
    assert dqb == pytest.approx(fd_b, rel=1e-6, abs=1e-18)
    # more pressure on side a pushes more from a to b
    assert dqa >= 0.0 >= dqb


def test_signed_flow_gradient_reverse_is_the_mirror_image():
    # b upstream: q(a, b) = -m(b, a), so dq/dP_a = -dm/dP_d and dq/dP_b = -dm/dP_u
    g = _grad()
    m, dmu, dmd = mass_flow_gradient(1e-5, 0.62, 6e5, 450.0, 4.8e5, *g)
    assert signed_flow_gradient(1e-5, 0.62, 4.8e5, 300.0, 6e5, 450.0, *g) == (-m, -dmd, -dmu)
    # equal pressures: no flow, slopes of the flow from a to b (upstream temperature T_a)
    _, dmu_a, dmd_a = mass_flow_gradient(1e-5, 0.62, 6e5, 300.0, 6e5, *g)
    assert signed_flow_gradient(1e-5, 0.62, 6e5, 300.0, 6e5, 450.0, *g) == (0.0, dmu_a, dmd_a)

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
