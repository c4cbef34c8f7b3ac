"""The assembled system: state vector, right-hand side and the waves the tubes send.

Everything here is plain arithmetic over floats and arrays (the parameters arrive as a
:class:`Constants` named tuple of floats), so that compiling it is a compile step.

Continuous state ``y`` (SI units), index constants ``I_*``:

====  =========  ======================================================  ========
idx   name       meaning                                                 unit
====  =========  ======================================================  ========
0     x          piston position (0 mid-stroke, + extends)               m
1     v          piston velocity                                         m/s
2     x_s        spool position (+ connects supply to chamber 1)         m
3     v_s        spool velocity                                          m/s
4     m1         air in chamber 1 (cap side)                             kg
5     U1         internal energy of chamber 1's air, m1 c_v T1           J
6     m2         air in chamber 2 (rod side)                             kg
7     U2         internal energy of chamber 2's air, m2 c_v T2           J
8     m_sup1     air from the supply through chamber 1's supply edge    kg
9     m_ex1      air to the exhaust through chamber 1's exhaust edge    kg
10    m_sup2     air from the supply through chamber 2's supply edge    kg
11    m_ex2      air to the exhaust through chamber 2's exhaust edge    kg
12    m_in1      air delivered into chamber 1 by its tube (or valve)    kg
13    m_in2      air delivered into chamber 2 by its tube (or valve)    kg
14    m_br       air moved from chamber 1 to chamber 2 by the bridge    kg
15    Q1         heat from the wall into chamber 1's gas                 J
16    Q2         heat from the wall into chamber 2's gas                 J
====  =========  ======================================================  ========

Rows 8-16 are integrals of flows (quadratures): they feed nothing back. Chamber masses and
energies are states, so the air accounting balances by construction (to rounding) on any
integrator. Pressures and temperatures follow from them (:func:`chamber_states`).

Discrete state ``d`` (floats), index constants ``D_*``: piston mode and breakaway
direction, spool mode and direction (:mod:`pneusim.friction`), the valve command ``u``, and
the bridge's last command (target opening, opening when commanded, time of command).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from . import bridging_valve, chambers, control_valve, cylinder, friction, tubes
from ._jit import jitable
from .orifice import flow_constants, signed_flow
from .params import System

I_X, I_V, I_XS, I_VS, I_M1, I_U1, I_M2, I_U2 = range(8)
I_MSUP1, I_MEX1, I_MSUP2, I_MEX2, I_MIN1, I_MIN2, I_MBR, I_Q1, I_Q2 = range(8, 17)
NY = 17
STATE_NAMES = ("x", "v", "x_s", "v_s", "m1", "U1", "m2", "U2", "m_sup1", "m_ex1", "m_sup2",
               "m_ex2", "m_in1", "m_in2", "m_br", "Q1", "Q2")

D_PMODE, D_PS, D_SMODE, D_SS, D_U, D_BCMD, D_BSTART, D_TCMD = range(8)
ND = 8

# Algebraic outputs of evaluate(), index constants O_*.
(O_PV1, O_PV2, O_QSUP1, O_QEX1, O_QSUP2, O_QEX2, O_QIN1, O_QIN2, O_QBR, O_B, O_FF,
 O_FNET, O_V1, O_V2, O_P1, O_T1, O_P2, O_T2) = range(18)
NO = 18



class Constants(NamedTuple):
    """Every number the right-hand side needs, in SI units, derived once from a System."""

    R: float
    kappa: float
    mu: float
    c_p: float
    k_gas: float
    C1: float
    C2: float
    p_cr: float
    Pa: float
    Ta: float
    Ps: float
    Ts: float
    D: float
    d: float
    L: float
    A1: float
    A2: float
    Ar: float
    V01: float
    V02: float
    M: float
    F_L: float
    F_stick: float
    F_slip: float
    dV: float
    beta: float
    model: int
    h: float
    T_w: float
    alpha_in: float
    alpha_out: float
    alpha: float
    n_h: float
    R_h: float
    p_w: float
    c_f: float
    x_s_max: float
    M_s: float
    k_s: float
    c_s: float
    F_fs: float
    dV_s: float
    K_f: float
    b_lam: float
    has_tube: bool
    L_t: float
    D_t: float
    A_t: float
    n_seg: int
    c_w: float
    Zc: float
    tau: float
    Re_lam: float
    Re_turb: float
    A_b: float
    c_fb: float
    t_sw: float


def build_constants(system: System) -> Constants:
    """Derive the right-hand side's constants from a validated system."""
    g, cyl, tb = system.gas, system.cylinder, system.tube
    C1, C2, p_cr = flow_constants(g.kappa, g.R)
    T_w = system.chamber.T_w
    A_t = math.pi * tb.D_t**2 / 4.0
    c_w = tubes.wave_speed(g.R, T_w, g.kappa, tb.wave_speed == "adiabatic")
    return Constants(
        R=g.R, kappa=g.kappa, mu=g.mu, c_p=g.c_p, k_gas=g.k, C1=C1, C2=C2, p_cr=p_cr,
        Pa=system.ambient.Pa, Ta=system.ambient.T, Ps=system.supply.Ps, Ts=system.supply.T,
        D=cyl.D, d=cyl.d, L=cyl.L, A1=cyl.A1, A2=cyl.A2, Ar=cyl.Ar, V01=cyl.V01, V02=cyl.V02,
        M=cyl.M_p + system.load.M_L, F_L=system.load.F_L,
        F_stick=system.friction.F_stick, F_slip=system.friction.F_slip,
        dV=system.friction.dV, beta=system.friction.beta,
        model=chambers.MODELS[system.chamber.model], h=system.chamber.h, T_w=T_w,
        alpha_in=system.chamber.alpha_in, alpha_out=system.chamber.alpha_out,
        alpha=system.chamber.alpha,
        n_h=float(system.valve.n_h), R_h=system.valve.R_h, p_w=system.valve.p_w,
        c_f=system.valve.c_f, x_s_max=system.valve.x_s_max, M_s=system.valve.M_s,
        k_s=system.valve.k_s, c_s=system.valve.c_s, F_fs=system.valve.F_fs,
        dV_s=system.valve.dV_s, K_f=system.valve.K_f, b_lam=system.valve.b_lam,
        has_tube=tb.L_t > 0.0, L_t=tb.L_t, D_t=tb.D_t, A_t=A_t, n_seg=tb.segments,
        c_w=c_w, Zc=c_w / A_t, tau=tb.L_t / (tb.segments * c_w) if tb.L_t > 0 else 0.0,
        Re_lam=tb.Re_lam, Re_turb=tb.Re_turb,
        A_b=system.bridge.A_b, c_fb=system.bridge.c_f, t_sw=system.bridge.t_sw,
    )


