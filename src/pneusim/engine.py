"""The compiled engine: the same model, integrated in machine code.

The right-hand side, the mode switches and the condition signals are those of
:mod:`pneusim.system` (one copy of every equation, marked ``jitable``); this module adds,
compiled with numba, what the reference path takes from scipy and Python:

- the integrator: TR-BDF2 (a trapezoidal stage to ``t + gamma h`` and a BDF2 stage to
  ``t + h``, ``gamma = 2 - sqrt(2)``), L-stable, second order, both stages solved by a
  simplified Newton iteration with the same matrix ``I - (gamma / 2) h J``; the local error
  ``(-3 gamma^2 + 4 gamma - 2) / (12 (2 - gamma)) h^3 y'''`` is estimated from the three
  slopes of the step and filtered through that matrix (Hosea and Shampine, 1996); the
  Jacobian is a forward difference over the eight states that feed back, refreshed only
  when Newton converges slowly; the quadratures (air and heat integrals) ride along;
- cubic Hermite dense output, on which every switch is located (Illinois method) and the
  output grid is sampled;
- the transport-delay history of the tubes in preallocated arrays, trimmed to what the
  delay still needs so that memory does not grow with the length of a run;
- the scenario's steps, conditions, timeouts and the bridge's ramp, as in
  :mod:`pneusim.solver`.

Failures come back as a status code with the time and the state, raised by the Python
wrapper as :class:`~pneusim.solver.SimulationError`.
"""

from __future__ import annotations

import hashlib
import math
import os
import sys
from pathlib import Path

import numpy as np
from numba import config as numba_config
from numba import njit

from . import bridging_valve, friction
from . import system as sysm
from .params import System
from .scenario import Scenario
from .solver import SolverOptions, StepRecord, compile_condition, state_scales
from .system import (
    D_BCMD,
    D_BSTART,
    D_TCMD,
    D_U,
    I_M1,
    I_M2,
    I_U1,
    I_U2,
    ND,
    NO,
    NY,
)
from .tubes import WAVE_H_MIN, WAVE_STEP


