"""Charging and discharging of the cylinder chambers: eq. (2) and the thermal model.

Each chamber's state is its pressure ``P`` (Pa) and gas temperature ``T`` (K). The flows
into and out of a chamber are summarised by

- ``m_in``: total mass flow entering, kg/s (>= 0);
- ``H_in``: sum of each entering flow times the temperature it brings, K kg/s (air from a
  tube arrives at the tube's wall temperature, across the bridge at the other chamber's
  temperature, straight from the supply at the supply's);
- ``m_out``: total mass flow leaving, kg/s (>= 0), at the chamber's own temperature;

and the volume ``V`` (m^3) with its rate ``Vdot`` (m^3/s; ``A1 x'`` for chamber 1,
``-A2 x'`` for chamber 2). Three models, selected by ``chamber.model``:

``thermal`` (default): mass and energy balance of an ideal gas with heat exchange,
    ``m' = m_in - m_out``, ``(m c_v T)' = c_p H_in - c_p T m_out - P Vdot + Q``,
    ``Q = h A_w (T_w - T)``, ``P = m R T / V``, which gives
    ``P' = kappa R / V (H_in - T m_out) + (kappa - 1) Q / V - kappa P Vdot / V`` and
    ``T' = T (P'/P + Vdot/V - m'/m)``.
``isothermal``: eq. (2) with every alpha = 1 at ``T = T_w``,
    ``P' = R T_w / V (m_in - m_out) - P Vdot / V``; ``m = P V / (R T_w)`` holds exactly.
``polytropic``: eq. (2) exactly as the seed writes it, at ``T = T_w``,
    ``P' = R T / V (alpha_in m_in - alpha_out m_out) - alpha P Vdot / V``. With
    ``alpha_in != alpha_out`` or ``alpha != 1`` while the piston moves it conserves neither
    mass nor energy (see the docs); it is kept to run and compare the seed's own model.
"""

from __future__ import annotations

from ._jit import jitable

THERMAL = 0
ISOTHERMAL = 1
POLYTROPIC = 2

MODELS = {"thermal": THERMAL, "isothermal": ISOTHERMAL, "polytropic": POLYTROPIC}


@jitable
def heat_flow(h: float, A_w: float, T_w: float, T: float) -> float:
    """Heat flow from the wall into the gas, ``Q = h A_w (T_w - T)``, W."""
    return h * A_w * (T_w - T)


@jitable
def thermal_rates(P: float, T: float, V: float, Vdot: float, m_in: float, H_in: float,
                  m_out: float, Q: float, R: float, kappa: float) -> tuple[float, float]:
    """``(P', T')`` of the thermal model (mass and energy balance), Pa/s and K/s."""
    dP = (kappa * R * (H_in - T * m_out) + (kappa - 1.0) * Q - kappa * P * Vdot) / V
    m = P * V / (R * T)
    dT = T * (dP / P + Vdot / V - (m_in - m_out) / m)
    return dP, dT


@jitable
def isothermal_rate(P: float, V: float, Vdot: float, m_in: float, m_out: float, R: float,
                    T_w: float) -> float:
    """``P'`` of the isothermal model, eq. (2) with every alpha = 1, Pa/s."""
    return (R * T_w * (m_in - m_out) - P * Vdot) / V


@jitable
def polytropic_rate(P: float, V: float, Vdot: float, m_in: float, m_out: float, R: float,
                    T: float, alpha_in: float, alpha_out: float, alpha: float) -> float:
    """``P'`` of the seed's eq. (2) as printed, Pa/s.

    ``R T / V (alpha_in m_in - alpha_out m_out) - alpha P Vdot / V``; ``Vdot = +-A x'``
    gives the seed's ``-+ alpha P A x' / V``.
    """
    return (R * T * (alpha_in * m_in - alpha_out * m_out) - alpha * P * Vdot) / V


@jitable
def chamber_rates(model: int, P: float, T: float, V: float, Vdot: float, m_in: float,
                  H_in: float, m_out: float, Q: float, R: float, kappa: float, T_w: float,
                  alpha_in: float, alpha_out: float, alpha: float) -> tuple[float, float]:
    """``(P', T')`` of one chamber under the selected model, Pa/s and K/s."""
    if model == THERMAL:
        return thermal_rates(P, T, V, Vdot, m_in, H_in, m_out, Q, R, kappa)
    if model == ISOTHERMAL:
        return isothermal_rate(P, V, Vdot, m_in, m_out, R, T_w), 0.0
    return polytropic_rate(P, V, Vdot, m_in, m_out, R, T, alpha_in, alpha_out, alpha), 0.0


@jitable
def gas_mass(P: float, V: float, T: float, R: float) -> float:
    """Mass of gas in a volume, ``P V / (R T)``, kg."""
    return P * V / (R * T)