def n_waves(k: Constants) -> int:
    """Number of waves in the history: two per segment end pair, two tubes."""
    return 4 * k.n_seg if k.has_tube else 0


@jitable
def valve_areas(x_s: float, k: Constants) -> tuple[float, float, float, float]:
    """The four metering-edge areas ``(A_sup1, A_ex1, A_sup2, A_ex2)``, m^2."""
    return (control_valve.area_in(x_s, k.p_w, k.R_h, k.n_h),
            control_valve.area_ex(x_s, k.p_w, k.R_h, k.n_h),
            control_valve.area_in(-x_s, k.p_w, k.R_h, k.n_h),
            control_valve.area_ex(-x_s, k.p_w, k.R_h, k.n_h))


@jitable
def bridge_opening(t: float, d: np.ndarray, k: Constants) -> float:
    """The bridge's opening ``b(t)`` from its last command, -."""
    return bridging_valve.opening(t, d[D_TCMD], d[D_BCMD], d[D_BSTART], k.t_sw)


@jitable
def chamber_states(y: np.ndarray, k: Constants) -> tuple[float, float, float, float, float,
                                                        float]:
    """``(P1, T1, P2, T2, V1, V2)`` from the state (masses, energies, piston position)."""
    V1, V2 = cylinder.volumes(y[I_X], k.L, k.A1, k.A2, k.V01, k.V02)
    P1, T1 = chambers.state_of(k.model, y[I_M1], y[I_U1], V1, k.R, k.kappa, k.T_w)
    P2, T2 = chambers.state_of(k.model, y[I_M2], y[I_U2], V2, k.R, k.kappa, k.T_w)
    return P1, T1, P2, T2, V1, V2


