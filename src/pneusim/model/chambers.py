"""Charging and discharging of the cylinder chambers: eq. (2) and the thermal model.

Each chamber's state is its air mass ``m`` (kg) and internal energy ``U = m c_v T`` (J),
from which its pressure ``P = (kappa - 1) U / V`` and temperature ``T`` follow: mass and
energy are then conserved by construction. The flows into and out of a chamber are
summarised by

- ``m_in``: total mass flow entering, kg/s (>= 0);
- ``H_in``: sum of each entering flow times the temperature it brings, K kg/s (air from a
  tube arrives at the tube's wall temperature, across the bridge at the other chamber's
  temperature, straight from the supply at the supply's);
- ``m_out``: total mass flow leaving, kg/s (>= 0), at the chamber's own temperature;

and the volume ``V`` (m^3) with its rate ``Vdot`` (m^3/s; ``A1 x'`` for chamber 1,
``-A2 x'`` for chamber 2). Three models, selected by ``chamber.model``:

``thermal`` (default): mass and energy balance of an ideal gas with heat exchange,
    ``m' = m_in - m_out``, ``(m c_v T)' = c_p H_in - c_p T m_out - P Vdot + Q``,
    ``Q = h A_w (T_w - T)``, ``P = m R T / V``; in pressure form (for comparison with eq. 2)
    ``P' = kappa R / V (H_in - T m_out) + (kappa - 1) Q / V - kappa P Vdot / V`` and
    ``T' = T (P'/P + Vdot/V - m'/m)``: eq. (2) with every alpha = kappa when ``Q = 0`` and air
    enters at the chamber's temperature.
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
def polytropic_rate(P: float, V: float, Vdot: float, m_in: float, m_out: float, R: float,
                    T: float, alpha_in: float, alpha_out: float, alpha: float) -> float:
    """``P'`` of the seed's eq. (2) as printed, Pa/s.

    ``R T / V (alpha_in m_in - alpha_out m_out) - alpha P Vdot / V``; ``Vdot = +-A x'``
    gives the seed's ``-+ alpha P A x' / V``.
    """
    return (R * T * (alpha_in * m_in - alpha_out * m_out) - alpha * P * Vdot) / V


@jitable
def mass_energy_rates(model: int, P: float, T: float, V: float, Vdot: float, m_in: float,
                      H_in: float, m_out: float, Q: float, R: float, kappa: float, T_w: float,
                      alpha_in: float, alpha_out: float,
                      alpha: float) -> tuple[float, float]:
    """``(m', U')`` of one chamber, kg/s and W: the integrated form of every model.

    The chamber's state is its air mass ``m`` and internal energy ``U = m c_v T``, so that
    mass and energy balances hold by construction, whatever the integrator.

    - ``thermal``: ``m' = m_in - m_out``, ``U' = c_p H_in - c_p T m_out - P Vdot + Q``.
    - ``isothermal``: ``m' = m_in - m_out``, ``U' = c_v T m'`` (``T = T_w`` throughout).
    - ``polytropic``: the state ``m`` stands for ``P V / (R T)`` (``T = T_w``), whose rate
      follows from eq. (2): ``m' = (V P' + P Vdot) / (R T)``; not a conserved mass (see the
      docs).
    """
    c_v = R / (kappa - 1.0)
    if model == THERMAL:
        c_p = kappa * c_v
        return m_in - m_out, c_p * (H_in - T * m_out) - P * Vdot + Q
    if model == ISOTHERMAL:
        dm = m_in - m_out
        return dm, c_v * T_w * dm
    dP = polytropic_rate(P, V, Vdot, m_in, m_out, R, T, alpha_in, alpha_out, alpha)
    dm = (V * dP + P * Vdot) / (R * T)
    return dm, c_v * T * dm


@jitable
def state_of(model: int, m: float, U: float, V: float, R: float, kappa: float,
             T_w: float) -> tuple[float, float]:
    """``(P, T)`` of a chamber from its mass ``m``, internal energy ``U`` and volume ``V``.

    ``T = U / (m c_v)`` (thermal) or ``T_w``; ``P = m R T / V``.
    """
    if model == THERMAL:
        T = U * (kappa - 1.0) / (m * R)
    else:
        T = T_w
    return m * R * T / V, T
