"""Tubes between the valve and the chambers: eq. (3)-(6) as a transmission line.

Each tube is a transmission-line model (TLM): ``N`` lossless segments of delay
``tau = L_t / (N c)`` and characteristic impedance ``Z_c = c / A_t`` (Pa per kg/s), joined
by lumped resistances. At every end of a segment the pressure ``p`` and the mass flow ``q``
*into* the segment obey ``p = c_arr + Z_c q``, where ``c_arr(t)`` is the wave that left the
segment's other end ``tau`` earlier; the wave an end sends is ``w = p + Z_c q``.

- Wave speed ``c``: ``sqrt(R T_w)`` (isothermal, the default: a thin tube's air follows its
  wall temperature, and only this speed makes the line store ``p V_t / (R T_w)`` of air) or
  ``sqrt(kappa R T_w)`` (adiabatic, the seed's speed of sound; the line then stores only
  ``1 / kappa`` of that air). At 293.15 K: 290 m/s (3.4 ms per metre) or 343 m/s (2.9 ms).
- Resistance, eq. (4): ``dP = R_t u L_t`` with ``u = q / (rho A_t)`` gives a lumped
  resistance ``R_t L_t R T / (P A_t)`` at mean pressure ``P``. Laminar, eq. (5):
  ``R_t = 32 mu / D_t^2``; turbulent, eq. (6) derived from Blasius' ``f = 0.316 Re^(-1/4)``:
  ``R_t = 0.158 mu Re^(3/4) / D_t^2`` (the seed's ``Re^(-1/4)`` is a typo); linear blend in
  ``Re = 4 q / (pi D_t mu)`` between ``Re_lam`` and ``Re_turb``.
- The whole line's resistance is split equally among its ``N - 1`` junctions, each
  evaluated at the local mean pressure. In steady flow the segments drop nothing and the
  junctions together drop eq. (4)-(6); a wave front passing a junction keeps
  ``1 / (1 + r / (2 Z_c))`` of itself, so the front reaching the far end is attenuated by
  ``(1 + R_l / (2 (N - 1) Z_c))^-(N-1)``, which tends to the seed's eq. (3),
  ``exp(-R_t R T L_t / (2 P c))`` (with the ``T`` the seed drops), and agrees with it to
  first order for every ``N``.
- A linear line knows no sonic limit: the flow a line end delivers is capped at Mach 1,
  ``|q| <= c_arr / (2 Z_c)``, so that no wave leaving it is negative.
- The line holds air: what enters it leaves it or stays in it (its content is the integral
  of its end flows). It starts at rest at the pressure of the chamber it feeds.
- The delay reads the waves sent ``tau`` earlier from a history of the accepted steps:
  the waves and their time derivatives at each step's end, and the cubic Hermite
  interpolant of them in between (:func:`wave_at`). Where a wave rises or falls over a
  step its error is fourth order in the step, like that of the integrators' own dense
  output, so the delay's error falls with the tolerance as the states' does (a linear
  history's, second order, did not). Its slopes are limited so that it is monotone
  between two stored times (:func:`interval_tangents`): no wave arrives outside the values
  it was sent with, and at an extremum inside a step it is as flat as a linear history.
  The integrators' error estimates take the arriving waves as a given input and do not
  see the history's error, so a step is also held to the history: its cubic over the step
  must meet the waves sent inside it within the tolerance of a chamber's pressure
  (:func:`history_misfit`). Without that, the fronts that ring in a tube after a stroke
  were smeared step after step, and the recorded pressures there were hundreds of pascals
  off at rtol 1e-6.
- Air passing through exchanges heat with the wall as in a quasi-steady heat exchanger
  (:func:`exit_temperature`): a long tube delivers it at the wall temperature, a very short
  one unchanged.

Wave layout of one tube with ``N`` segments (index ``k`` from the valve end): ``w[k]`` is
the wave segment ``k`` sends towards the chamber from its valve-side end, ``w[N + k]`` the
wave it sends towards the valve from its chamber-side end.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jitable
from .orifice import ORIFICE, edge_flow_gradient, leak_flow, subsonic_factor

WAVE_STEP = 0.05
"""Largest change of a tube's waves over one integration step, as a fraction of the supply
pressure. A wave that changes much within one step is interpolated in the delay history over
a long stretch, and air is lost or made in transit, so both engines shorten such a step
(down to :data:`WAVE_H_MIN` of a segment's delay)."""
HISTORY_BLOCKS = 5
"""Blocks of a delay history's row, each as wide as the waves: the waves sent at the row's
time, their slopes before it and after it (Pa/s; the two differ at a switch, whose new
modes change the slopes), and the tangents of the interval that ends there
(:func:`interval_tangents`), Pa."""
WAVE_H_MIN = 1.0 / 64.0
"""Fraction of a segment's delay below which a step is not shortened for the waves."""


@jitable
def wave_speed(R: float, T: float, kappa: float, adiabatic: bool) -> float:
    """Wave speed in the tube, ``sqrt(R T)`` or ``sqrt(kappa R T)``, m/s."""
    return math.sqrt((kappa if adiabatic else 1.0) * R * T)


def line_content(P: float, A_t: float, L_t: float, c: float) -> float:
    """Air a line at rest at pressure ``P`` holds, ``P A_t L_t / c^2``, kg.

    With the isothermal wave speed this is ``P V_t / (R T_w)``.
    """
    return P * A_t * L_t / (c * c)


@jitable
def reynolds(q: float, D_t: float, mu: float) -> float:
    """Reynolds number of a mass flow ``q`` (kg/s) in a tube of bore ``D_t``, ``4|q|/(pi D mu)``."""
    return 4.0 * abs(q) / (math.pi * D_t * mu)


@jitable
def _three_quarters(x: float) -> float:
    """``x^(3/4)`` as ``sqrt(x) sqrt(sqrt(x))``: three square roots cost less than a power."""
    r = math.sqrt(x)
    return r * math.sqrt(r)


@jitable
def resistance_gradient(Re: float, mu: float, D_t: float, Re_lam: float,
                        Re_turb: float) -> tuple[float, float]:
    """Flow resistance ``R_t`` of eq. (4)-(6), Pa s / m^2, and its slope ``dR_t/dRe``.

    Laminar (``Re <= Re_lam``): ``32 mu / D^2``; turbulent (``Re >= Re_turb``):
    ``0.158 mu Re^(3/4) / D^2``, slope ``0.75 R_t / Re``; linear in ``Re`` in between.
    """
    lam = 32.0 * mu / (D_t * D_t)
    if Re <= Re_lam:
        return lam, 0.0
    if Re >= Re_turb:
        turb = 0.158 * mu * _three_quarters(Re) / (D_t * D_t)
        return turb, 0.75 * turb / Re
    turb = 0.158 * mu * _three_quarters(Re_turb) / (D_t * D_t)
    slope = (turb - lam) / (Re_turb - Re_lam)
    return lam + slope * (Re - Re_lam), slope


@jitable
def resistance_coefficient(Re: float, mu: float, D_t: float, Re_lam: float,
                           Re_turb: float) -> float:
    """Flow resistance ``R_t`` of eq. (4)-(6), Pa s / m^2 (see :func:`resistance_gradient`)."""
    return resistance_gradient(Re, mu, D_t, Re_lam, Re_turb)[0]


@jitable
def nusselt(Re: float, Pr_04: float, Re_lam: float, Re_turb: float) -> float:
    """Nusselt number of fully developed flow in a tube, -.

    Laminar (``Re <= Re_lam``, uniform wall temperature): 3.66; turbulent
    (``Re >= Re_turb``, Dittus-Boelter for a gas being heated or cooled):
    ``0.023 Re^0.8 Pr^0.4``; linear in ``Re`` in between. ``Pr_04`` is ``Pr^0.4``, a constant
    of the gas (a power less in every evaluation).
    """
    if Re <= Re_lam:
        return 3.66
    turb = 0.023 * max(Re, Re_turb) ** 0.8 * Pr_04
    if Re >= Re_turb:
        return turb
    return 3.66 + (turb - 3.66) * (Re - Re_lam) / (Re_turb - Re_lam)


@jitable
def exit_temperature(T_in: float, T_w: float, q: float, L_t: float, D_t: float, mu: float,
                     c_p: float, k_gas: float, Pr_04: float, Re_lam: float,
                     Re_turb: float) -> float:
    """Temperature of air leaving a tube it entered at ``T_in`` with mass flow ``q``, K.

    A quasi-steady heat exchanger at wall temperature ``T_w``:
    ``T_w + (T_in - T_w) exp(-NTU)``, ``NTU = h pi D_t L_t / (|q| c_p) = pi Nu k L_t / (|q| c_p)``
    with ``h = Nu k / D_t`` (:func:`nusselt`, ``Pr_04 = (mu c_p / k_gas)^0.4``). A long thin
    tube delivers its air at the wall temperature; as ``L_t -> 0`` the air passes unchanged,
    as if there were no tube.
    """
    if q == 0.0:
        return T_w
    Re = reynolds(q, D_t, mu)
    ntu = math.pi * nusselt(Re, Pr_04, Re_lam, Re_turb) * k_gas * L_t / (abs(q) * c_p)
    return T_w + (T_in - T_w) * math.exp(-ntu)


@jitable
def line_resistance(R_t: float, L_t: float, R: float, T: float, P: float, A_t: float) -> float:
    """Lumped resistance of a whole line at mean pressure ``P``, ``R_t L_t R T / (P A_t)``.

    Pa per kg/s: the steady pressure drop of eq. (4) per unit mass flow.
    """
    return R_t * L_t * R * T / (P * A_t)


@jitable
def attenuation(R_t: float, R: float, T: float, L_t: float, P: float, c: float) -> float:
    """Seed's eq. (3) attenuation of a wave front, ``exp(-R_t R T L_t / (2 P c))``, -."""
    return math.exp(-R_t * R * T * L_t / (2.0 * P * c))


@jitable
def _flow_regime(Re: float, Re_lam: float, Re_turb: float) -> int:
    """0 laminar (``Re <= Re_lam``), 2 turbulent (``Re >= Re_turb``), 1 in between."""
    return 0 if Re <= Re_lam else (2 if Re >= Re_turb else 1)


@jitable
def junction_flow(c_left: float, c_right: float, Zc: float, n_junctions: int, L_t: float,
                  D_t: float, A_t: float, mu: float, R: float, T: float, Re_lam: float,
                  Re_turb: float) -> float:
    """Mass flow through a junction between two segments, towards the chamber, kg/s.

    Solves ``j (2 Z_c + r(j)) = c_left - c_right``, ``r`` being this junction's share of the
    line resistance at the local mean pressure ``(c_left + c_right) / 2``. Where the laminar
    solution is laminar (``Re <= Re_lam``) it is the root; else Newton's method from it,
    which bounds the root from above (``r`` grows with ``|j|``). For this balance
    ``g(j) = j (2 Z_c + r(j)) - |dc|`` (``r`` linear in ``j`` or growing as ``j^(3/4)``)
    ``g'' j < 2 g'`` within each regime, so Newton's error after a step that stays in one
    (:func:`_flow_regime`) is below ``(step / j)^2 j``: the iteration stops after such a
    step below ``1e-7 j``, where what is left is below ``1e-14 j`` (a step below
    ``1e-13 j`` would have shown that one iteration later), or after any step below
    ``1e-13 j``. The flow a segment delivers is capped at Mach 1.
    """
    dc = c_left - c_right
    if dc == 0.0:
        return 0.0
    P = max(0.5 * (c_left + c_right), 1.0)
    scale = line_resistance(1.0, L_t, R, T, P, A_t) / n_junctions  # per unit R_t
    mag = abs(dc)
    j = mag / (2.0 * Zc + scale * resistance_coefficient(0.0, mu, D_t, Re_lam, Re_turb))
    Re = reynolds(j, D_t, mu)
    if Re > Re_lam:
        for _ in range(50):
            R_t, dR_t = resistance_gradient(Re, mu, D_t, Re_lam, Re_turb)
            r = scale * R_t
            g = j * (2.0 * Zc + r) - mag
            dg = 2.0 * Zc + r + j * scale * dR_t * 4.0 / (math.pi * D_t * mu)
            step = g / dg
            j -= step
            Re_new = reynolds(j, D_t, mu)
            if abs(step) <= 1e-13 * j or (abs(step) <= 1e-7 * j and _flow_regime(
                    Re, Re_lam, Re_turb) == _flow_regime(Re_new, Re_lam, Re_turb)):
                break
            Re = Re_new
    cap = (c_left if dc > 0.0 else c_right) / (2.0 * Zc)
    j = min(j, cap)
    return j if dc > 0.0 else -j


@jitable
def chamber_end_flow(c_arr: float, P: float, Zc: float) -> float:
    """Mass flow a line delivers into the chamber it feeds (negative: out of it), kg/s.

    ``(c_arr - P) / Z_c``, capped at Mach 1, ``c_arr / (2 Z_c)``.
    """
    q = (c_arr - P) / Zc
    cap = c_arr / (2.0 * Zc)
    return q if q < cap else cap


@jitable
def valve_node_flows(p: float, law: int, A_sup: float, A_ex: float, c_f: float, C_sup: float,
                C_ex: float, b_sup: float, b_ex: float, m: float, Ps: float, Ts: float,
                Pa: float, Ta: float, T_line: float, kappa: float, R: float, C1: float,
                C2: float, p_cr: float, b_lam: float, psi_lam: float,
                k_lk: float) -> tuple[float, float, float]:
    """Edge flows at a valve port's node pressure ``p`` (:func:`valve_end_node`, a cushion).

    Each edge by its flow law (:func:`~pneusim.model.orifice.edge_flow_gradient`): eq. (8)
    through areas ``A_sup``, ``A_ex``, or ISO 6358 with conductances ``C_sup``, ``C_ex``.
    ``psi_lam = subsonic_factor(b_lam, kappa)``. Each edge also leaks, laminar, with
    coefficient ``k_lk`` (:func:`~pneusim.model.orifice.leak_flow`), counted in its flow.

    Returns ``(q_sup, q_ex, dq/dp)``: the flow from the supply into the line, the flow from
    the line to the exhaust (kg/s) and the slope of ``q_sup - q_ex`` in ``p``, kg/(s Pa).
    """
    q_sup, _, dq_sup = edge_flow_gradient(law, A_sup, c_f, C_sup, b_sup, m, Ps, Ts, p, T_line,
                                          kappa, R, C1, C2, p_cr, b_lam, psi_lam)
    q_ex, dq_ex, _ = edge_flow_gradient(law, A_ex, c_f, C_ex, b_ex, m, p, T_line, Pa, Ta, kappa,
                                        R, C1, C2, p_cr, b_lam, psi_lam)
    q_sup += leak_flow(k_lk, Ps, p)
    q_ex += leak_flow(k_lk, p, Pa)
    return q_sup, q_ex, dq_sup - dq_ex - 4.0 * k_lk * p


@jitable
def narrow_bracket(p: float, f: float, lo: float, hi: float, tol: float
                   ) -> tuple[float, float, bool]:
    """The bracket ``[lo, hi]`` of a falling ``f``'s root, after its value ``f`` at ``p``.

    Returns ``(lo, hi, done)``: ``done`` where ``f`` is zero or the bracket is narrower than
    ``tol hi``. The node solvers' safeguarded Newton iterations share it.
    """
    if f == 0.0:
        return lo, hi, True
    if f > 0.0:
        lo = p
    else:
        hi = p
    return lo, hi, hi - lo <= tol * hi


@jitable
def valve_end_node(c_arr: float, Zc: float, law: int, A_sup: float, A_ex: float, c_f: float,
                   C_sup: float, C_ex: float, b_sup: float, b_ex: float, m: float, Ps: float,
                   Ts: float, Pa: float, Ta: float, T_line: float, kappa: float, R: float,
                   C1: float, C2: float, p_cr: float, b_lam: float,
                   k_lk: float, p_start: float = math.nan, psi_lam: float = math.nan
                   ) -> tuple[float, float, float]:
    """Pressure at the valve end of a line and the flows through the valve's two edges.

    Solves ``p = c_arr + Z_c q(p)`` with ``q(p) = q_sup(p) - q_ex(p)`` the flow into the
    line, ``q_sup`` from the supply through the supply edge and ``q_ex`` to the exhaust
    through the exhaust edge, each by the valve's flow law ``law``: eq. (8) through areas
    ``A_sup``, ``A_ex`` with discharge coefficient ``c_f``, or ISO 6358 with conductances
    ``C_sup``, ``C_ex``, critical ratios ``b_sup``, ``b_ex`` and index ``m``; ``T_line`` is the
    temperature of air leaving the line through the valve. Each edge's flow includes its
    laminar leakage, ``k_lk (P_u^2 - P_d^2)`` (0 for a tight valve). When the line would
    deliver more than Mach 1 allows, the exhaust edge passes what the line delivers: ``q``
    is held at ``-c_arr / (2 Z_c)`` at the least.

    ``f(p) = c_arr + Z_c q(p) - p`` falls strictly with ``p`` (slope ``Z_c q'(p) - 1 <= -1``),
    so the root lies within ``[c_arr / 2, max(Ps, c_arr)]`` and, from any ``p0`` there,
    between ``p0`` and ``p0 + f(p0)``. It is found by Newton's method from ``p0`` with the
    analytic slope of the flow law (:func:`~pneusim.model.orifice.edge_flow_gradient`),
    safeguarded in that bracket: a Newton step that would leave the bracket, or that does
    not shrink to half the step before the last, is replaced by bisection. It stops when the
    Newton step is below ``1e-13 p`` or the bracket narrower than that; the returned flows
    are those of the returned pressure, already computed. ``p0`` is ``p_start`` where that
    lies in the bracket above (the node's pressure at a nearby state, which the integrator
    passes on from one evaluation to the next: a few iterations fewer), else ``c_arr``.
    ``psi_lam`` is ``subsonic_factor(b_lam, kappa)``, a constant of the valve's gas (the
    model passes it on: a power less in every node); NaN: computed here.

    Returns ``(p, q_sup, q_ex)`` in Pa, kg/s, kg/s.
    """
    closed = (A_sup <= 0.0 and A_ex <= 0.0) if law == ORIFICE else (C_sup <= 0.0 and C_ex <= 0.0)
    if closed and k_lk == 0.0:
        return c_arr, 0.0, 0.0
    tol = 1e-13
    if math.isnan(psi_lam):  # once, not in every flow of the linear region
        psi_lam = subsonic_factor(b_lam, kappa)
    cap = -c_arr / (2.0 * Zc)
    top = max(Ps, c_arr)
    p = p_start if 0.5 * c_arr <= p_start <= top else c_arr  # NaN: c_arr
    q_sup, q_ex, dq = valve_node_flows(p, law, A_sup, A_ex, c_f, C_sup, C_ex, b_sup, b_ex, m,
                                       Ps, Ts, Pa, Ta, T_line, kappa, R, C1, C2, p_cr, b_lam,
                                       psi_lam, k_lk)
    q = q_sup - q_ex
    # f(p) = c_arr + Z_c max(q, cap) - p; at the cap, c_arr / 2 - p, written so (exact for
    # c_arr / 2 <= p <= c_arr) that a Newton step in the capped part lands on c_arr / 2.
    f = c_arr + Zc * q - p if q > cap else 0.5 * c_arr - p
    # f falls with slope <= -1: the root lies between p and p + f(p) (at p = c_arr, f =
    # Z_c q(c_arr)); and within [c_arr / 2, max(Ps, c_arr)].
    if f > 0.0:
        lo = p
        hi = min(p + f, top)
    else:
        lo = max(p + f, 0.5 * c_arr)
        hi = p
    # dx, dx_old: the last two steps (at first twice the bracket: the first two Newton
    # steps are bounded by the bracket alone).
    dx = dx_old = 2.0 * (hi - lo)
    for _ in range(200):
        lo, hi, done = narrow_bracket(p, f, lo, hi, tol)
        if done:
            break
        df = Zc * dq - 1.0 if q > cap else -1.0
        step = -f / df
        if abs(step) <= tol * p:
            break
        p_new = p + step
        if not (lo <= p_new <= hi) or abs(step) > 0.5 * abs(dx_old):
            p_new = 0.5 * (lo + hi)  # bisection
        dx_old, dx = dx, p_new - p
        p = p_new
        q_sup, q_ex, dq = valve_node_flows(p, law, A_sup, A_ex, c_f, C_sup, C_ex, b_sup, b_ex,
                                           m, Ps, Ts, Pa, Ta, T_line, kappa, R, C1, C2, p_cr,
                                           b_lam, psi_lam, k_lk)
        q = q_sup - q_ex
        f = c_arr + Zc * q - p if q > cap else 0.5 * c_arr - p
    if q < cap:
        q_ex = q_sup - cap
    return p, q_sup, q_ex


@jitable
def hermite_basis(s: float) -> tuple[float, float, float, float]:
    """The cubic Hermite basis at ``s`` (0 to 1 over an interval): ``(h00, h10, h01, h11)``.

    ``x(s) = h00 x_0 + h10 dt x'_0 + h01 x_1 + h11 dt x'_1`` over an interval ``dt`` long,
    from the values ``x_0, x_1`` and the slopes ``x'_0, x'_1`` at its ends.
    """
    s2 = s * s
    s3 = s2 * s
    return 2.0 * s3 - 3.0 * s2 + 1.0, s3 - 2.0 * s2 + s, -2.0 * s3 + 3.0 * s2, s3 - s2


@jitable
def wave_bracket(ts: np.ndarray, n: int, t: float
                 ) -> tuple[int, int, float, float, float, float]:
    """Where time ``t`` lies in a history's times ``ts[:n]`` (increasing), and its weights.

    Returns ``(lo, hi, h00, h10, h01, h11)``: the interval ``ts[lo]`` to ``ts[hi]`` and the
    cubic Hermite basis at ``t`` in it (:func:`hermite_basis`), from which :func:`wave_in`
    reads every wave sent at that time. Before the first time the first waves hold (the
    line at rest). A time past the last stored one is an error: no step may read a future
    value.
    """
    if t <= ts[0]:
        return 0, 0, 1.0, 0.0, 0.0, 0.0
    last = ts[n - 1]
    if t >= last:
        if t > last * (1.0 + 1e-12) + 1e-15:
            raise RuntimeError(
                "transport delay: a wave past the last computed time was asked for "
                "(a step longer than the delay)"
            )
        return n - 1, n - 1, 1.0, 0.0, 0.0, 0.0
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if ts[mid] <= t:
            lo = mid
        else:
            hi = mid
    return (lo, hi) + hermite_basis((t - ts[lo]) / (ts[hi] - ts[lo]))


@jitable
def limited_tangents(dw: float, slope_0: float, slope_1: float, dt: float
                     ) -> tuple[float, float]:
    """The tangents of an interval ``dt`` long over which a wave changes by ``dw``, Pa.

    ``dt`` times the wave's slopes at the interval's start and end (``slope_0``,
    ``slope_1``, Pa/s), limited so that the interval's cubic is monotone (Fritsch and
    Carlson, 1980): no tangent against ``dw``, and the two, per ``dw``, within a circle of
    radius 3 (``alpha^2 + beta^2 <= 9``, scaled back onto it when outside). The wave then
    stays between its values at the interval's ends, so no line end is sent a wave below
    both (a negative one, say, from a slope made steep by a stiff chamber); at an extremum
    inside an interval the cubic is as flat as a linear history.
    """
    if dw == 0.0:
        return 0.0, 0.0
    m0 = max(0.0, slope_0 * dt / dw)  # the tangents per change (the paper's alpha and
    m1 = max(0.0, slope_1 * dt / dw)  # beta), at least 0
    r = m0 * m0 + m1 * m1
    if r > 9.0:
        c = 3.0 / math.sqrt(r)
        m0 *= c
        m1 *= c
    return m0 * dw, m1 * dw


@jitable
def interval_tangents(ts: np.ndarray, ws: np.ndarray, i: int) -> None:
    """The tangents of the interval from row ``i - 1`` to row ``i`` of a history, into row ``i``.

    For each wave, ``dt`` times its slope after ``ts[i - 1]`` and before ``ts[i]`` (blocks 2
    and 1 of :data:`HISTORY_BLOCKS`), limited (:func:`limited_tangents`). Written once per
    interval, when its end is stored, so that reading the history is only the cubic's sum
    (:func:`wave_in`).
    """
    n = ws.shape[1] // HISTORY_BLOCKS
    dt = ts[i] - ts[i - 1]
    for k in range(n):
        ws[i, 3 * n + k], ws[i, 4 * n + k] = limited_tangents(
            ws[i, k] - ws[i - 1, k], ws[i - 1, 2 * n + k], ws[i, n + k], dt)


@jitable
def history_misfit(last: np.ndarray, w: np.ndarray, n: int, dt: float, s: float,
                   w_s: np.ndarray, slack: float, rtol: float, Ps: float) -> float:
    """How far the history's cubic over a step misses the waves sent inside it, per tolerance.

    The step goes from the history's last row ``last`` to the waves and slopes ``w``
    (``w[:n]``, ``w[n:2n]``) sent ``dt`` later; ``w_s`` are the waves sent at fraction
    ``s`` of it (a stage's). Each misfit is measured against ``rtol (slack Ps + |w_s|)``,
    the tolerance of a chamber's pressure (:func:`pneusim.model.layout.tolerance_weights`);
    the largest is returned. The integrators' error estimates do not see this error: to
    them the arriving waves are a given input.
    """
    h00, h10, h01, h11 = hermite_basis(s)
    worst = 0.0
    for k in range(n):
        T0, T1 = limited_tangents(w[k] - last[k], last[2 * n + k], w[n + k], dt)
        cubic = h00 * last[k] + h10 * T0 + h01 * w[k] + h11 * T1
        worst = max(worst, abs(w_s[k] - cubic) / (rtol * (slack * Ps + abs(w_s[k]))))
    return worst


@jitable
def wave_in(ws: np.ndarray, br: tuple[int, int, float, float, float, float], k: int) -> float:
    """Wave ``k`` at the bracket ``br`` of :func:`wave_bracket`, Pa.

    The cubic Hermite sum of the interval's end values and its tangents
    (:func:`interval_tangents`, kept in the row at the interval's end).
    """
    lo, hi, h00, h10, h01, h11 = br
    n = ws.shape[1] // HISTORY_BLOCKS
    return (h00 * ws[lo, k] + h01 * ws[hi, k] + h10 * ws[hi, 3 * n + k]
            + h11 * ws[hi, 4 * n + k])


@jitable
def wave_at(ts: np.ndarray, ws: np.ndarray, n: int, t: float, k: int) -> float:
    """Wave ``k`` sent at time ``t``, interpolated in a history, Pa.

    ``ts[:n]`` are the stored times (increasing), ``ws[:n]`` the rows of waves and slopes
    (:func:`wave_bracket`, :func:`wave_in`).
    """
    return wave_in(ws, wave_bracket(ts, n, t), k)


class WaveHistory:
    """Waves sent by every segment end and their slopes, at the accepted times.

    The delay reads it between the stored times as a cubic Hermite interpolant of the waves
    and their slopes (:func:`wave_at`); before the first time the first waves hold (the line
    at rest). Asking for a time past the last stored one is an error: no step may read a
    future value. A row holds the blocks of :data:`HISTORY_BLOCKS`.
    """

    def __init__(self, t0: float, w0: np.ndarray, capacity: int = 4096) -> None:
        self.n = 1
        self.n_waves = w0.size
        self.t = np.empty(capacity)
        self.w = np.zeros((capacity, HISTORY_BLOCKS * w0.size))
        self.t[0] = t0
        self.w[0, : w0.size] = w0

    def append(self, t: float, w: np.ndarray, slopes: np.ndarray) -> None:
        """Store the waves ``w`` sent at time ``t`` and their ``slopes`` (Pa/s).

        A value at the last stored time replaces it.
        """
        last = self.t[self.n - 1]
        if t < last:
            raise ValueError(f"wave history: time {t!r} precedes the last stored {last!r}")
        if t > last:
            if self.n == self.t.size:
                self.t = np.concatenate([self.t, np.empty(self.t.size)])
                self.w = np.concatenate([self.w, np.empty_like(self.w)])
            self.n += 1
        m = self.n_waves
        self.t[self.n - 1] = t
        self.w[self.n - 1, :m] = w
        self.w[self.n - 1, m: 2 * m] = slopes
        self.w[self.n - 1, 2 * m: 3 * m] = slopes
        if self.n > 1:
            interval_tangents(self.t, self.w, self.n - 1)

    def restart(self, slopes: np.ndarray) -> None:
        """The waves' slopes after the last stored time: those of a switch made there."""
        self.w[self.n - 1, 2 * self.n_waves: 3 * self.n_waves] = slopes

    @property
    def t_last(self) -> float:
        """The last stored time, s."""
        return float(self.t[self.n - 1])

    def at(self, t: float, k: int) -> float:
        """Wave ``k`` sent at time ``t`` (cubic Hermite interpolation), Pa."""
        return float(wave_at(self.t, self.w, self.n, t, k))