@jitable
def initial_state(y: np.ndarray, k: Constants, P1: float, T1: float, P2: float,
                  T2: float) -> None:
    """Set the chamber states of ``y`` from pressures and temperatures.

    The piston position must already be set; the isothermal and polytropic models take
    ``T = T_w``.
    """
    if k.model != chambers.THERMAL:
        T1 = k.T_w
        T2 = k.T_w
    V1, V2 = cylinder.volumes(y[I_X], k.L, k.A1, k.A2, k.V01, k.V02)
    c_v = k.R / (k.kappa - 1.0)
    y[I_M1] = P1 * V1 / (k.R * T1)
    y[I_U1] = y[I_M1] * c_v * T1
    y[I_M2] = P2 * V2 / (k.R * T2)
    y[I_U2] = y[I_M2] * c_v * T2


@jitable
def net_piston_force(y: np.ndarray, v: float, k: Constants) -> float:
    """Every force on the piston but Coulomb friction at state ``y`` and velocity ``v``, N."""
    P1, _, P2, _, _, _ = chamber_states(y, k)
    return cylinder.net_force(P1, P2, v, k.Pa, k.A1, k.A2, k.Ar, k.beta, k.F_L)


@jitable
def _line_exit_temperature(T_in: float, q: float, k: Constants) -> float:
    """Temperature at which air that entered a tube at ``T_in`` leaves it, K."""
    return tubes.exit_temperature(T_in, k.T_w, q, k.L_t, k.D_t, k.mu, k.c_p, k.k_gas,
                                  k.Re_lam, k.Re_turb)


@jitable
def _valve_inflow_temperature(q_sup: float, q_ex: float, k: Constants) -> float:
    """Temperature of the air the valve pushes into a tube (supply and/or ambient), K."""
    a = q_sup if q_sup > 0.0 else 0.0
    b = -q_ex if q_ex < 0.0 else 0.0
    if a + b == 0.0:
        return k.T_w
    return (a * k.Ts + b * k.Ta) / (a + b)


