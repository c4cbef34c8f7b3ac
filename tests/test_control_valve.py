"""Eq. (7), (10)-(11): the 5/3 valve's metering-edge areas and spool force, by hand.

Reference valve (REFERENCE_SYSTEM.md): n_h = 6 ports of radius R_h = 1.0 mm, land
p_w = 1.05 mm (50 um overlap), M_s = 0.02 kg, k_s = 5685 N/m each, c_s = 21.1 N s/m,
K_f = 24 N.
"""

import math

import pytest

from pneusim.model.control_valve import area_ex, area_in, port_area, spool_force
from pneusim.params import Valve

N_H = 6
R_H = 1.0e-3
P_W = 1.05e-3
FULL = math.pi * N_H * R_H**2  # 6 pi 1e-6 = 1.8849556e-5 m^2


def _seed_arctan_area(x_s, p_w, R_h, n_h):
    """Eq. (10) exactly as the seed prints it (middle branch), written independently."""
    d = p_w - x_s
    return n_h * (
        2.0 * R_h**2 * math.atan(math.sqrt((R_h - p_w + x_s) / (R_h + p_w - x_s)))
        - d * math.sqrt(R_h**2 - d**2)
    )


def test_supply_edge_closed_below_and_fully_open_above():
    # closed for x_s <= p_w - R_h = 0.05 mm, fully open for x_s >= p_w + R_h = 2.05 mm
    for x_s in (-2.0e-3, 0.0, 0.04e-3, P_W - R_H):
        assert area_in(x_s, P_W, R_H, N_H) == 0.0
    for x_s in (2.1e-3, 3.0e-3):
        assert area_in(x_s, P_W, R_H, N_H) == pytest.approx(FULL, rel=1e-15, abs=0.0)
    # at the bound itself, p_w - (p_w + R_h) is -R_h within a rounding, where the segment's
    # acos turns that rounding into its square root: full to 1e-9 (1.6e-10 here)
    assert area_in(P_W + R_H, P_W, R_H, N_H) == pytest.approx(FULL, rel=1e-9, abs=0.0)
    assert FULL == pytest.approx(1.8849556e-5, rel=1e-7)


def test_supply_edge_exactly_half_open_at_land():
    # x_s = p_w: the edge passes through the port centres, half of each port open:
    # 6 * pi R^2 / 2 = 9.424778e-6 m^2
    assert area_in(P_W, P_W, R_H, N_H) == pytest.approx(0.5 * FULL, rel=1e-14)
    assert area_in(P_W, P_W, R_H, N_H) == pytest.approx(9.424778e-6, rel=1e-7)


@pytest.mark.parametrize(
    ("d_over_R", "per_port_over_R2"),
    [
        # circular segment beyond a chord at distance d from the centre, by hand:
        #   a(d)/R^2 = acos(d/R) - (d/R) sqrt(1 - (d/R)^2)
        (0.9, 0.451027 - 0.9 * 0.435890),  # = 0.0587259
        (0.5, math.pi / 3.0 - 0.5 * math.sqrt(0.75)),  # = 1.047198 - 0.433013 = 0.614185
        (0.2, 1.369438 - 0.2 * 0.979796),  # = 1.173479
        (-0.5, 2.0 * math.pi / 3.0 + 0.5 * math.sqrt(0.75)),  # = 2.094395 + 0.433013
        (-0.95, 2.824032 + 0.95 * 0.312250),  # = 3.120669
    ],
)
def test_partial_area_is_circular_segment(d_over_R, per_port_over_R2):
    x_s = P_W - d_over_R * R_H
    expected = N_H * R_H**2 * per_port_over_R2
    # rel 2e-6: the hand values carry 6-7 digits
    assert area_in(x_s, P_W, R_H, N_H) == pytest.approx(expected, rel=2e-6)


@pytest.mark.parametrize("frac", [0.01, 0.1, 0.3, 0.5, 0.77, 0.99])
def test_acos_form_equals_seed_arctan_form(frac):
    # openings across the partial range p_w - R_h < x_s < p_w + R_h
    x_s = (P_W - R_H) + frac * 2.0 * R_H
    assert area_in(x_s, P_W, R_H, N_H) == pytest.approx(
        _seed_arctan_area(x_s, P_W, R_H, N_H), rel=1e-12, abs=1e-20
    )