def cache_dir() -> Path:
    """Where the compiled engine is cached: one folder per version of the package's source.

    numba checks only the file of a cached function for changes, not the modules whose
    functions it compiled in; keying the folder on a hash of every source file of the
    package makes an edited or upgraded model compile afresh. ``PNEUSIM_CACHE_DIR`` sets the
    parent folder (default: the user's cache folder).
    """
    src = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for f in sorted(src.glob("*.py")):
        digest.update(f.name.encode())
        digest.update(f.read_bytes())
    base = os.environ.get("PNEUSIM_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "pneusim")
    return Path(base) / f"engine-{digest.hexdigest()[:16]}"


CACHE_DIR = cache_dir()
_numba_cache_dir = numba_config.CACHE_DIR
numba_config.CACHE_DIR = str(CACHE_DIR)  # read by each @njit(cache=True) below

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

ENDED_DURATION = 0
ENDED_CONDITION = 1
ENDED_TIMEOUT = 2


@njit(cache=True)
def _wnorm(v: np.ndarray, w: np.ndarray) -> float:
    s = 0.0
    for i in range(v.size):
        q = v[i] / w[i]
        s += q * q
    return math.sqrt(s / v.size)


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
def _events(y, k, d, sig, sign, thr, g):
    sysm.body_events(y, k, d, g)
    if sig >= 0:
        g[N_EV - 1] = sign * (sysm.signal_value(sig, y, d, k) - thr)
    else:
        g[N_EV - 1] = friction.INACTIVE


@njit(cache=True)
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


@njit(cache=True)
def _store_waves(t, k, ht, hw, hn, out, w, tau_keep):
    """Append the waves sent at ``t``; trim or grow the history when it is full.

    Returns ``(ht, hw, hn)`` (new arrays when grown).
    """
    if hn > 0 and t <= ht[hn - 1]:
        sysm.emitted_waves(t, k, ht, hw, hn, out, w)
        for j in range(w.size):
            hw[hn - 1, j] = w[j]
        return ht, hw, hn
    sysm.emitted_waves(t, k, ht, hw, hn, out, w)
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True, nogil=True)
def run_compiled(k, y0, d0, w0, st_valve, st_bridge, st_duration, st_sig, st_sign, st_thr,
                 st_level, st_timeout, rtol, atol, scale, max_step, dt_out, max_steps,
                 record):
    """Integrate a scenario.

    Returns the status, the time and state (of the end, or of a failure), the steps' start
    and end times, how each ended and the states there, the recorded rows, the numbers of
    steps and events, and the size the delay history grew to.
    """
    nst = st_valve.size
    y = y0.copy()
    d = d0.copy()
    nw = w0.size
    ht = np.empty(1024)
    hw = np.empty((1024, nw))
    ht[0] = 0.0
    hw[0, :] = w0
    hn = 1
    tau_keep = (k.tau + max_step) * 1.5
    w = np.empty(nw)
    step_t0 = np.zeros(nst)
    step_t1 = np.zeros(nst)
    step_end = np.zeros(nst, dtype=np.int64)
    step_y0 = np.zeros((nst, NY))
    step_y1 = np.zeros((nst, NY))
    cap = 1024 if record else 1
    rec_t = np.empty(cap)
    rec_y = np.empty((cap, NY))
    rec_o = np.empty((cap, NO))
    rec_d = np.empty((cap, ND))
    rec_s = np.empty(cap, dtype=np.int64)
    nrec = 0
    n_out = 1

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

    t = 0.0
    h = min(1e-5, max_step)
    n_steps = 0
    n_events = 0
    same_time = 0
    t_last_event = -1.0
    if record:
        rec_t, rec_y, rec_o, rec_d, rec_s, nrec = _record(
            t, y, k, d, ht, hw, hn, 0, rec_t, rec_y, rec_o, rec_d, rec_s, nrec, dy, out)

    for si in range(nst):
        if not math.isnan(st_valve[si]):
            d[D_U] = st_valve[si]
        if st_bridge[si] >= 0:
            b_now = sysm.bridge_opening(t, d, k)
            d[D_BSTART] = b_now
            d[D_TCMD] = t
            d[D_BCMD] = float(st_bridge[si])
        sysm.settle_modes(y, d, k)
        step_t0[si] = t
        step_y0[si, :] = y
        sig = st_sig[si]
        sign = st_sign[si]
        thr = st_thr[si]
        ended = ENDED_DURATION
        skip = False
        if sig >= 0:
            t_end = t + st_timeout[si]
            if st_level[si] and sign * (sysm.signal_value(sig, y, d, k) - thr) >= 0.0:
                ended = ENDED_CONDITION
                skip = True
        else:
            t_end = t + st_duration[si]
        condition_hit = False
        while (not skip) and t < t_end and not condition_hit:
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
            fresh = True
            h_matrix = -1.0
            _events(y, k, d, sig, sign, thr, g_old)
            while True:
                h = min(h, max_step)
                if t + h >= t_bound or (t_bound - (t + h) < 1e-3 * h
                                        and t_bound - t <= max_step):
                    h = t_bound - t
                if h <= 1e-14 * max(1.0, abs(t)):
                    return (E_STEPSIZE, t, y, step_t0, step_t1, step_end, step_y0, step_y1,
                            nrec, rec_t, rec_y, rec_o, rec_d, rec_s, n_steps, n_events, ht.size)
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
                if ok:
                    sysm.evaluate(t + GAMMA * h, z, k, d, ht, hw, hn, fz, out)
                    # Stage 2, BDF2 to t + h: y1 = A_Z z - B_Y y + DG h f(y1); predictor: the
                    # quadratic through y, f0 and z.
                    cq = 1.0 / (GAMMA * GAMMA)
                    for i in range(NY):
                        b[i] = A_Z * z[i] - B_Y * y[i]
                        y1[i] = y[i] + h * f0[i] + (z[i] - y[i] - GAMMA * h * f0[i]) * cq
                    ok, it2 = _newton(t + h, y1, b, h, k, d, ht, hw, hn, Minv, C, wt, f1, out,
                                      r, delta)
                    iters += it2
                if not ok:
                    if not fresh:
                        _jacobian(t, y, f0, k, d, ht, hw, hn, scale, J, yp, dy, out)
                        fresh = True
                    else:
                        h *= 0.25
                    h_matrix = -1.0
                    continue
                sysm.hold_still(y1, y, d)
                sysm.evaluate(t + h, y1, k, d, ht, hw, hn, f1, out)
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
                    h *= fac
                    continue
                if k.has_tube:
                    # The delay history is linear between steps: a step may change the waves
                    # the tubes send by at most WAVE_STEP of the supply pressure (else air
                    # is lost or made in transit, and a tube can seem to hold less than none).
                    sysm.emitted_waves(t + h, k, ht, hw, hn, out, w)
                    dw = 0.0
                    for j in range(nw):
                        dw = max(dw, abs(w[j] - hw[hn - 1, j]))
                    dw /= k.Ps
                    if dw > WAVE_STEP and h > WAVE_H_MIN * k.tau:
                        h *= max(0.1, 0.9 * WAVE_STEP / dw)
                        continue
                    if dw > 0.0:
                        fac = min(fac, max(0.2, 0.9 * WAVE_STEP / dw))
                status = _check(y1)
                if status != OK:
                    return (status, t + h, y1, step_t0, step_t1, step_end, step_y0, step_y1,
                            nrec, rec_t, rec_y, rec_o, rec_d, rec_s, n_steps, n_events, ht.size)
                n_steps += 1
                if n_steps > max_steps:
                    return (E_MAXSTEPS, t + h, y1, step_t0, step_t1, step_end, step_y0,
                            step_y1, nrec, rec_t, rec_y, rec_o, rec_d, rec_s, n_steps,
                            n_events, ht.size)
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
                        return (status, te, ye, step_t0, step_t1, step_end, step_y0, step_y1,
                                nrec, rec_t, rec_y, rec_o, rec_d, rec_s, n_steps, n_events, ht.size)
                    if record:
                        rec_t, rec_y, rec_o, rec_d, rec_s, nrec, n_out = _record_span(
                            t, te, h, y, f0, y1, f1, k, d, ht, hw, hn, si, dt_out, n_out,
                            rec_t, rec_y, rec_o, rec_d, rec_s, nrec, yp, dy, out)
                    if k.has_tube:
                        sysm.evaluate(te, ye, k, d, ht, hw, hn, dy, out)
                        ht, hw, hn = _store_waves(te, k, ht, hw, hn, out, w, tau_keep)
                    if te - t_last_event < 1e-12:
                        same_time += 1
                    else:
                        same_time = 0
                    t_last_event = te
                    if same_time > 50:
                        return (E_CHATTER, te, ye, step_t0, step_t1, step_end, step_y0,
                                step_y1, nrec, rec_t, rec_y, rec_o, rec_d, rec_s, n_steps,
                                n_events, ht.size)
                    n_events += 1
                    t = te
                    for i in range(NY):
                        y[i] = ye[i]
                    h = max(0.5 * h, 1e-7)
                    if ie == N_EV - 1:
                        condition_hit = True
                    else:
                        sysm.apply_body_event(ie, y, d, k)
                        sysm.settle_modes(y, d, k)
                    break
                # Accept the whole step.
                if record:
                    rec_t, rec_y, rec_o, rec_d, rec_s, nrec, n_out = _record_span(
                        t, t1, h, y, f0, y1, f1, k, d, ht, hw, hn, si, dt_out, n_out, rec_t,
                        rec_y, rec_o, rec_d, rec_s, nrec, yp, dy, out)
                if k.has_tube:
                    # out still holds the outputs at (t + h, y1), from the slope f1.
                    if record:
                        sysm.evaluate(t1, y1, k, d, ht, hw, hn, dy, out)
                    ht, hw, hn = _store_waves(t1, k, ht, hw, hn, out, w, tau_keep)
                t = t1
                for i in range(NY):
                    y[i] = y1[i]
                    f0[i] = f1[i]
                for e in range(N_EV):
                    g_old[e] = g_new[e]
                fresh = False
                if iters > 4:
                    _jacobian(t, y, f0, k, d, ht, hw, hn, scale, J, yp, dy, out)
                    fresh = True
                    h_matrix = -1.0
                h *= fac
                if t >= t_bound:
                    break
        if condition_hit:
            ended = ENDED_CONDITION
        elif sig >= 0 and not skip:
            ended = ENDED_TIMEOUT
        step_t1[si] = t
        step_y1[si, :] = y
        step_end[si] = ended
        if record and (nrec == 0 or rec_t[nrec - 1] < t):
            rec_t, rec_y, rec_o, rec_d, rec_s, nrec = _record(
                t, y, k, d, ht, hw, hn, si, rec_t, rec_y, rec_o, rec_d, rec_s, nrec, dy, out)
    return (OK, t, y, step_t0, step_t1, step_end, step_y0, step_y1, nrec, rec_t, rec_y,
            rec_o, rec_d, rec_s, n_steps, n_events, ht.size)