@jitable
def evaluate(t: float, y: np.ndarray, k: Constants, d: np.ndarray, ht: np.ndarray,
             hw: np.ndarray, hn: int, dy: np.ndarray, out: np.ndarray) -> None:
    """Fill ``dy`` with the state derivatives and ``out`` with the algebraic outputs.

    Assembles eq. (1) (piston and load with stick-slip and stops), eq. (7) (spool), eq.
    (8)-(11) (metering edges), the tubes (eq. 3-6), the bridge and the chamber model.
    ``ht[:hn]``, ``hw[:hn]`` are the tubes' wave history (times, waves; unused without tubes).
    """
    x, v, x_s, v_s = y[I_X], y[I_V], y[I_XS], y[I_VS]
    P1, T1, P2, T2, V1, V2 = chamber_states(y, k)
    A_s1, A_e1, A_s2, A_e2 = valve_areas(x_s, k)

    # Valve edges and tubes: flow delivered into each chamber and the temperature it brings.
    m_in1 = H_in1 = m_out1 = 0.0
    m_in2 = H_in2 = m_out2 = 0.0
    if k.has_tube:
        N = k.n_seg
        tq = t - k.tau
        c1v = tubes.wave_at(ht, hw, hn, tq, N)
        c1c = tubes.wave_at(ht, hw, hn, tq, N - 1)
        c2v = tubes.wave_at(ht, hw, hn, tq, 3 * N)
        c2c = tubes.wave_at(ht, hw, hn, tq, 3 * N - 1)
        q1 = tubes.chamber_end_flow(c1c, P1, k.Zc)
        q2 = tubes.chamber_end_flow(c2c, P2, k.Zc)
        # Air leaving a chamber reaches the valve warmed or cooled by the tube's wall.
        Tv1 = _line_exit_temperature(T1, q1, k)
        Tv2 = _line_exit_temperature(T2, q2, k)
        pv1, qs1, qe1 = tubes.valve_end_node(c1v, k.Zc, A_s1, A_e1, k.c_f, k.Ps, k.Ts, k.Pa,
                                             k.Ta, Tv1, k.kappa, k.C1, k.C2, k.p_cr, k.b_lam)
        pv2, qs2, qe2 = tubes.valve_end_node(c2v, k.Zc, A_s2, A_e2, k.c_f, k.Ps, k.Ts, k.Pa,
                                             k.Ta, Tv2, k.kappa, k.C1, k.C2, k.p_cr, k.b_lam)
        if q1 > 0.0:
            m_in1 += q1
            H_in1 += q1 * _line_exit_temperature(_valve_inflow_temperature(qs1, qe1, k), q1, k)
        else:
            m_out1 -= q1
        if q2 > 0.0:
            m_in2 += q2
            H_in2 += q2 * _line_exit_temperature(_valve_inflow_temperature(qs2, qe2, k), q2, k)
        else:
            m_out2 -= q2
    else:
        pv1, pv2 = P1, P2
        qs1 = signed_flow(A_s1, k.c_f, k.Ps, k.Ts, P1, T1, k.kappa, k.C1, k.C2, k.p_cr, k.b_lam)
        qe1 = signed_flow(A_e1, k.c_f, P1, T1, k.Pa, k.Ta, k.kappa, k.C1, k.C2, k.p_cr, k.b_lam)
        qs2 = signed_flow(A_s2, k.c_f, k.Ps, k.Ts, P2, T2, k.kappa, k.C1, k.C2, k.p_cr, k.b_lam)
        qe2 = signed_flow(A_e2, k.c_f, P2, T2, k.Pa, k.Ta, k.kappa, k.C1, k.C2, k.p_cr, k.b_lam)
        q1 = qs1 - qe1
        q2 = qs2 - qe2
        for qs, qe, idx in ((qs1, qe1, 1), (qs2, qe2, 2)):
            mi = hi = mo = 0.0
            if qs > 0.0:
                mi += qs
                hi += qs * k.Ts
            else:
                mo -= qs
            if qe < 0.0:
                mi -= qe
                hi -= qe * k.Ta
            else:
                mo += qe
            if idx == 1:
                m_in1, H_in1, m_out1 = mi, hi, mo
            else:
                m_in2, H_in2, m_out2 = mi, hi, mo

    # Bridge, chamber 1 to chamber 2.
    b = bridge_opening(t, d, k)
    qbr = bridging_valve.bridge_flow(b, k.A_b, k.c_fb, P1, T1, P2, T2, k.kappa, k.C1, k.C2,
                                     k.p_cr, k.b_lam)
    if qbr > 0.0:
        m_out1 += qbr
        m_in2 += qbr
        H_in2 += qbr * T1
    else:
        m_in1 -= qbr
        H_in1 -= qbr * T2
        m_out2 -= qbr

    # Chambers.
    mode = int(d[D_PMODE])
    held = mode == friction.HELD or mode == friction.LOCKED
    vp = 0.0 if held else v
    if k.model == chambers.THERMAL:
        Aw1, Aw2 = cylinder.wall_areas(x, k.L, k.D, k.d, k.A1, k.A2, k.V01, k.V02)
        Qd1 = chambers.heat_flow(k.h, Aw1, k.T_w, T1)
        Qd2 = chambers.heat_flow(k.h, Aw2, k.T_w, T2)
    else:
        Qd1 = Qd2 = 0.0
    dm1, dU1 = chambers.mass_energy_rates(k.model, P1, T1, V1, k.A1 * vp, m_in1, H_in1,
                                          m_out1, Qd1, k.R, k.kappa, k.T_w, k.alpha_in,
                                          k.alpha_out, k.alpha)
    dm2, dU2 = chambers.mass_energy_rates(k.model, P2, T2, V2, -k.A2 * vp, m_in2, H_in2,
                                          m_out2, Qd2, k.R, k.kappa, k.T_w, k.alpha_in,
                                          k.alpha_out, k.alpha)

    # Piston and load, eq. (1); spool, eq. (7).
    F_net = cylinder.net_force(P1, P2, vp, k.Pa, k.A1, k.A2, k.Ar, k.beta, k.F_L)
    s = d[D_PS]
    F_f = friction.friction_force(mode, s, vp, F_net, k.F_stick, k.F_slip)
    a = friction.acceleration(mode, s, vp, F_net, k.F_stick, k.F_slip, k.M)
    smode = int(d[D_SMODE])
    vs = 0.0 if smode == friction.HELD else v_s
    F_s = control_valve.spool_force(x_s, vs, d[D_U], k.k_s, k.c_s, k.K_f)
    a_s = friction.acceleration(smode, d[D_SS], vs, F_s, k.F_fs, k.F_fs, k.M_s)

    dy[I_X] = vp
    dy[I_V] = a
    dy[I_XS] = vs
    dy[I_VS] = a_s
    dy[I_M1] = dm1
    dy[I_U1] = dU1
    dy[I_M2] = dm2
    dy[I_U2] = dU2
    dy[I_MSUP1] = qs1
    dy[I_MEX1] = qe1
    dy[I_MSUP2] = qs2
    dy[I_MEX2] = qe2
    dy[I_MIN1] = q1
    dy[I_MIN2] = q2
    dy[I_MBR] = qbr
    dy[I_Q1] = Qd1
    dy[I_Q2] = Qd2

    out[O_PV1] = pv1
    out[O_PV2] = pv2
    out[O_QSUP1] = qs1
    out[O_QEX1] = qe1
    out[O_QSUP2] = qs2
    out[O_QEX2] = qe2
    out[O_QIN1] = q1
    out[O_QIN2] = q2
    out[O_QBR] = qbr
    out[O_B] = b
    out[O_FF] = F_f
    out[O_FNET] = F_net
    out[O_V1] = V1
    out[O_V2] = V2
    out[O_P1] = P1
    out[O_T1] = T1
    out[O_P2] = P2
    out[O_T2] = T2