def test_seed_form_of_exhaust_edge_for_negative_spool():
    # Eq. (11) with |x_s| for x_s < 0 (the side it is meant for): d = p_w - |x_s| = p_w + x_s
    for frac in (0.1, 0.5, 0.9):
        x_s = -(P_W - R_H) - frac * 2.0 * R_H
        seed = _seed_arctan_area(abs(x_s), P_W, R_H, N_H)
        assert area_ex(x_s, P_W, R_H, N_H) == pytest.approx(seed, rel=1e-12)
    # fully open at x_s <= -p_w - R_h (at the bound itself to 1e-9, as for the supply edge),
    # closed at x_s >= -p_w + R_h
    assert area_ex(-P_W - R_H, P_W, R_H, N_H) == pytest.approx(FULL, rel=1e-9, abs=0.0)
    assert area_ex(-2.1e-3, P_W, R_H, N_H) == pytest.approx(FULL, rel=1e-15, abs=0.0)
    assert area_ex(-P_W + R_H, P_W, R_H, N_H) == 0.0
    assert area_ex(1.0e-3, P_W, R_H, N_H) == 0.0


def test_complementary_segments_sum_to_full_port():
    # a(d) + a(-d) = pi R^2 per port (the two sides of one chord)
    for d in (0.0, 0.1e-3, 0.37e-3, 0.8e-3, 0.999e-3):
        assert port_area(d, R_H, N_H) + port_area(-d, R_H, N_H) == pytest.approx(
            FULL, rel=1e-12
        )


def test_area_monotone_in_spool_position():
    xs = [-2.5e-3 + k * 1.0e-5 for k in range(501)]  # -2.5 mm .. +2.5 mm
    a_in = [area_in(x, P_W, R_H, N_H) for x in xs]
    a_ex = [area_ex(x, P_W, R_H, N_H) for x in xs]
    assert all(b >= a for a, b in zip(a_in, a_in[1:], strict=False))
    assert all(b <= a for a, b in zip(a_ex, a_ex[1:], strict=False))
    assert a_in[0] == 0.0 and a_in[-1] == pytest.approx(FULL)
    assert a_ex[0] == pytest.approx(FULL) and a_ex[-1] == 0.0


def test_four_edges_mirror():
    # chamber 2 supply = A_in(-x_s), chamber 2 exhaust = A_ex(-x_s); with a symmetric
    # spool chamber 1's exhaust edge is the mirror of its supply edge: A_ex(x) = A_in(-x).
    for x_s in (-2.0e-3, -1.3e-3, -0.5e-3, 0.0, 0.3e-3, 1.05e-3, 1.7e-3):
        assert area_ex(x_s, P_W, R_H, N_H) == pytest.approx(
            area_in(-x_s, P_W, R_H, N_H), rel=1e-14, abs=0.0
        )
    # x_s = +1.7 mm: chamber 1 supply open, chamber 1 exhaust closed,
    # chamber 2 supply closed, chamber 2 exhaust open by the same amount
    x_s = 1.7e-3
    s1, e1 = area_in(x_s, P_W, R_H, N_H), area_ex(x_s, P_W, R_H, N_H)
    s2, e2 = area_in(-x_s, P_W, R_H, N_H), area_ex(-x_s, P_W, R_H, N_H)
    assert s1 > 0.0 and e2 == pytest.approx(s1) and e1 == 0.0 and s2 == 0.0


def test_overlapped_spool_closes_all_edges_at_centre():
    # p_w = 1.05 mm > R_h: dead band |x_s| <= 0.05 mm, all four edges closed
    for x_s in (0.0, 0.05e-3, -0.05e-3):
        assert area_in(x_s, P_W, R_H, N_H) == 0.0
        assert area_ex(x_s, P_W, R_H, N_H) == 0.0
        assert area_in(-x_s, P_W, R_H, N_H) == 0.0
        assert area_ex(-x_s, P_W, R_H, N_H) == 0.0


