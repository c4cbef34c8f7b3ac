"""Double-acting cylinder: chamber volumes and the piston-and-load equation, eq. (1).

Geometry (``x = 0`` mid-stroke, ``x`` grows as the rod extends, stops at ``x = +-L/2``):

- ``V1 = V01 + A1 (L/2 + x)``, ``V2 = V02 + A2 (L/2 - x)``  (m^3)
- ``A1 = pi D^2 / 4``, ``Ar = pi d^2 / 4``, ``A2 = A1 - Ar``  (m^2)

The stops are hard and inelastic (:mod:`pneusim.model.friction` holds the piston there), so the
volumes never fall below the dead volumes ``V0i``.
"""

from __future__ import annotations

import math

from ._jit import jitable


@jitable
def volumes(x: float, L: float, A1: float, A2: float, V01: float,
            V02: float) -> tuple[float, float]:
    """Chamber volumes ``(V1, V2)`` at piston position ``x``, m^3."""
    return V01 + A1 * (0.5 * L + x), V02 + A2 * (0.5 * L - x)


@jitable
def wall_areas(x: float, L: float, D: float, d: float, A1: float, A2: float, V01: float,
               V02: float) -> tuple[float, float]:
    """Inner surfaces ``(A_w1, A_w2)`` through which each chamber exchanges heat, m^2.

    Each chamber counts its bore wall over its current length (the dead volume taken as
    extra length ``V0i / Ai``) and its two end faces (the piston face and the cylinder
    head). Chamber 2 also counts the rod's surface over its length.
    """
    l1 = V01 / A1 + 0.5 * L + x
    l2 = V02 / A2 + 0.5 * L - x
    return math.pi * D * l1 + 2.0 * A1, math.pi * (D + d) * l2 + 2.0 * A2


@jitable
def pressure_force(P1: float, P2: float, Pa: float, A1: float, A2: float, Ar: float) -> float:
    """Pneumatic force on the piston, ``P1 A1 - P2 A2 - Pa Ar`` (right side of eq. 1), N."""
    return P1 * A1 - P2 * A2 - Pa * Ar


@jitable
def net_force(P1: float, P2: float, v: float, Pa: float, A1: float, A2: float, Ar: float,
              beta: float, F_L: float) -> float:
    """Every force on the piston but Coulomb friction, N.

    ``P1 A1 - P2 A2 - Pa Ar - beta v - F_L``; eq. (1) then reads
    ``(M_L + M_p) x'' = net_force - F_f``.
    """
    return pressure_force(P1, P2, Pa, A1, A2, Ar) - beta * v - F_L
