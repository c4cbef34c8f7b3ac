"""Cylinder geometry and eq. (1)'s forces, against hand values for the reference cylinder.

Reference (REFERENCE_SYSTEM.md): bore D = 32 mm, rod d = 12 mm, stroke L = 200 mm,
dead volumes V01 = V02 = 5 cm^3; x in [-0.1, 0.1] m, 0 mid-stroke.
Hand values:
  A1 = pi 0.032^2 / 4 = 8.0424772e-4 m^2
  Ar = pi 0.012^2 / 4 = 1.1309734e-4 m^2
  A2 = A1 - Ar       = 6.9115038e-4 m^2
"""

import math

import pytest

from pneusim.model.cylinder import net_force, pressure_force, volumes, wall_areas
from pneusim.params import Cylinder

D, d, L = 0.032, 0.012, 0.200
V0 = 5.0e-6
A1 = 8.0424772e-4
AR = 1.1309734e-4
A2 = 6.9115038e-4
PA = 101325.0


def test_reference_areas_from_params():
    c = Cylinder()
    assert c.A1 == pytest.approx(A1, rel=1e-7)
    assert c.Ar == pytest.approx(AR, rel=1e-7)
    assert c.A2 == pytest.approx(A2, rel=1e-7)


@pytest.mark.parametrize(
    ("x", "V1", "V2"),
    [
        # retracted, x = -0.1: V1 = V01 = 5e-6; V2 = 5e-6 + A2 * 0.2 = 5e-6 + 1.3823008e-4
        (-0.1, 5.0e-6, 1.4323008e-4),
        # mid-stroke: V1 = 5e-6 + A1 * 0.1 = 8.5424772e-5; V2 = 5e-6 + A2 * 0.1 = 7.4115038e-5
        (0.0, 8.5424772e-5, 7.4115038e-5),
        # extended, x = +0.1: V1 = 5e-6 + A1 * 0.2 = 1.6584954e-4; V2 = V02 = 5e-6
        (0.1, 1.6584954e-4, 5.0e-6),
        # x = +0.05: V1 = 5e-6 + A1 * 0.15 = 1.2563716e-4; V2 = 5e-6 + A2 * 0.05 = 3.9557519e-5
        (0.05, 1.2563716e-4, 3.9557519e-5),
    ],
)
def test_volumes(x, V1, V2):
    v1, v2 = volumes(x, L, A1, A2, V0, V0)
    # rel 1e-6: hand values carry 8 digits
    assert v1 == pytest.approx(V1, rel=1e-6)
    assert v2 == pytest.approx(V2, rel=1e-6)


def test_volume_rates_are_the_areas():
    # dV1/dx = A1, dV2/dx = -A2 (linear: exact differences)
    v1a, v2a = volumes(0.01, L, A1, A2, V0, V0)
    v1b, v2b = volumes(0.02, L, A1, A2, V0, V0)
    assert (v1b - v1a) / 0.01 == pytest.approx(A1, rel=1e-9)
    assert (v2b - v2a) / 0.01 == pytest.approx(-A2, rel=1e-9)