def test_underlapped_spool_leaks_on_all_four_edges():
    # p_w = 0.9 mm < R_h = 1 mm: at x_s = 0 each edge is open by d = 0.9 mm:
    #   a = R^2 (acos 0.9 - 0.9 sqrt(1 - 0.81)) = 1e-6 (0.4510268 - 0.3923009) = 5.87259e-8
    #   six ports: 3.523554e-7 m^2 on each of the four edges
    p_w = 0.9e-3
    expected = 3.523554e-7
    assert area_in(0.0, p_w, R_H, N_H) == pytest.approx(expected, rel=1e-6)
    assert area_ex(0.0, p_w, R_H, N_H) == pytest.approx(expected, rel=1e-6)
    assert area_in(-0.0, p_w, R_H, N_H) == pytest.approx(expected, rel=1e-6)
    assert area_ex(-0.0, p_w, R_H, N_H) == pytest.approx(expected, rel=1e-6)
    # at x_s = +0.05 mm the chamber 1 exhaust edge (d = 0.95 mm) leaks less, the supply edge
    # (d = 0.85 mm) more: the exhaust edge still closes as the spool moves towards supply
    assert area_ex(0.05e-3, p_w, R_H, N_H) < expected < area_in(0.05e-3, p_w, R_H, N_H)


def test_spool_force_springs_act_together():
    # -2 k_s x_s - c_s v_s + K_f u (the seed's second spring term has the sign corrected)
    k_s, c_s, K_f = 5685.0, 21.1, 24.0
    # x_s = 1 mm, at rest, no command: -2 * 5685 * 1e-3 = -11.37 N
    assert spool_force(1e-3, 0.0, 0.0, k_s, c_s, K_f) == pytest.approx(-11.37, rel=1e-12)
    assert spool_force(-1e-3, 0.0, 0.0, k_s, c_s, K_f) == pytest.approx(11.37, rel=1e-12)
    # moving at 0.1 m/s: damping -21.1 * 0.1 = -2.11 N
    assert spool_force(0.0, 0.1, 0.0, k_s, c_s, K_f) == pytest.approx(-2.11, rel=1e-12)
    # half command: 12 N; all together: -11.37 - 2.11 + 12 = -1.48 N
    assert spool_force(0.0, 0.0, 0.5, k_s, c_s, K_f) == pytest.approx(12.0, rel=1e-12)
    assert spool_force(1e-3, 0.1, 0.5, k_s, c_s, K_f) == pytest.approx(-1.48, rel=1e-12)


def test_full_command_holds_spool_just_fully_open():
    # equilibrium 2 k_s x = K_f: x = 24 / (2 * 5685) = 2.110818e-3 m, about 2.11 mm
    k_s, c_s, K_f = 5685.0, 21.1, 24.0
    x_eq = 24.0 / (2.0 * 5685.0)
    assert x_eq == pytest.approx(2.110818e-3, rel=1e-6)
    assert spool_force(x_eq, 0.0, 1.0, k_s, c_s, K_f) == pytest.approx(0.0, abs=1e-12)
    # beyond p_w + R_h = 2.05 mm: fully open; the stop x_s_max = 2.1 mm is also fully open
    assert x_eq > P_W + R_H
    assert area_in(Valve().x_s_max, P_W, R_H, N_H) == pytest.approx(FULL)


def test_spool_natural_frequency_and_damping_of_reference():
    v = Valve()
    # stiffness and damping as the force law presents them (it is linear: exact differences)
    stiffness = -(spool_force(1e-4, 0.0, 0.0, v.k_s, v.c_s, v.K_f)) / 1e-4
    damping = -(spool_force(0.0, 1e-2, 0.0, v.k_s, v.c_s, v.K_f)) / 1e-2
    assert stiffness == pytest.approx(2.0 * 5685.0, rel=1e-12)
    assert damping == pytest.approx(21.1, rel=1e-12)
    # omega_n = sqrt(2 k_s / M_s) = sqrt(11370 / 0.02) = sqrt(568500) = 753.989 rad/s
    #        vs 2 pi * 120 Hz = 753.982 rad/s (rel difference 1e-5)
    omega = math.sqrt(stiffness / v.M_s)
    assert omega == pytest.approx(753.989, rel=1e-6)
    assert omega == pytest.approx(2.0 * math.pi * 120.0, rel=1e-4)
    # zeta = c_s / (2 sqrt(2 k_s M_s)) = 21.1 / (2 sqrt(227.4)) = 21.1 / 30.15957 = 0.69961
    zeta = damping / (2.0 * math.sqrt(stiffness * v.M_s))
    assert zeta == pytest.approx(0.69961, rel=1e-5)
    assert zeta == pytest.approx(0.7, rel=1e-3)