@jitable
def emitted_waves(t: float, k: Constants, ht: np.ndarray, hw: np.ndarray, hn: int,
                  out: np.ndarray, w: np.ndarray) -> None:
    """Fill ``w`` with the waves every segment end sends at time ``t``.

    ``out`` must hold :func:`evaluate`'s outputs at time ``t``. Layout per tube (offset
    ``2 N`` for tube 2): ``w[k]`` leaves segment ``k`` towards the chamber, ``w[N + k]``
    leaves it towards the valve.
    """
    N = k.n_seg
    tq = t - k.tau
    T_line = k.T_w
    for tube in range(2):
        o = 2 * N * tube
        q_line = (out[O_QSUP1] - out[O_QEX1]) if tube == 0 else (out[O_QSUP2] - out[O_QEX2])
        q_ch = out[O_QIN1] if tube == 0 else out[O_QIN2]
        c_valve = tubes.wave_at(ht, hw, hn, tq, o + N)
        c_chamber = tubes.wave_at(ht, hw, hn, tq, o + N - 1)
        w[o] = c_valve + 2.0 * k.Zc * q_line
        w[o + 2 * N - 1] = c_chamber - 2.0 * k.Zc * q_ch
        for j in range(N - 1):
            c_left = tubes.wave_at(ht, hw, hn, tq, o + j)
            c_right = tubes.wave_at(ht, hw, hn, tq, o + N + j + 1)
            qj = tubes.junction_flow(c_left, c_right, k.Zc, N - 1, k.L_t, k.D_t, k.A_t, k.mu,
                                     k.R, T_line, k.Re_lam, k.Re_turb)
            w[o + N + j] = c_left - 2.0 * k.Zc * qj
            w[o + j + 1] = c_right + 2.0 * k.Zc * qj


