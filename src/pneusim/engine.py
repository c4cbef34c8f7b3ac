"""The compiled engine: the same model, integrated in machine code.

The right-hand side, the mode switches and the condition signals are those of
:mod:`pneusim.system` (one copy of every equation, marked ``jitable``); this module adds,
compiled with numba, what the reference path takes from scipy and Python:

- the integrator: TR-BDF2 (a trapezoidal stage to ``t + gamma h`` and a BDF2 stage to
  ``t + h``, ``gamma = 2 - sqrt(2)``), L-stable, second order, both stages solved by a
  simplified Newton iteration with the same matrix ``I - (gamma / 2) h J``; the local error
  ``(-3 gamma^2 + 4 gamma - 2) / (12 (2 - gamma)) h^3 y'''`` is estimated from the three
  slopes of the step and filtered through that matrix (Hosea and Shampine, 1996); the
  trapezoidal stage's slope comes from its own equation rather than a new evaluation; the
  Jacobian is a forward difference over the eight states that feed back, refreshed only
  when Newton converges slowly, and the matrix is kept when the step would grow by less
  than 20 %; the quadratures (air and heat integrals) ride along; a run counts its
  steps, rejected steps, right-hand-side evaluations and Jacobians;
- cubic Hermite dense output, on which every switch is located (Illinois method) and the
  output grid is sampled;
- the transport-delay history of the tubes in preallocated arrays, trimmed to what the
  delay still needs so that memory does not grow with the length of a run;
- the conditions that end a step and the bridge's ramp, located as in
  :mod:`pneusim.solver`; the steps themselves, and the samples of a controller, are driven
  by :func:`pneusim.solver.drive`, each stretch of held commands one call of the compiled
  :func:`integrate_span`, which keeps the run's state (and the delay history) between calls.

Failures come back as a status code with the time and the state, raised by the Python
wrapper as :class:`~pneusim.solver.SimulationError`.
"""

from __future__ import annotations

import math

import numpy as np

from . import bridging_valve, friction
from . import system as sysm
from ._cache import announce, compiled, recovering
from .params import System
from .scenario import Scenario
from .solver import SolverOptions, StepRecord, state_scales
from .system import (
    D_BCMD,
    D_BSTART,
    D_TCMD,
    I_M1,
    I_M2,
    I_U1,
    I_U2,
    ND,
    NO,
    NY,
)
from .tubes import WAVE_H_MIN, WAVE_STEP

GAMMA = 2.0 - math.sqrt(2.0)
DG = 0.5 * GAMMA
A_Z = 1.0 / (GAMMA * (2.0 - GAMMA))
B_Y = (1.0 - GAMMA) ** 2 / (GAMMA * (2.0 - GAMMA))
C_ERR = (-3.0 * GAMMA**2 + 4.0 * GAMMA - 2.0) / (12.0 * (2.0 - GAMMA))
N_DYN = 8
N_EV = 2 * friction.N_EVENTS + 1
NEWTON_TOL = 0.03
NEWTON_MAXIT = 7


OK = 0
E_NONFINITE = 1
E_PRESSURE = 2
E_TEMPERATURE = 3
E_MAXSTEPS = 4
E_STEPSIZE = 5
E_CHATTER = 6
REASONS = {
    E_NONFINITE: "the state is not finite",
    E_PRESSURE: "a chamber pressure fell to zero or below",
    E_TEMPERATURE: "a chamber temperature fell to zero or below",
    E_MAXSTEPS: "more than the allowed number of integration steps",
    E_STEPSIZE: "the step size fell below the smallest the integrator can take",
    E_CHATTER: "switching without end (chattering)",
}

@compiled()
def _wnorm(v: np.ndarray, w: np.ndarray) -> float:
    s = 0.0
    for i in range(v.size):
        q = v[i] / w[i]
        s += q * q
    return math.sqrt(s / v.size)


@compiled()
def _jacobian(t, y, f0, k, d, ht, hw, hn, scale, J, yp, dy, out):
    """Forward-difference Jacobian of the right-hand side over the feedback states."""
    for j in range(NY):
        yp[j] = y[j]
    for j in range(N_DYN):
        hj = 1.5e-8 * max(abs(y[j]), scale[j])
        yp[j] = y[j] + hj
        sysm.evaluate(t, yp, k, d, ht, hw, hn, dy, out)
        for i in range(NY):
            J[i, j] = (dy[i] - f0[i]) / hj
        yp[j] = y[j]