@pytest.mark.parametrize(
    ("x", "Aw1", "Aw2"),
    [
        # The documented choice: bore wall over the chamber's length, with the dead volume as
        # extra length V0/Ai (5e-6/A1 = 6.216990e-3 m, 5e-6/A2 = 7.234316e-3 m), plus two end
        # faces of area Ai; chamber 2 also counts the rod's surface (pi d l2).
        # x = 0: l1 = 0.1062170, l2 = 0.1072343
        #   Aw1 = pi*0.032*0.1062170 + 2*A1 = 1.0678098e-2 + 1.6084954e-3 = 1.2286593e-2
        #   Aw2 = pi*0.044*0.1072343 + 2*A2 = 1.4823006e-2 + 1.3823008e-3 = 1.6205307e-2
        (0.0, 1.2286592e-2, 1.6205308e-2),
        # x = -0.1: l1 = 6.216990e-3, l2 = 0.2072343
        #   Aw1 = pi*0.032*6.21699e-3 + 2*A1 = 6.249999e-4 + 1.6084954e-3 = 2.2334953e-3
        #   Aw2 = pi*0.044*0.2072343 + 2*A2 = 2.8646013e-2 + 1.3823008e-3 = 3.0028314e-2
        (-0.1, 2.2334954e-3, 3.0028316e-2),
        # x = +0.1: l1 = 0.2062170, l2 = 7.234316e-3
        #   Aw1 = pi*0.032*0.2062170 + 2*A1 = 2.0731193e-2 + 1.6084954e-3 = 2.2339688e-2
        #   Aw2 = pi*0.044*7.234316e-3 + 2*A2 = 1.0000e-3 + 1.3823008e-3 = 2.3823008e-3
        (0.1, 2.2339688e-2, 2.3823008e-3),
    ],
)
def test_wall_areas(x, Aw1, Aw2):
    a1, a2 = wall_areas(x, L, D, d, A1, A2, V0, V0)
    assert a1 == pytest.approx(Aw1, rel=1e-6)
    assert a2 == pytest.approx(Aw2, rel=1e-6)


def test_full_pressure_extending_force_about_480_N():
    # P1 = Ps = 7e5, P2 = Pa: 7e5 A1 - Pa A2 - Pa Ar = (7e5 - Pa) A1
    #   = 598675 * 8.0424772e-4 = 481.483 N  ("about 480 N", REFERENCE_SYSTEM.md)
    F = pressure_force(7.0e5, PA, PA, A1, A2, AR)
    assert F == pytest.approx(481.483, rel=1e-5)
    assert F == pytest.approx(480.0, rel=0.01)
    # friction 25-40 N is 5-8 % of it
    assert 0.05 <= 25.0 / F and 40.0 / F <= 0.085


def test_full_pressure_retracting_force():
    # P1 = Pa, P2 = Ps: Pa A1 - 7e5 A2 - Pa Ar = -(7e5 - Pa) A2 = -598675 * 6.9115038e-4
    #   = -413.774 N
    assert pressure_force(PA, 7.0e5, PA, A1, A2, AR) == pytest.approx(-413.774, rel=1e-5)


def test_equal_pressures_push_outwards_on_rod_area():
    # P A1 - P A2 - Pa Ar = (P - Pa) Ar; at 5 bar: 398675 * 1.1309734e-4 = 45.0892 N
    assert pressure_force(5e5, 5e5, PA, A1, A2, AR) == pytest.approx(45.0892, rel=1e-5)
    for P in (PA, 2e5, 7e5):
        assert pressure_force(P, P, PA, A1, A2, AR) == pytest.approx(
            (P - PA) * AR, rel=1e-9, abs=1e-9
        )
    # all at ambient: no force
    assert pressure_force(PA, PA, PA, A1, A2, AR) == pytest.approx(0.0, abs=1e-9)


def test_net_force_adds_viscous_and_load():
    # 481.483 N pressure force - beta v (30 * 0.5 = 15 N) - F_L (100 N) = 366.483 N
    F = net_force(7.0e5, PA, 0.5, PA, A1, A2, AR, 30.0, 100.0)
    assert F == pytest.approx(366.483, rel=1e-5)
    # moving backwards, viscous force helps extension: 481.483 + 30*0.2 = 487.483
    assert net_force(7.0e5, PA, -0.2, PA, A1, A2, AR, 30.0, 0.0) == pytest.approx(
        487.483, rel=1e-5
    )


def test_areas_consistent_with_geometry():
    # A2 is the annulus pi (D^2 - d^2) / 4 = pi (1.024e-3 - 1.44e-4) / 4 = pi * 8.8e-4 / 4
    assert A2 == pytest.approx(math.pi * 8.8e-4 / 4.0, rel=1e-7)
