"""Double-acting cylinder: chamber volumes and the piston-and-load equation, eq. (1).

Geometry (``x = 0`` mid-stroke, ``x`` grows as the rod extends, stops at ``x = +-L/2``):

- ``V1 = V01 + A1 (L/2 + x)``, ``V2 = V02 + A2 (L/2 - x)``  (m^3)
- ``A1 = pi D^2 / 4``, ``Ar = pi d^2 / 4``, ``A2 = A1 - Ar``  (m^2)

The stops are hard and inelastic (:mod:`pneusim.model.friction` holds the piston there), so the
volumes never fall below the dead volumes ``V0i``.

End-position cushioning (off by default): over the last cushion length before a stop a
plunger closes the chamber's main exhaust path; the air then leaves only through a needle
throttle (:func:`cushion_node`) and enters freely through the return check valve.
"""

from __future__ import annotations

import math

from ._jit import jitable
from .orifice import iso_flow_gradient, subsonic_factor
from .tubes import narrow_bracket, valve_node_flows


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


# --- end-position cushioning -----------------------------------------------------------

@jitable
def cushioned(x: float, L: float, l_c1: float, l_c2: float) -> tuple[bool, bool]:
    """Whether each chamber's cushion plunger is in its seal at piston position ``x``.

    Chamber 1's (cap side) over the last ``l_c1`` before the retracted stop
    (``x <= -L/2 + l_c1``), chamber 2's over the last ``l_c2`` before the extended stop; a
    length of 0 is no cushion.
    """
    return (l_c1 > 0.0 and x <= -0.5 * L + l_c1), (l_c2 > 0.0 and x >= 0.5 * L - l_c2)


@jitable
def cushion_node(P: float, T: float, C_c: float, b_c: float, line: bool, c_arr: float,
                 Zc: float, law: int, A_s: float, A_e: float, c_f: float, C_s: float,
                 C_e: float, b_s: float, b_e: float, m: float, k_lk: float, Ps: float,
                 Ts: float, Pa: float, Ta: float, kappa: float, R: float, C1: float,
                 C2: float, p_cr: float, b_lam: float) -> tuple[float, float, float, float]:
    """The port behind a closed cushion: its pressure and flows, while air leaves the chamber.

    With the plunger in its seal, air leaves a chamber (pressure ``P``, temperature ``T``)
    only through the cushion's needle throttle, an ISO 6358 restriction of conductance
    ``C_c`` and critical ratio ``b_c`` (``m = 0.5``), into the port behind it; from there
    it goes on either into the tube (``line``: the line's equation ``q = (p - c_arr) / Z_c``
    into the line, see :mod:`pneusim.model.tubes`) or, for a valve on the cylinder,
    through the valve's edges (supply edge: ``A_s`` / ``C_s``, ``b_s``; exhaust edge:
    ``A_e`` / ``C_e``, ``b_e``; each leaking ``k_lk``:
    :func:`pneusim.model.tubes.valve_node_flows`, as the tube's valve end has them). The
    port holds no air, so the throttle's flow ``q_c(P, p)`` equals what leaves the port, ``g(p)``:
    ``f(p) = q_c(P, p) - g(p) = 0``. ``q_c`` falls with ``p`` and ``g`` rises, so the root
    is unique; the caller asks only where air leaves the chamber (``g(P) > 0``), so it lies
    in ``[lo, P]`` with ``lo`` the arriving wave's half (a line) or ``Pa`` (the valve).
    Newton's method with the flows' slopes, safeguarded by bisection, to ``1e-13 p``.

    Returns ``(p, q_c, q_sup, q_ex)``: the port pressure (Pa), the throttle's flow out of
    the chamber, and (valve on the cylinder) the supply and exhaust edges' flows into and
    out of the port, kg/s (0 with a line).
    """
    lo = 0.5 * c_arr if line else Pa
    hi = P
    psi_lam = subsonic_factor(b_lam, kappa)
    p = hi
    q_c = q_s = q_e = 0.0
    for _ in range(200):
        q_c, _, dq_c = iso_flow_gradient(C_c, b_c, 0.5, P, T, p, R, b_lam)
        if line:
            g = (p - c_arr) / Zc
            dg = 1.0 / Zc
        else:
            q_s, q_e, dq = valve_node_flows(p, law, A_s, A_e, c_f, C_s, C_e, b_s, b_e, m, Ps,
                                            Ts, Pa, Ta, T, kappa, R, C1, C2, p_cr, b_lam,
                                            psi_lam, k_lk)
            g = q_e - q_s
            dg = -dq
        f = q_c - g
        lo, hi, done = narrow_bracket(p, f, lo, hi, 1e-13)
        if done:
            break
        df = dq_c - dg
        p_new = p - f / df if df < 0.0 else 0.5 * (lo + hi)
        if not lo < p_new < hi:
            p_new = 0.5 * (lo + hi)
        if abs(p_new - p) <= 1e-13 * p:
            break
        p = p_new
    return p, q_c, q_s, q_e