@compiled()
def _newton_matrix(J, h, Minv_dd, C):
    """Inverse of ``I - DG h J``, using its block form (quadrature columns are zero).

    ``M = [[A, 0], [-DG h J_qd, I]]``: ``M^-1 r = (A^-1 r_d, r_q + DG h J_qd A^-1 r_d)``.
    Stores ``A^-1`` and ``DG h J_qd``.
    """
    A = np.eye(N_DYN)
    for i in range(N_DYN):
        for j in range(N_DYN):
            A[i, j] -= DG * h * J[i, j]
    Minv_dd[:, :] = np.linalg.inv(A)
    for i in range(NY - N_DYN):
        for j in range(N_DYN):
            C[i, j] = DG * h * J[N_DYN + i, j]


@compiled()
def _solve(Minv_dd, C, r, x):
    """``x = (I - DG h J)^-1 r`` with the stored block inverse."""
    for i in range(N_DYN):
        s = 0.0
        for j in range(N_DYN):
            s += Minv_dd[i, j] * r[j]
        x[i] = s
    for i in range(NY - N_DYN):
        s = r[N_DYN + i]
        for j in range(N_DYN):
            s += C[i, j] * x[j]
        x[N_DYN + i] = s


@compiled()
def _hermite(s, h, y0, f0, y1, f1, out):
    """Cubic Hermite interpolant at ``t0 + s h`` (held bodies stay exactly put)."""
    s2 = s * s
    s3 = s2 * s
    h00 = 2.0 * s3 - 3.0 * s2 + 1.0
    h10 = s3 - 2.0 * s2 + s
    h01 = -2.0 * s3 + 3.0 * s2
    h11 = s3 - s2
    for i in range(y0.size):
        out[i] = h00 * y0[i] + h10 * h * f0[i] + h01 * y1[i] + h11 * h * f1[i]
    if f0[0] == 0.0 and f1[0] == 0.0:
        out[0] = y0[0]
    if f0[2] == 0.0 and f1[2] == 0.0:
        out[2] = y0[2]


@compiled()
def _newton(ts, x, b, h, k, d, ht, hw, hn, Minv, C, wt, fx, out, r, delta):
    """Solve ``x = b + DG h f(ts, x)`` by simplified Newton, in place; ``(converged, iters)``.

    Converged when the weighted correction falls below ``NEWTON_TOL``; abandoned when it
    stops shrinking fast enough or is not finite.
    """
    nrm_prev = 0.0
    for it in range(NEWTON_MAXIT):
        sysm.evaluate(ts, x, k, d, ht, hw, hn, fx, out)
        for i in range(NY):
            r[i] = -(x[i] - b[i] - DG * h * fx[i])
        _solve(Minv, C, r, delta)
        for i in range(NY):
            x[i] += delta[i]
        nrm = _wnorm(delta, wt)
        if not math.isfinite(nrm):
            return False, it + 1
        if nrm < NEWTON_TOL:
            return True, it + 1
        if it > 0 and nrm > 0.9 * nrm_prev:
            return False, it + 1
        nrm_prev = nrm
    return False, NEWTON_MAXIT


@compiled()
def _events(y, k, d, sig, sign, thr, g):
    sysm.body_events(y, k, d, g)
    if sig >= 0:
        g[N_EV - 1] = sign * (sysm.signal_value(sig, y, d, k) - thr)
    else:
        g[N_EV - 1] = friction.INACTIVE


@compiled()
def _check(y):
    """Status of a state: finite, with air (so pressure) and energy (so temperature) left."""
    for i in range(y.size):
        if not math.isfinite(y[i]):
            return E_NONFINITE
    if y[I_M1] <= 0.0 or y[I_M2] <= 0.0:
        return E_PRESSURE
    if y[I_U1] <= 0.0 or y[I_U2] <= 0.0:
        return E_TEMPERATURE
    return OK