def initial_waves(k: Constants, P1: float, P2: float) -> np.ndarray:
    """Waves of two lines at rest at their chambers' pressures."""
    N = k.n_seg
    w = np.empty(4 * N)
    w[: 2 * N] = P1
    w[2 * N:] = P2
    return w


def tube_content(k: Constants, P: float) -> float:
    """Air a line at rest at pressure ``P`` holds, ``P A_t L_t / c^2``, kg.

    With the isothermal wave speed this is ``P V_t / (R T_w)``.
    """
    return P * k.A_t * k.L_t / (k.c_w * k.c_w) if k.has_tube else 0.0


@jitable
def body_events(y: np.ndarray, k: Constants, d: np.ndarray, g: np.ndarray) -> None:
    """Event functions of the piston (``g[0:5]``) and the spool (``g[5:10]``)."""
    mode = int(d[D_PMODE])
    held = mode == friction.HELD or mode == friction.LOCKED
    v = 0.0 if held else y[I_V]
    F_net = net_piston_force(y, v, k)
    friction.event_values_into(g[0:friction.N_EVENTS], mode, d[D_PS], y[I_X], v, F_net,
                               -0.5 * k.L, 0.5 * k.L, k.F_stick, k.dV)
    smode = int(d[D_SMODE])
    vs = 0.0 if smode == friction.HELD else y[I_VS]
    F_s = control_valve.spool_force(y[I_XS], vs, d[D_U], k.k_s, k.c_s, k.K_f)
    friction.event_values_into(g[friction.N_EVENTS:2 * friction.N_EVENTS], smode, d[D_SS],
                               y[I_XS], vs, F_s, -k.x_s_max, k.x_s_max, k.F_fs, k.dV_s)


SIGNAL_INDEX = {"x": 0, "v": 1, "speed": 2, "P1": 3, "P2": 4, "dP": 5, "x_s": 6}
"""Index of each condition signal of :mod:`pneusim.scenario`."""


@jitable
def signal_value(signal: int, y: np.ndarray, d: np.ndarray, k: Constants) -> float:
    """Value of a condition signal (index into :data:`SIGNAL_INDEX`) in state ``y``."""
    held = int(d[D_PMODE]) == friction.HELD or int(d[D_PMODE]) == friction.LOCKED
    v = 0.0 if held else y[I_V]
    if signal == 0:
        return y[I_X]
    if signal == 1:
        return v
    if signal == 2:
        return abs(v)
    if signal == 6:
        return y[I_XS]
    P1, _, P2, _, _, _ = chamber_states(y, k)
    if signal == 3:
        return P1
    if signal == 4:
        return P2
    return P1 - P2


@jitable
def set_commands(t: float, y: np.ndarray, d: np.ndarray, k: Constants, u: float,
                 bridge: int) -> None:
    """Set the valve command ``u`` (NaN: keep) and the bridge (-1 keep, 0 close, 1 open).

    A bridge command that repeats the last one changes nothing; a new one starts the
    opening ramp from the present opening. Held bodies then break away where the new
    forces say so.
    """
    if not math.isnan(u):
        d[D_U] = u
    if bridge >= 0 and float(bridge) != d[D_BCMD]:
        b_now = bridge_opening(t, d, k)
        d[D_BSTART] = b_now
        d[D_TCMD] = t
        d[D_BCMD] = float(bridge)
    settle_modes(y, d, k)