_ENDED = {ENDED_DURATION: "duration", ENDED_CONDITION: "condition", ENDED_TIMEOUT: "timeout"}


class CompiledRun:
    """A finished compiled run, shaped like the reference path's run for the analysis."""

    def __init__(self, system: System, scenario: Scenario, options: SolverOptions,
                 record: bool = True) -> None:
        from .solver import SimulationError, _Run

        ref = _Run(system, scenario, options)  # initial state and constants, shared
        k = ref.k
        self.k = k
        self.y0 = ref.y0.copy()
        steps = scenario.steps
        n = len(steps)
        st_valve = np.array([np.nan if s.valve is None else s.valve for s in steps])
        st_bridge = np.array([-1 if s.bridge is None else int(s.bridge) for s in steps],
                             dtype=np.int64)
        st_duration = np.array([np.nan if s.duration is None else s.duration for s in steps])
        st_sig = np.full(n, -1, dtype=np.int64)
        st_sign = np.zeros(n)
        st_thr = np.zeros(n)
        st_level = np.zeros(n, dtype=np.bool_)
        st_timeout = np.array([s.timeout for s in steps])
        for i, s in enumerate(steps):
            if s.until is not None:
                st_sig[i], st_sign[i], st_thr[i] = compile_condition(s.until, system)
                st_level[i] = s.until.op in (">=", "<=")
        w0 = ref.hist.w[0].copy() if k.has_tube else np.zeros(1)
        scale = state_scales(k)
        _announce_compile()
        try:
            res = run_compiled(k, ref.y0.copy(), ref.d.copy(), w0, st_valve, st_bridge,
                               st_duration, st_sig, st_sign, st_thr, st_level, st_timeout,
                               options.rtol, options.rtol * scale, scale, ref.max_step,
                               options.dt_out, options.max_steps, record)
        except RuntimeError as exc:  # raised inside the compiled code (no time known there)
            raise SimulationError(str(exc), float("nan"), None) from exc
        (status, t, y, t0s, t1s, ends, y0s, y1s, nrec, rec_t, rec_y, rec_o, rec_d, rec_s,
         self.n_steps, self.n_events, self.history_rows) = res
        if status != OK:
            reason = REASONS[int(status)]
            if status == E_MAXSTEPS:
                reason = f"more than {options.max_steps} integration steps"
            raise SimulationError(reason, float(t), y)
        self.t = float(t)
        self.y = np.array(y)
        self.steps = [StepRecord(i, s.name, s.phase, float(t0s[i]), float(t1s[i]),
                                 _ENDED[int(ends[i])], y0s[i].copy(), y1s[i].copy())
                      for i, s in enumerate(steps)]
        self.rows_t = rec_t[:nrec]
        self.rows_y = rec_y[:nrec]
        self.rows_o = rec_o[:nrec]
        self.rows_d = rec_d[:nrec]
        self.rows_step = rec_s[:nrec]


numba_config.CACHE_DIR = _numba_cache_dir  # leave numba's setting as it was

_COMPILED_ONCE = False


def _cached() -> bool:
    """Whether the cache holds a compiled ``run_compiled`` for this source."""
    return CACHE_DIR.is_dir() and any(CACHE_DIR.rglob("engine.run_compiled-*.nbi"))


def _announce_compile() -> None:
    """Say on stderr, once, that the engine is being compiled when no cache exists yet."""
    global _COMPILED_ONCE
    if not _COMPILED_ONCE and not getattr(run_compiled, "signatures", True) and not _cached():
        print("pneusim: compiling the simulation engine (once; later runs load it from the "
              "cache) ...", file=sys.stderr, flush=True)
    _COMPILED_ONCE = True