@compiled()
def _store_waves(t, ht, hw, hn, w, tau_keep):
    """Append the waves ``w`` sent at ``t``; trim or grow the history when it is full.

    Returns ``(ht, hw, hn)`` (new arrays when grown).
    """
    if hn > 0 and t <= ht[hn - 1]:
        for j in range(w.size):
            hw[hn - 1, j] = w[j]
        return ht, hw, hn
    if hn == ht.size:
        # Keep the last point before t - tau_keep and everything after it.
        i0 = 0
        while i0 + 1 < hn and ht[i0 + 1] <= t - tau_keep:
            i0 += 1
        if i0 > 0:
            m = hn - i0
            for i in range(m):
                ht[i] = ht[i0 + i]
                for j in range(w.size):
                    hw[i, j] = hw[i0 + i, j]
            hn = m
        else:
            ht2 = np.empty(2 * ht.size)
            hw2 = np.empty((2 * ht.size, w.size))
            ht2[:hn] = ht[:hn]
            hw2[:hn, :] = hw[:hn, :]
            ht = ht2
            hw = hw2
    ht[hn] = t
    for j in range(w.size):
        hw[hn, j] = w[j]
    return ht, hw, hn + 1


@compiled()
def _record(t, y, k, d, ht, hw, hn, step, rec_t, rec_y, rec_o, rec_d, rec_s, nrec, dy, out):
    """Append one output row; returns the (possibly grown) arrays and the new count."""
    if nrec == rec_t.size:
        n2 = 2 * rec_t.size
        rt = np.empty(n2)
        ry = np.empty((n2, NY))
        ro = np.empty((n2, NO))
        rd = np.empty((n2, ND))
        rs = np.empty(n2, dtype=np.int64)
        rt[:nrec] = rec_t[:nrec]
        ry[:nrec] = rec_y[:nrec]
        ro[:nrec] = rec_o[:nrec]
        rd[:nrec] = rec_d[:nrec]
        rs[:nrec] = rec_s[:nrec]
        rec_t, rec_y, rec_o, rec_d, rec_s = rt, ry, ro, rd, rs
    sysm.evaluate(t, y, k, d, ht, hw, hn, dy, out)
    rec_t[nrec] = t
    rec_y[nrec, :] = y
    rec_o[nrec, :] = out
    rec_d[nrec, :] = d
    rec_s[nrec] = step
    return rec_t, rec_y, rec_o, rec_d, rec_s, nrec + 1


@compiled()
def _record_span(t, t_b, h, y, f0, y1, f1, k, d, ht, hw, hn, step, dt_out, n_out, rec_t, rec_y,
                 rec_o, rec_d, rec_s, nrec, yp, dy, out):
    """Record the output grid points in ``(t, t_b]`` of the step from ``t`` (Hermite)."""
    while n_out * dt_out <= t_b:
        tg = n_out * dt_out
        if tg > t:
            _hermite((tg - t) / h, h, y, f0, y1, f1, yp)
            rec_t, rec_y, rec_o, rec_d, rec_s, nrec = _record(
                tg, yp, k, d, ht, hw, hn, step, rec_t, rec_y, rec_o, rec_d, rec_s, nrec, dy,
                out)
        n_out += 1
    return rec_t, rec_y, rec_o, rec_d, rec_s, nrec, n_out


# Slots of the float and integer run-state vectors passed between calls of :func:`integrate_span`.
S_T, S_H, S_TLAST, S_TAU_KEEP, S_TFAIL = range(5)
N_S = 5
J_HN, J_NREC, J_NOUT, J_NSTEPS, J_NEVENTS, J_SAME, J_NFEV, J_NJEV, J_NREJ = range(9)
N_J = 9


@compiled(entry=True)
def _command(t, y, d, k, u, bridge):
    """Compiled :func:`pneusim.system.set_commands`."""
    sysm.set_commands(t, y, d, k, u, bridge)


@compiled(entry=True)
def _record_point(k, y, d, sv, iv, ht, hw, step, rec_t, rec_y, rec_o, rec_d, rec_s):
    """Record the present point unless it is recorded already; returns the arrays."""
    nrec = iv[J_NREC]
    t = sv[S_T]
    if nrec == 0 or rec_t[nrec - 1] < t:
        dy = np.empty(NY)
        out = np.empty(NO)
        rec_t, rec_y, rec_o, rec_d, rec_s, nrec = _record(
            t, y, k, d, ht, hw, iv[J_HN], step, rec_t, rec_y, rec_o, rec_d, rec_s, nrec, dy,
            out)
        iv[J_NREC] = nrec
    return rec_t, rec_y, rec_o, rec_d, rec_s