@jitable
def settle_modes(y: np.ndarray, d: np.ndarray, k: Constants) -> None:
    """Make the bodies' modes consistent with the present forces (at every restart).

    Moving bodies switch where the new forces say so (:func:`friction.restart_mode`); held
    bodies (piston, spool) break away at once where the forces exceed sticking
    (:func:`friction.settle`).
    """
    mode = int(d[D_PMODE])
    if mode == friction.BAND or mode == friction.SLIP:
        F = net_piston_force(y, y[I_V], k)
        mode, s, y[I_V] = friction.restart_mode(mode, d[D_PS], y[I_V], F, k.F_stick,
                                                k.F_slip, k.dV)
        d[D_PMODE] = mode
        d[D_PS] = s
    if int(d[D_PMODE]) == friction.HELD:
        F = net_piston_force(y, 0.0, k)
        mode, s = friction.settle(friction.HELD, d[D_PS], y[I_X], F, -0.5 * k.L, 0.5 * k.L,
                                  k.F_stick)
        d[D_PMODE] = mode
        d[D_PS] = s
    smode = int(d[D_SMODE])
    if smode == friction.BAND or smode == friction.SLIP:
        F = control_valve.spool_force(y[I_XS], y[I_VS], d[D_U], k.k_s, k.c_s, k.K_f)
        smode, s, y[I_VS] = friction.restart_mode(smode, d[D_SS], y[I_VS], F, k.F_fs, k.F_fs,
                                                  k.dV_s)
        d[D_SMODE] = smode
        d[D_SS] = s
    if int(d[D_SMODE]) == friction.HELD:
        F = control_valve.spool_force(y[I_XS], 0.0, d[D_U], k.k_s, k.c_s, k.K_f)
        mode, s = friction.settle(friction.HELD, d[D_SS], y[I_XS], F, -k.x_s_max, k.x_s_max,
                                  k.F_fs)
        d[D_SMODE] = mode
        d[D_SS] = s


@jitable
def apply_body_event(ie: int, y: np.ndarray, d: np.ndarray, k: Constants) -> None:
    """Switch the mode of the piston (events 0-4) or the spool (5-9) after event ``ie``.

    Sets the velocity to zero where the body sticks or hits a stop, puts it exactly on the
    stop, or exactly on the band edge when it starts to slide.
    """
    spool = ie >= friction.N_EVENTS
    ev = ie - friction.N_EVENTS if spool else ie
    im = D_SMODE if spool else D_PMODE
    isg = D_SS if spool else D_PS
    ix = I_XS if spool else I_X
    iv = I_VS if spool else I_V
    lim = k.x_s_max if spool else 0.5 * k.L
    F_stick = k.F_fs if spool else k.F_stick
    dV = k.dV_s if spool else k.dV
    mode = int(d[im])
    if spool:
        F = control_valve.spool_force(y[ix], y[iv], d[D_U], k.k_s, k.c_s, k.K_f)
    else:
        F = net_piston_force(y, y[iv], k)
    new_mode, s, stop = friction.transition(mode, d[isg], ev, y[iv], F, F_stick)
    if stop:
        y[iv] = 0.0
    if ev == 3 and mode != friction.HELD:
        y[ix] = lim
    elif ev == 4 and mode != friction.HELD:
        y[ix] = -lim
    elif new_mode == friction.SLIP and mode == friction.BAND:
        y[iv] = dV if y[iv] >= 0.0 else -dV
    d[im] = new_mode
    d[isg] = s


@jitable
def hold_still(y_new: np.ndarray, y_old: np.ndarray, d: np.ndarray) -> None:
    """Keep held bodies exactly where they are (no drift by rounding in a step)."""
    if int(d[D_PMODE]) == friction.HELD or int(d[D_PMODE]) == friction.LOCKED:
        y_new[I_X] = y_old[I_X]
        y_new[I_V] = 0.0
    if int(d[D_SMODE]) == friction.HELD:
        y_new[I_XS] = y_old[I_XS]
        y_new[I_VS] = 0.0
