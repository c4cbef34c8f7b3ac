"""Compressible flow through an orifice: eq. (8)-(9) of the seed, shared by both valves.

The functions are plain float arithmetic so that the same code serves the readable path
and a compiled one.
"""

from __future__ import annotations

import math

from ._jit import jitable


@jitable
def flow_constants(kappa: float, R: float) -> tuple[float, float, float]:
    """Constants of eq. (9) for a gas of heat-capacity ratio ``kappa`` and constant ``R``.

    Returns ``(C1, C2, p_cr)``:

    - ``C1 = sqrt(kappa / R * (2 / (kappa + 1)) ** ((kappa + 1) / (kappa - 1)))``, s K^0.5 / m
    - ``C2 = sqrt(2 kappa / (R (kappa - 1)))``, s K^0.5 / m
    - ``p_cr = (2 / (kappa + 1)) ** (kappa / (kappa - 1))``, the critical pressure ratio.

    For air (kappa = 1.4, R = 287 J/(kg K)) these are 0.040418, 0.156174 and 0.528.
    """
    C1 = math.sqrt(kappa / R * (2.0 / (kappa + 1.0)) ** ((kappa + 1.0) / (kappa - 1.0)))
    C2 = math.sqrt(2.0 * kappa / (R * (kappa - 1.0)))
    p_cr = (2.0 / (kappa + 1.0)) ** (kappa / (kappa - 1.0))
    return C1, C2, p_cr


@jitable
def subsonic_factor(r: float, kappa: float) -> float:
    """The subsonic shape ``r^(1/kappa) sqrt(1 - r^((kappa-1)/kappa))`` of eq. (8), -.

    One power serves both terms: ``r^(1/kappa) = r / r^((kappa-1)/kappa)``.
    """
    if r <= 0.0:
        return 0.0
    a = r ** ((kappa - 1.0) / kappa)
    return r / a * math.sqrt(max(0.0, 1.0 - a))


@jitable
def mass_flow(
    A: float,
    c_f: float,
    P_u: float,
    T_u: float,
    P_d: float,
    kappa: float,
    C1: float,
    C2: float,
    p_cr: float,
    b_lam: float,
) -> float:
    """Mass flow from upstream ``P_u`` to downstream ``P_d <= P_u`` through area ``A``, eq. (8).

    - Choked, ``P_d / P_u <= p_cr``: ``c_f A C1 P_u / sqrt(T_u)``.
    - Subsonic, ``p_cr < P_d / P_u``: ``c_f A C2 P_u / sqrt(T_u) r^(1/kappa)
      sqrt(1 - r^((kappa-1)/kappa))`` with ``r = P_d / P_u``.
    - Near equal pressures, ``r > b_lam``, the subsonic branch (whose slope is infinite at
      ``r = 1``) is replaced by the straight line from its value at ``b_lam`` to zero at
      ``r = 1``: a thin laminar region, continuous in value, of finite slope.

    Units: A in m^2, pressures in Pa, T_u in K; returns kg/s (>= 0).
    """
    if A <= 0.0 or P_u <= 0.0:
        return 0.0
    r = P_d / P_u
    if r >= 1.0:
        return 0.0
    scale = c_f * A * P_u / math.sqrt(T_u)
    if r <= p_cr:
        return scale * C1
    if r <= b_lam:
        return scale * C2 * subsonic_factor(r, kappa)
    return scale * C2 * subsonic_factor(b_lam, kappa) * (1.0 - r) / (1.0 - b_lam)


@jitable
def signed_flow(
    A: float,
    c_f: float,
    P_a: float,
    T_a: float,
    P_b: float,
    T_b: float,
    kappa: float,
    C1: float,
    C2: float,
    p_cr: float,
    b_lam: float,
) -> float:
    """Mass flow from side a to side b (negative when b is the higher pressure), kg/s.

    The upstream side is whichever pressure is higher; its temperature enters eq. (8).
    """
    if P_a >= P_b:
        return mass_flow(A, c_f, P_a, T_a, P_b, kappa, C1, C2, p_cr, b_lam)
    return -mass_flow(A, c_f, P_b, T_b, P_a, kappa, C1, C2, p_cr, b_lam)