@compiled(entry=True, nogil=True)
def integrate_span(k, y, d, sv, iv, ht, hw, sig, sign, thr, level, t_end, step, rtol, atol,
                   scale, max_step, dt_out, max_steps, record, rec_t, rec_y, rec_o, rec_d,
                   rec_s, y_fail):
    """Integrate from ``sv[S_T]`` to ``t_end`` with the commands held, or to the condition.

    The condition is ``sign (signal sig - thr) >= 0`` (``sig < 0``: none), found where it
    crosses zero and, for a ``level`` condition, wherever a mode switch leaves it >= 0
    (a crossing one also fires when a switch makes it jump across zero). The state ``y``,
    the discrete state ``d`` and the run-state vectors ``sv`` (time, step size, ...) and
    ``iv`` (history and record counts, step and event counts) are updated in place, so a
    run is any sequence of calls: one per scenario step, or one per controller sample.

    Returns ``(status, condition_hit, ht, hw, rec_t, rec_y, rec_o, rec_d, rec_s)``; the
    history and record arrays are new when they had to grow. On failure ``sv[S_TFAIL]`` and
    ``y_fail`` hold the time and the state where it failed.
    """
    t = sv[S_T]
    h = sv[S_H]
    t_last_event = sv[S_TLAST]
    tau_keep = sv[S_TAU_KEEP]
    hn = iv[J_HN]
    nrec = iv[J_NREC]
    n_out = iv[J_NOUT]
    n_steps = iv[J_NSTEPS]
    n_events = iv[J_NEVENTS]
    n_fev = iv[J_NFEV]
    n_jev = iv[J_NJEV]
    n_rej = iv[J_NREJ]
    same_time = iv[J_SAME]
    nw = hw.shape[1]
    w = np.empty(nw)

    f0 = np.empty(NY)
    f1 = np.empty(NY)
    fz = np.empty(NY)
    dy = np.empty(NY)
    out = np.empty(NO)
    J = np.zeros((NY, NY))
    Minv = np.empty((N_DYN, N_DYN))
    C = np.empty((NY - N_DYN, N_DYN))
    z = np.empty(NY)
    b = np.empty(NY)
    y1 = np.empty(NY)
    r = np.empty(NY)
    delta = np.empty(NY)
    est = np.empty(NY)
    err = np.empty(NY)
    wt = np.empty(NY)
    yp = np.empty(NY)
    ye = np.empty(NY)
    g_old = np.empty(N_EV)
    g_new = np.empty(N_EV)
    g_tmp = np.empty(N_EV)

    status = OK
    condition_hit = False
    while t < t_end and not condition_hit and status == OK:
        t_bound = t_end
        ramp = bridging_valve.ramp_end(d[D_TCMD], d[D_BCMD], d[D_BSTART], k.t_sw)
        if t < ramp < t_bound:
            t_bound = ramp
        if t_bound - t <= 1e-12 * max(1.0, abs(t_bound)):
            t = t_bound
            continue
        # (Re)start: slope, Jacobian, events at the current point.
        sysm.evaluate(t, y, k, d, ht, hw, hn, f0, out)
        _jacobian(t, y, f0, k, d, ht, hw, hn, scale, J, yp, dy, out)
        n_fev += 1 + N_DYN
        n_jev += 1
        fresh = True
        h_matrix = -1.0
        _events(y, k, d, sig, sign, thr, g_old)
        while True:
            h = min(h, max_step)
            if t + h >= t_bound or (t_bound - (t + h) < 1e-3 * h and t_bound - t <= max_step):
                h = t_bound - t
            if h <= 1e-14 * max(1.0, abs(t)):
                status = E_STEPSIZE
                sv[S_TFAIL] = t
                y_fail[:] = y
                break
            if h != h_matrix:
                _newton_matrix(J, h, Minv, C)
                h_matrix = h
            for i in range(NY):
                wt[i] = atol[i] + rtol * abs(y[i])
            # Stage 1, trapezoidal rule to t + gamma h: z = y + DG h (f0 + f(z)).
            for i in range(NY):
                b[i] = y[i] + DG * h * f0[i]
                z[i] = y[i] + GAMMA * h * f0[i]
            ok, iters = _newton(t + GAMMA * h, z, b, h, k, d, ht, hw, hn, Minv, C, wt, fz,
                                out, r, delta)
            n_fev += iters
            if ok:
                # The stage's slope from its own equation, f(z) = (z - b) / (DG h), which
                # the converged stage satisfies: one evaluation fewer per step.
                for i in range(NY):
                    fz[i] = (z[i] - b[i]) / (DG * h)
                # Stage 2, BDF2 to t + h: y1 = A_Z z - B_Y y + DG h f(y1); predictor: the
                # quadratic through y, f0 and z.
                cq = 1.0 / (GAMMA * GAMMA)
                for i in range(NY):
                    b[i] = A_Z * z[i] - B_Y * y[i]
                    y1[i] = y[i] + h * f0[i] + (z[i] - y[i] - GAMMA * h * f0[i]) * cq
                ok, it2 = _newton(t + h, y1, b, h, k, d, ht, hw, hn, Minv, C, wt, f1, out,
                                  r, delta)
                iters += it2
                n_fev += it2
            if not ok:
                n_rej += 1
                if not fresh:
                    _jacobian(t, y, f0, k, d, ht, hw, hn, scale, J, yp, dy, out)
                    n_fev += N_DYN
                    n_jev += 1
                    fresh = True
                else:
                    h *= 0.25
                h_matrix = -1.0
                continue
            sysm.hold_still(y1, y, d)
            sysm.evaluate(t + h, y1, k, d, ht, hw, hn, f1, out)
            n_fev += 1
            # Error estimate from the three slopes, filtered by the Newton matrix.
            for i in range(NY):
                est[i] = 2.0 * C_ERR * h * (f0[i] / GAMMA - fz[i] / (GAMMA * (1.0 - GAMMA))
                                            + f1[i] / (1.0 - GAMMA))
            _solve(Minv, C, est, err)
            for i in range(NY):
                wt[i] = atol[i] + rtol * max(abs(y[i]), abs(y1[i]))
            en = _wnorm(err, wt)
            if not math.isfinite(en):
                en = 1e10
            fac = 0.9 * en ** (-1.0 / 3.0) if en > 0.0 else 5.0
            fac = min(5.0, max(0.2, fac))
            if en > 1.0:
                n_rej += 1
                h *= fac
                continue
            if k.has_tube:
                # The delay history is linear between steps: a step may change the waves
                # the tubes send by at most WAVE_STEP of the supply pressure (else air is
                # lost or made in transit, and a tube can seem to hold less than none).
                sysm.emitted_waves(t + h, k, ht, hw, hn, out, w)
                dw = 0.0
                for j in range(nw):
                    dw = max(dw, abs(w[j] - hw[hn - 1, j]))
                dw /= k.Ps
                if dw > WAVE_STEP and h > WAVE_H_MIN * k.tau:
                    n_rej += 1
                    h *= max(0.1, 0.9 * WAVE_STEP / dw)
                    continue
                if dw > 0.0:
                    fac = min(fac, max(0.2, 0.9 * WAVE_STEP / dw))
            status = _check(y1)
            if status == OK and n_steps + 1 > max_steps:
                status = E_MAXSTEPS
            if status != OK:
                sv[S_TFAIL] = t + h
                y_fail[:] = y1
                break
            n_steps += 1
            t1 = t + h
            if t_bound - t1 < 1e-12 * max(1.0, abs(t_bound)):
                t1 = t_bound
            # Switches in (t, t1]?
            _events(y1, k, d, sig, sign, thr, g_new)
            ie = -1
            s_best = 2.0
            for e in range(N_EV):
                if g_old[e] < 0.0 <= g_new[e]:
                    lo = 0.0
                    hi = 1.0
                    glo = g_old[e]
                    ghi = g_new[e]
                    side = 0
                    for _ in range(100):
                        sm = (lo * ghi - hi * glo) / (ghi - glo)
                        _hermite(sm, h, y, f0, y1, f1, ye)
                        _events(ye, k, d, sig, sign, thr, g_tmp)
                        gm = g_tmp[e]
                        if gm >= 0.0:
                            hi = sm
                            ghi = gm
                            if side == 1:
                                glo *= 0.5
                            side = 1
                        else:
                            lo = sm
                            glo = gm
                            if side == -1:
                                ghi *= 0.5
                            side = -1
                        if (hi - lo) * h <= 1e-13 * max(1.0, t1):
                            break
                    if hi < s_best:
                        s_best = hi
                        ie = e
            if ie >= 0:
                te = t + s_best * h
                _hermite(s_best, h, y, f0, y1, f1, ye)
                status = _check(ye)
                if status != OK:
                    sv[S_TFAIL] = te
                    y_fail[:] = ye
                    break
                if record:
                    rec_t, rec_y, rec_o, rec_d, rec_s, nrec, n_out = _record_span(
                        t, te, h, y, f0, y1, f1, k, d, ht, hw, hn, step, dt_out, n_out,
                        rec_t, rec_y, rec_o, rec_d, rec_s, nrec, yp, dy, out)
                if k.has_tube:
                    sysm.evaluate(te, ye, k, d, ht, hw, hn, dy, out)
                    sysm.emitted_waves(te, k, ht, hw, hn, out, w)
                    ht, hw, hn = _store_waves(te, ht, hw, hn, w, tau_keep)
                if te - t_last_event < 1e-12:
                    same_time += 1
                else:
                    same_time = 0
                t_last_event = te
                if same_time > 50:
                    status = E_CHATTER
                    sv[S_TFAIL] = te
                    y_fail[:] = ye
                    break
                n_events += 1
                t = te
                for i in range(NY):
                    y[i] = ye[i]
                h = max(0.5 * h, 1e-7)
                if ie == N_EV - 1:
                    condition_hit = True
                else:
                    _events(y, k, d, sig, sign, thr, g_tmp)
                    g_pre = g_tmp[N_EV - 1]
                    sysm.apply_body_event(ie, y, d, k)
                    sysm.settle_modes(y, d, k)
                    _events(y, k, d, sig, sign, thr, g_tmp)
                    if sig >= 0 and g_tmp[N_EV - 1] >= 0.0 and (level or g_pre < 0.0):
                        condition_hit = True
                break
            # Accept the whole step.
            if record:
                rec_t, rec_y, rec_o, rec_d, rec_s, nrec, n_out = _record_span(
                    t, t1, h, y, f0, y1, f1, k, d, ht, hw, hn, step, dt_out, n_out, rec_t,
                    rec_y, rec_o, rec_d, rec_s, nrec, yp, dy, out)
            if k.has_tube:
                # w holds the waves sent at t + h, from the check above.
                if t1 != t + h:
                    sysm.evaluate(t1, y1, k, d, ht, hw, hn, dy, out)
                    sysm.emitted_waves(t1, k, ht, hw, hn, out, w)
                ht, hw, hn = _store_waves(t1, ht, hw, hn, w, tau_keep)
            t = t1
            for i in range(NY):
                y[i] = y1[i]
                f0[i] = f1[i]
            for e in range(N_EV):
                g_old[e] = g_new[e]
            fresh = False
            if iters > 4:
                _jacobian(t, y, f0, k, d, ht, hw, hn, scale, J, yp, dy, out)
                n_fev += N_DYN
                n_jev += 1
                fresh = True
                h_matrix = -1.0
            if not 1.0 <= fac <= 1.2:  # a step a little longer is not worth a new matrix
                h *= fac
            if t >= t_bound:
                break
    sv[S_T] = t
    sv[S_H] = h
    sv[S_TLAST] = t_last_event
    iv[J_HN] = hn
    iv[J_NREC] = nrec
    iv[J_NOUT] = n_out
    iv[J_NSTEPS] = n_steps
    iv[J_NEVENTS] = n_events
    iv[J_NFEV] = n_fev
    iv[J_NJEV] = n_jev
    iv[J_NREJ] = n_rej
    iv[J_SAME] = same_time
    return status, condition_hit, ht, hw, rec_t, rec_y, rec_o, rec_d, rec_s


class CompiledRun:
    """A run on the compiled engine, shaped like the reference path's run for the analysis.

    The scenario's steps are driven by :func:`pneusim.solver.drive`, as on the reference
    path; each stretch of held commands is one call of the compiled :func:`integrate_span`.
    """

    def __init__(self, system: System, scenario: Scenario, options: SolverOptions,
                 record: bool = True) -> None:
        from .solver import _Run, drive

        self._ref = _Run(system, scenario, options)  # initial state and constants, shared
        self.system = system
        self.k = self._ref.k
        self.record = record
        self.options = options
        self.scale = state_scales(self.k)
        self.atol = options.rtol * self.scale
        self.max_step = self._ref.max_step
        self._start()
        announce()
        recovering(lambda: drive(self, system, scenario), self._start)
        nrec = int(self.iv[J_NREC])
        self.rows_t, self.rows_y, self.rows_o, self.rows_d, self.rows_step = (
            a[:nrec] for a in self.rec)
        self.n_steps = int(self.iv[J_NSTEPS])
        self.n_events = int(self.iv[J_NEVENTS])
        self.n_fev = int(self.iv[J_NFEV])
        self.n_jev = int(self.iv[J_NJEV])
        self.n_rejected = int(self.iv[J_NREJ])
        self.history_rows = int(self.ht.size)

    def _start(self) -> None:
        """Put the run at its initial state, with empty history and records."""
        ref, k = self._ref, self.k
        self.y0 = ref.y0.copy()
        self.y = ref.y0.copy()
        self.d = ref.d.copy()
        w0 = ref.hist.w[0].copy() if k.has_tube else np.zeros(1)
        self.ht = np.empty(1024)
        self.hw = np.empty((1024, w0.size))
        self.ht[0] = 0.0
        self.hw[0, :] = w0
        self.sv = np.zeros(N_S)
        self.sv[S_H] = min(1e-5, ref.max_step)
        self.sv[S_TLAST] = -1.0
        self.sv[S_TAU_KEEP] = (k.tau + ref.max_step) * 1.5
        self.iv = np.zeros(N_J, dtype=np.int64)
        self.iv[J_HN] = 1
        self.iv[J_NOUT] = 1
        cap = 1024 if self.record else 1
        self.rec = (np.empty(cap), np.empty((cap, NY)), np.empty((cap, NO)),
                    np.empty((cap, ND)), np.empty(cap, dtype=np.int64))
        self.y_fail = np.zeros(NY)
        self.step_index = 0
        self.steps: list[StepRecord] = []
        self.samples: list = []

    @property
    def t(self) -> float:
        """The present time, s."""
        return float(self.sv[S_T])

    def command(self, u: float, bridge: int) -> None:
        """Set the valve command (NaN: keep) and the bridge (-1 keep, 0 close, 1 open)."""
        _command(self.sv[S_T], self.y, self.d, self.k, u, bridge)

    def record_point(self) -> None:
        """Record the present point unless it is recorded already."""
        if self.record:
            self.rec = _record_point(self.k, self.y, self.d, self.sv, self.iv, self.ht, self.hw,
                                    self.step_index, *self.rec)

    def advance(self, t_end: float, cond: tuple[int, float, float] | None,
                level: bool = False) -> bool:
        """Integrate to ``t_end`` or the condition; whether the condition ended it."""
        from .solver import SimulationError

        sig, sign, thr = (-1, 0.0, 0.0) if cond is None else cond
        opt = self.options
        try:
            res = integrate_span(self.k, self.y, self.d, self.sv, self.iv, self.ht, self.hw,
                                 sig, sign, thr, level, t_end, self.step_index, opt.rtol,
                                 self.atol, self.scale, self.max_step, opt.dt_out,
                                 opt.max_steps, self.record, *self.rec, self.y_fail)
        except RuntimeError as exc:  # raised inside the compiled code (no time known there)
            raise SimulationError(str(exc), self.t, self.y) from exc
        status, hit, self.ht, self.hw = res[:4]
        self.rec = res[4:]
        if status != OK:
            reason = REASONS[int(status)]
            if status == E_MAXSTEPS:
                reason = f"more than {opt.max_steps} integration steps"
            raise SimulationError(reason, float(self.sv[S_TFAIL]), self.y_fail.copy())
        return bool(hit)
