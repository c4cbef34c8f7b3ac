"""Benchmark: a compiled LSODA peer (numbalsoda) against pneusim, on the tubeless two cycles.

The task, the model and its modes are those of ``benchmarks/peers.py`` (two cycles of the
reference task without tubes; the lean model of its ``Lean`` class, the piston's and the
spool's stick-slip friction as modes switched by Karnopp's events; stroke ends at
``L/2 - 5e-4``, dwells of 0.5 s). Here the right-hand side is a numba ``cfunc`` handed to
numbalsoda's LSODA (the C++ port of ODEPACK's LSODA), and the whole drive loop (the steps, the
event functions, the location of the events, the switches, the restarts) is one
``numba.njit`` function that calls numbalsoda's ``lsoda`` from numba: no Python runs
between the integrator's calls. The events are found by the peer's own event functions, on
its own solution, not replayed from another run.

What numbalsoda 0.3.4 offers, and what follows from it:

- ``lsoda(funcptr, u0, t_eval, data, rtol, atol, mxstep)`` returns the solution at the
  points of ``t_eval`` (LSODA steps past them and interpolates, ``itask = 1``) and a success
  flag, nothing else: no step count (the steps column is empty for the peer), no dense
  output, no events, no ``tcrit``. The right-hand-side evaluations are counted by the
  ``cfunc`` itself, in its ``data`` array (which also carries the modes, the friction signs
  and the valve command); they include those of LSODA's finite-difference Jacobian.
- ``rtol`` and ``atol`` are scalars. The peer integrates the scaled states ``y / scale``
  (``scale`` as ``peers.lean_run`` has it), so the one ``atol = rtol`` means what
  ``atol = rtol * scale`` means to the lean scipy peer; LSODA's error norm is the same.
- Every call is a cold start (a new LSODA object, order 1, a fresh first step), so the
  integration between two events should be as few calls as possible.

How the events are located. After each restart the peer integrates over windows, each with
a grid of ``GRID`` intervals (``t_eval``), and evaluates the active event functions (those of
``Lean.event_values`` that are negative at the restart, and the stroke's end) at every grid
point. The first window after a restart is ``W0`` long. While a body moves, a window without
a crossing is followed by one ``GROW`` times as long (at most ``W_MAX``), shortened to end
``MARGIN`` past the earliest crossing that a quadratic through the active event functions'
last three grid values predicts: LSODA runs on to the window's end in the old mode, and far
past a stop that leads into the chambers' vanishing volume, where it fails (a failed window is
retried at half its length). While both bodies are held, overrunning an event is harmless,
and the window is the rest of the step: a cold LSODA started in that quiet, stiff state may
take ~35,000 evaluations for the rest of a dwell at rtol 1e-4 (ODEPACK's LSODA in scipy does
the same from the same state), which the early ends of shorter windows provoked. In the first
grid interval where an event function crosses zero upwards, the interval is integrated again
from its left end on a grid of ``FINE`` intervals, and again, until the bracket is shorter
than ``H_LOC``; the crossing is the earliest linear interpolation of a crossing event
function in that bracket (its error is of order ``H_LOC**2 g''/g'``, below 1e-10 s here), and
the state at it comes from one more integration from the bracket's left end to it. There the
switch (``Lean.switch``) and the breakaways (``Lean.settle``) are applied and LSODA is started
again.

The settings were chosen by running the peer on this task at the three tolerances with
``W0`` from 5e-4 to 3e-3 s, ``GROW`` 2, 4, 8 and 1000, and the lookahead's factor and kind,
judged by the evaluations (steadier than time on a shared machine): they differ by under
20 % among ``W0`` 5e-4 to 1.5e-3 s and ``GROW`` 4 or 8 once held stretches are one window;
``GROW`` 2 makes 25 % more windows (5-10 % more evaluations); unbounded growth, or a linear
lookahead 1.5 times ahead, runs past the stroke's end into the stop and fails (and, with a
grid too coarse, steps over a stop and back unseen: 0.4 % error). With these settings the
longest window while a body moves is 62 ms, so the grid there is at most 1 ms apart, finer
than the lean scipy peer's steps, at whose ends it sees its events. ``GRID`` (16 to 128),
``FINE`` (8 to 32) and ``H_LOC`` (1e-6 or 1e-7 s) change the evaluations by under 15 % and
the error not beyond its scatter. The peer makes the same 20 restarts as the lean scipy
peer, and at rtol 1e-10 and 1e-11 it comes within 2e-7 % of the tight reference, as the
lean peer does at 1e-10.

Printed side by side, with the machine's load at the top: for rtol 1e-4, 1e-6, 1e-8, the
compiled LSODA peer, the lean scipy LSODA (``peers.lean_run``), pneusim ``simulate()`` and
the bare compiled engine (no time series), and pneusim at the tolerances between
(:data:`BETWEEN`): the minimum time of the repeats, the peer's and pneusim's runs timed in
turn, round after round, so that the machine's load of the moment falls on all alike, each
timed call after an untimed one of the same run (``bench.best_times``; the lean scipy peer,
a hundred times slower, on its own, one repeat fewer, as in ``peers.py``; numba's
compilation excluded by a warm-up run), steps and evaluations where known, the largest
error of the figures (stroke times and supply air of both cycles) against the same tight
pneusim run as ``peers.py``, and the time over the engine's.

numbalsoda is needed only here, not by the package. Its environment, outside the repository
(numbalsoda 0.3.4 is an sdist: it builds with cmake, g++ and gfortran, the last for its
dop853 part, which its ``__init__`` imports):

    apt-get install gfortran                      # if no Fortran compiler is present
    python -m venv /tmp/bench-venv
    /tmp/bench-venv/bin/pip install -e . -r benchmarks/requirements-peers.txt
    /tmp/bench-venv/bin/python benchmarks/compiled_peer.py            # 3 repeats
    /tmp/bench-venv/bin/python benchmarks/compiled_peer.py --repeat 1
"""

from __future__ import annotations

import math
import os

import numpy as np
import pandas as pd
from bench import best_time as best  # benchmarks/bench.py, beside this script
from bench import best_times
from numba import carray, cfunc, njit
from numbalsoda import lsoda, lsoda_sig
from peers import (  # benchmarks/peers.py, beside this script
    A1,
    A2,
    AR,
    B_LAM,
    BAND,
    BETA,
    C1,
    C2,
    CF,
    CP,
    CS,
    CV,
    DR,
    DV,
    DVS,
    F_SLIP,
    F_STICK,
    FFS,
    HELD,
    KF,
    KS,
    MS,
    PA,
    PCR,
    PS,
    PSI_LAM,
    PW,
    RTOLS,
    TA,
    TS,
    TW,
    V01,
    V02,
    XS_MAX,
    D,
    H,
    L,
    Lean,
    M,
    R,
    body_events,
    breaks_away,
    error,
    lean_run,
    pneusim_row,
    pneusim_runs,
    port,
    print_table,
    psi,
    start,
    tight_figures,
    transition,
)

# --- the drive's settings -----------------------------------------------------------------
W0 = 5e-4
"""The first window after a restart, s (events after a step's start come 0.2 to 3 ms apart)."""
GROW = 4.0
"""While a body moves, a window without a crossing is followed by one this many times as
long..."""
W_MAX = 0.5
"""... up to this, s (in practice the lookahead ends them first)."""
MARGIN = 0.25
"""... and ending this fraction of the predicted time to a crossing past it."""
GRID = 64
"""Grid intervals per window."""
FINE = 16
"""Grid intervals of each re-integration of a bracket."""
H_LOC = 1e-6
"""The bracket, s, below which the crossing is interpolated."""
MXSTEP = 100_000
"""LSODA's step limit per call."""

# the lean run's scales of the states (peers.lean_run): atol = rtol * SCALE there
M_REF = PS * (V01 + V02 + A1 * L) / (R * TW)
SCALE = np.array([L, 0.1, XS_MAX, 0.1, M_REF, M_REF * CV * TW, M_REF, M_REF * CV * TW,
                  M_REF])
NY, NEV = 9, 11  # states; event functions: 0-4 piston, 5-9 spool, 10 the stroke's end
P_MP, P_SP, P_MS, P_SS, P_U, P_NFEV = range(6)  # the layout of the cfunc's data array

_psi = njit(psi)
_port = njit(port)


@njit
def _flow(A: float, pu: float, tu: float, pd: float) -> float:
    """``peers.flow`` (eq. 8, signed, with the thin linear region), without its recursion."""
    sign = 1.0
    if pu < pd:
        pu, pd, sign = pd, pu, -1.0
    if A <= 0.0:
        return 0.0
    r = pd / pu
    k = CF * A * pu / math.sqrt(tu)
    if r <= PCR:
        return sign * k * C1
    if r <= B_LAM:
        return sign * k * C2 * _psi(r)
    return sign * k * C2 * PSI_LAM * (1 - r) / (1 - B_LAM)


@njit
def _forces(y: np.ndarray, sc: np.ndarray, u: float) -> tuple:
    """``peers.forces`` of the state ``y * sc``: F, Fs, P1, P2, T1, T2."""
    x, v, xs, vs = y[0] * sc[0], y[1] * sc[1], y[2] * sc[2], y[3] * sc[3]
    m1, U1, m2, U2 = y[4] * sc[4], y[5] * sc[5], y[6] * sc[6], y[7] * sc[7]
    V1, V2 = V01 + A1 * (L / 2 + x), V02 + A2 * (L / 2 - x)
    T1, T2 = U1 / (m1 * CV), U2 / (m2 * CV)
    P1, P2 = m1 * R * T1 / V1, m2 * R * T2 / V2
    F = P1 * A1 - P2 * A2 - PA * AR - BETA * v
    Fs = -2 * KS * xs - CS * vs + KF * u
    return F, Fs, P1, P2, T1, T2


@njit
def _chamber(qs: float, qe: float, T: float, P: float, Vd: float, A_w: float) -> tuple:
    """One chamber's mass and energy rates (``Lean.rhs``'s loop body)."""
    m_in = max(qs, 0.0) + max(-qe, 0.0)
    h_in = max(qs, 0.0) * TS + max(-qe, 0.0) * TA
    m_out = max(-qs, 0.0) + max(qe, 0.0)
    return m_in - m_out, CP * h_in - CP * T * m_out - P * Vd + H * A_w * (TW - T)


@njit
def _derivs(z: np.ndarray, dz: np.ndarray, p: np.ndarray) -> None:
    """``Lean.rhs`` of the scaled state ``z = y / SCALE`` into ``dz`` (scaled likewise).

    ``p`` holds the modes, friction signs and command (``P_MP`` ... ``P_U``); it counts the
    evaluations in ``p[P_NFEV]``.
    """
    p[P_NFEV] += 1.0
    sc = SCALE
    x, v, xs, vs = z[0] * sc[0], z[1] * sc[1], z[2] * sc[2], z[3] * sc[3]
    mp, sp, ms, ss = p[P_MP], p[P_SP], p[P_MS], p[P_SS]
    F, Fs, P1, P2, T1, T2 = _forces(z, sc, p[P_U])
    vp = 0.0 if mp == HELD else v
    qs1 = _flow(_port(PW - xs), PS, TS, P1) if PS >= P1 else _flow(_port(PW - xs), PS, T1, P1)
    qe1 = _flow(_port(PW + xs), P1, T1, PA) if P1 >= PA else _flow(_port(PW + xs), P1, TA, PA)
    qs2 = _flow(_port(PW + xs), PS, TS, P2) if PS >= P2 else _flow(_port(PW + xs), PS, T2, P2)
    qe2 = _flow(_port(PW - xs), P2, T2, PA) if P2 >= PA else _flow(_port(PW - xs), P2, TA, PA)
    dm1, dU1 = _chamber(qs1, qe1, T1, P1, A1 * vp,
                        math.pi * D * (V01 / A1 + L / 2 + x) + 2 * A1)
    dm2, dU2 = _chamber(qs2, qe2, T2, P2, -A2 * vp,
                        math.pi * (D + DR) * (V02 / A2 + L / 2 - x) + 2 * A2)
    if mp == HELD:
        d0 = d1 = 0.0
    else:
        f = F_STICK * sp if mp == BAND else (F_SLIP if v > 0 else -F_SLIP)
        d0, d1 = v, (F - f) / M
    if ms == HELD:
        d2 = d3 = 0.0
    else:
        f = FFS * ss if ms == BAND else (FFS if vs > 0 else -FFS)
        d2, d3 = vs, (Fs - f) / MS
    dz[0], dz[1], dz[2], dz[3] = d0 / sc[0], d1 / sc[1], d2 / sc[2], d3 / sc[3]
    dz[4], dz[5], dz[6], dz[7] = dm1 / sc[4], dU1 / sc[5], dm2 / sc[6], dU2 / sc[7]
    dz[8] = (qs1 + qs2) / sc[8]


@cfunc(lsoda_sig)
def rhs_cfunc(t: float, z: object, dz: object, data: object) -> None:
    """The right-hand side as LSODA calls it: ``void(t, *z, *dz, *data)`` (C pointers)."""
    _derivs(carray(z, (NY,)), carray(dz, (NY,)), carray(data, (6,)))


_body = njit(body_events)
_transition = njit(transition)
_breaks_away = njit(breaks_away)


@njit
def _body_events(mode: float, s: float, pos: float, vel: float, f: float, lim: float,
                 f_st: float, dv: float, g: np.ndarray, o: int) -> None:
    """One body's five event functions (``peers.body_events``) into ``g[o:o + 5]``."""
    e = _body(mode, s, pos, vel, f, lim, f_st, dv)
    for j in range(5):
        g[o + j] = e[j]


@njit
def _events(y: np.ndarray, sc: np.ndarray, p: np.ndarray, end: float, sign: float,
            g: np.ndarray) -> None:
    """``Lean.event_values`` of the state ``y * sc`` into ``g[:10]``, the stroke's end in ``g[10]``.

    The stroke's end is ``sign (x - end)``, unused in a dwell.
    """
    F, Fs, _, _, _, _ = _forces(y, sc, p[P_U])
    _body_events(p[P_MP], p[P_SP], y[0] * sc[0], y[1] * sc[1], F, L / 2, F_STICK, DV, g, 0)
    _body_events(p[P_MS], p[P_SS], y[2] * sc[2], y[3] * sc[3], Fs, XS_MAX, FFS, DVS, g, 5)
    g[10] = sign * (y[0] * sc[0] - end)


@njit
def _switch(i: int, y: np.ndarray, p: np.ndarray) -> None:
    """``Lean.switch``: apply event ``i`` (0-4 piston, 5-9 spool) to the modes and ``y``."""
    body, ev = divmod(i, 5)
    ip, iv = (0, 1) if body == 0 else (2, 3)
    lim, f_st, dv = (L / 2, F_STICK, DV) if body == 0 else (XS_MAX, FFS, DVS)
    im, i_s = (P_MP, P_SP) if body == 0 else (P_MS, P_SS)
    mode, s = p[im], p[i_s]
    F, Fs, _, _, _, _ = _forces(y, np.ones(NY), p[P_U])
    mode, s, y[ip], y[iv] = _transition(mode, s, ev, F if body == 0 else Fs, y[ip], y[iv],
                                        lim, f_st, dv)
    p[im], p[i_s] = mode, s


@njit
def _settle(y: np.ndarray, p: np.ndarray) -> None:
    """``Lean.settle``: held bodies break away where the forces exceed sticking."""
    F, Fs, _, _, _, _ = _forces(y, np.ones(NY), p[P_U])
    if _breaks_away(p[P_MP], F, F_STICK, y[0], L / 2):
        p[P_MP], p[P_SP] = BAND, (1.0 if F > 0 else -1.0)
    if _breaks_away(p[P_MS], Fs, FFS, y[2], XS_MAX):
        p[P_MS], p[P_SS] = BAND, (1.0 if Fs > 0 else -1.0)


@njit
def _first_crossing(zs: np.ndarray, p: np.ndarray, active: np.ndarray, end: float,
                    sign: float, g: np.ndarray) -> int:
    """The first row ``k >= 1`` of ``zs`` at which an active event function is >= 0, or -1."""
    for k in range(1, zs.shape[0]):
        _events(zs[k], SCALE, p, end, sign, g)
        for j in range(NEV):
            if active[j] and g[j] >= 0.0:
                return k
    return -1


@njit
def _integrate(funcptr: int, z0: np.ndarray, grid: np.ndarray, p: np.ndarray, rtol: float,
               counts: np.ndarray) -> tuple:
    """One numbalsoda ``lsoda`` call, counted: the solution on ``grid``, whether it succeeded.

    The states are scaled, so the scalar ``atol = rtol`` is ``lean_run``'s ``rtol * scale``.
    """
    counts[0] += 1
    return lsoda(funcptr, z0, grid, data=p, rtol=rtol, atol=rtol, mxstep=MXSTEP)


@njit
def _integrate_or_fail(funcptr: int, z0: np.ndarray, grid: np.ndarray, p: np.ndarray,
                       rtol: float, counts: np.ndarray) -> np.ndarray:
    """``_integrate`` where a failure is an error (inside a bracket, short of its event)."""
    zs, ok = _integrate(funcptr, z0, grid, p, rtol, counts)
    if not ok:
        raise RuntimeError("LSODA failed inside an event's bracket")
    return zs


@njit
def _locate(funcptr: int, ta: float, za: np.ndarray, tb: float, zb: np.ndarray,
            p: np.ndarray, active: np.ndarray, end: float, sign: float, rtol: float,
            counts: np.ndarray) -> tuple:
    """The earliest crossing in ``(ta, tb]``: its time, scaled state and event."""
    g = np.empty(NEV)
    while tb - ta > H_LOC:
        grid = np.linspace(ta, tb, FINE + 1)
        zs = _integrate_or_fail(funcptr, za.copy(), grid, p, rtol, counts)
        k = _first_crossing(zs, p, active, end, sign, g)
        if k < 0:  # the finer run crosses only just past tb: take its last interval
            k = FINE
        ta, za, tb, zb = grid[k - 1], zs[k - 1].copy(), grid[k], zs[k].copy()
    ga, gb = np.empty(NEV), np.empty(NEV)
    _events(za, SCALE, p, end, sign, ga)
    _events(zb, SCALE, p, end, sign, gb)
    t_hit, i_hit = tb, -1
    for j in range(NEV):
        if active[j] and gb[j] >= 0.0:
            frac = 1.0 if gb[j] == ga[j] else min(1.0, max(0.0, -ga[j] / (gb[j] - ga[j])))
            tj = ta + frac * (tb - ta)
            if i_hit < 0 or tj < t_hit:
                t_hit, i_hit = tj, j
    if i_hit < 0:  # none crosses in the last bracket (a bracket taken past tb above)
        counts[2] += 1
        i_hit = int(np.argmax(np.where(active, gb, -np.inf)))
        return tb, zb, i_hit
    if t_hit <= ta:
        return ta, za, i_hit
    zs = _integrate_or_fail(funcptr, za.copy(), np.array([ta, t_hit]), p, rtol,
                            counts)
    return t_hit, zs[1].copy(), i_hit


@njit
def _time_to_crossing(g0: float, g1: float, g2: float, h: float) -> float:
    """How long after the last point the quadratic through ``g0, g1, g2`` reaches zero.

    The points are ``h`` apart, ``g2 < 0``; ``inf`` where it does not reach zero ahead.
    """
    b = (3 * g2 - 4 * g1 + g0) / (2 * h)
    c = (g2 - 2 * g1 + g0) / (2 * h * h)
    if c != 0.0:
        disc = b * b - 4 * c * g2
        if disc >= 0.0:
            q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
            s1, s2 = q / c, (g2 / q if q != 0.0 else math.inf)
            best = math.inf
            for s in (s1, s2):
                if 0.0 < s < best:
                    best = s
            if best < math.inf:
                return best
    return -g2 / b if b > 0.0 else math.inf


@njit
def _window_end(t: float, w: float, t_end: float, h: float, g: np.ndarray,
                active: np.ndarray) -> float:
    """The next window's end: ``t + w``, shortened to a little past the predicted crossing.

    The prediction is the earliest crossing of the quadratics through the active event
    functions' last three grid values (``g[0:3]``, ``h`` apart, the last at ``t``); ``h = 0``:
    no prediction.
    """
    stop = t + w
    if h > 0.0:
        for j in range(NEV):
            if active[j]:
                s = _time_to_crossing(g[0, j], g[1, j], g[2, j], h)
                stop = min(stop, t + max(W0, (1.0 + MARGIN) * s))
    return min(stop, t_end)


@njit
def _peer(funcptr: int, rtol: float) -> tuple:
    """Two cycles on the compiled peer: the six figures, the evaluations and the counts.

    The figures: extension time, retraction time and supply air of cycle 0, then cycle 1;
    the counts as ``compiled_run`` says.
    """
    y = np.zeros(NY)
    y[0] = -L / 2
    V1, V2 = V01, V02 + A2 * L
    y[4], y[6] = PA * V1 / (R * TW), PS * V2 / (R * TW)
    y[5], y[7] = y[4] * CV * TW, y[6] * CV * TW
    p = np.zeros(6)
    p[P_MP], p[P_SP], p[P_MS], p[P_SS], p[P_U] = HELD, 1.0, HELD, 1.0, 0.0
    # lsoda calls, restarts, crossings taken at a bracket's end, failed windows, windows
    counts = np.zeros(5, np.int64)
    figures = np.zeros(6)
    g0, g_scan, g_last = np.empty(NEV), np.empty(NEV), np.empty((3, NEV))
    active = np.zeros(NEV, np.bool_)
    t, i = 0.0, -1
    for cycle in range(2):
        m0 = y[8]
        for step in range(4):
            dwell = step % 2 == 1
            sign = 1.0 if step == 0 else -1.0
            end = sign * (L / 2 - 5e-4)
            if not dwell:
                p[P_U] = sign
            t0 = t
            t_end = t0 + (0.5 if dwell else 5.0)
            _settle(y, p)
            done = False
            while not done:
                _events(y, np.ones(NY), p, end, sign, g0)
                for j in range(10):  # -1: inactive; >= 0: on its switch now
                    active[j] = g0[j] != -1.0 and g0[j] < 0.0
                active[10] = not dwell
                z = y / SCALE
                w, h = W0, 0.0
                while True:
                    tw = _window_end(t, w, t_end, h, g_last, active)
                    grid = np.linspace(t, tw, GRID + 1)
                    zs, ok = _integrate(funcptr, z, grid, p, rtol, counts)
                    counts[4] += 1
                    if not ok:  # run into trouble past an event, in the old mode: retry
                        counts[3] += 1
                        if tw - t < 1e-9:
                            raise RuntimeError("LSODA failed on a window of under 1 ns")
                        w, h = 0.5 * (tw - t), 0.0
                        continue
                    k = _first_crossing(zs, p, active, end, sign, g_scan)
                    if k < 0:
                        for r in range(3):
                            _events(zs[GRID - 2 + r], SCALE, p, end, sign, g_last[r])
                        h, t, z = grid[GRID] - grid[GRID - 1], tw, zs[GRID].copy()
                        if t >= t_end:
                            done = True
                            break
                        if p[P_MP] == HELD and p[P_MS] == HELD:
                            # nothing moves: overrunning an event is harmless, and LSODA
                            # restarted in a quiet, stiff state may be slow (at rtol 1e-4)
                            w, h = t_end - t, 0.0
                        else:
                            w = min(GROW * w, W_MAX)
                        continue
                    t, z, i = _locate(funcptr, grid[k - 1], zs[k - 1].copy(), grid[k],
                                      zs[k].copy(), p, active, end, sign, rtol, counts)
                    if i == 10:
                        done = True
                    break
                y = z * SCALE
                if not done:
                    _switch(i, y, p)
                    _settle(y, p)
                    counts[1] += 1
                    if counts[1] > 10_000:
                        raise RuntimeError("the compiled peer restarted 10,000 times")
            if not dwell:
                figures[3 * cycle + (0 if step == 0 else 1)] = t - t0
        figures[3 * cycle + 2] = y[8] - m0
    return figures, int(p[P_NFEV]), counts


def compiled_run(rtol: float) -> tuple[dict[str, float], int, np.ndarray]:
    """Two cycles on the compiled peer: figures (as ``lean_run``'s), evaluations, counts.

    The counts: LSODA calls, restarts, crossings taken at a bracket's end (a fallback), failed
    windows (retried at half length), windows.
    """
    fig, nfev, counts = _peer(rhs_cfunc.address, rtol)
    names = ("extension_time_0", "retraction_time_0", "supply_air_0",
             "extension_time_1", "retraction_time_1", "supply_air_1")
    return dict(zip(names, fig, strict=True)), nfev, counts


def check_port(n: int = 200, seed: int = 1) -> float:
    """Largest relative difference of the compiled rhs and event functions from ``Lean``'s.

    Over ``n`` random states, modes, friction signs and commands.
    """
    rng = np.random.default_rng(seed)
    lean = Lean()
    worst = 0.0
    for _ in range(n):
        y = np.empty(NY)
        y[0], y[1] = rng.uniform(-L / 2, L / 2), rng.uniform(-2, 2)
        y[2], y[3] = rng.uniform(-XS_MAX, XS_MAX), rng.uniform(-0.5, 0.5)
        for c in (4, 6):
            V = (V01 + A1 * (L / 2 + y[0])) if c == 4 else (V02 + A2 * (L / 2 - y[0]))
            T = rng.uniform(250, 350)
            y[c] = rng.uniform(0.9 * PA, PS) * V / (R * T)
            y[c + 1] = y[c] * CV * T
        y[8] = 0.0
        lean.mp, lean.ms = rng.integers(0, 3, 2)
        lean.sp, lean.ss = rng.choice([-1.0, 1.0], 2)
        lean.u = rng.choice([-1.0, 0.0, 1.0])
        p = np.array([lean.mp, lean.sp, lean.ms, lean.ss, lean.u, 0.0])
        dz = np.empty(NY)
        _derivs(y / SCALE, dz, p)
        want = lean.rhs(0.0, y)
        worst = max(worst, np.max(np.abs(dz * SCALE - want) / (np.abs(want) + 1e-300)))
        g = np.empty(NEV)
        _events(y / SCALE, SCALE, p, 0.0, 1.0, g)
        want = np.array(lean.event_values(y))
        worst = max(worst, np.max(np.abs(g[:10] - want) / (np.abs(want) + 1e-300)))
    return float(worst)


def main() -> None:
    """Run everything and print the table."""
    repeat = start(__doc__.splitlines()[0])
    print(f"compiled port against Lean (rhs, event functions): largest relative difference "
          f"{check_port():.1e}")
    compiled_run(1e-4)  # numba's compilation, outside the timings
    tight = tight_figures()
    # every fast run (the peer's, pneusim's) timed in turn, round after round, so that the
    # machine's load of the moment falls on each alike (bench.best_times)
    runs = [("compiled LSODA peer", rtol, lambda r=rtol: compiled_run(r)) for rtol in RTOLS]
    for rtol in sorted(RTOLS + BETWEEN, reverse=True):
        runs += pneusim_runs(rtol)
    times, outs = best_times([run for _, _, run in runs], repeat, warm=True)
    rows, notes = [], []
    for rtol in RTOLS:
        dt, (fig, steps, nfev) = best(lambda r=rtol: lean_run("LSODA", r), max(1, repeat - 1))
        rows.append(("lean scipy LSODA", rtol, dt, steps, nfev, error(fig, tight)))
    for (name, rtol, _), dt, out in zip(runs, times, outs, strict=True):
        if name != "compiled LSODA peer":
            rows.append(pneusim_row(name, rtol, dt, out, tight))
            continue
        fig, nfev, counts = out
        rows.append((name, rtol, dt, np.nan, nfev, error(fig, tight)))
        notes.append(f"rtol {rtol:g}: compiled peer: {counts[0]} lsoda calls ({counts[4]} "
                     f"windows, {counts[3]} failed), {counts[1]} restarts, {counts[2]} "
                     "crossing(s) taken at a bracket's end")
    order = {r: i for i, r in enumerate(RTOLS + BETWEEN)}  # the peer's tolerances first
    first = {"compiled LSODA peer": 0, "lean scipy LSODA": 1}  # then pneusim's runs
    rows.sort(key=lambda row: (order[row[1]], first.get(row[0], 2)))
    table = print_table(rows)
    print("\n".join(notes))
    print(matched_accuracy(table))
    print(f"load average at the end {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


BETWEEN = (3e-5, 1e-5, 3e-7, 1e-7, 3e-9, 1e-9)
"""Tolerances between the peer's, by half decades, at which pneusim is run as well: the
accuracy a user wants is reached at whatever rtol reaches it, and the matched-accuracy lines
choose from all (a grid of whole decades matched the peer's error at an rtol that was up to
ten times tighter than needed)."""
ENGINE_RUNS = ("pneusim engine", "engine esdirk3", "engine esdirk4", "engine bdf")
"""The bare engine's rows of the table (each of its integrators), compared at matched
accuracy."""


def matched_accuracy(table: pd.DataFrame) -> str:
    """The engine against the peer at matched accuracy, one line per peer's tolerance.

    The fastest bare engine run (any integrator, any rtol of the table) whose error is no
    larger than the peer's, and its time over the peer's.
    """
    engine = table[table.run.isin(ENGINE_RUNS)]
    lines = ["at matched accuracy (the fastest engine run whose error is no larger than the "
             "peer's):"]
    for _, peer in table[table.run == "compiled LSODA peer"].iterrows():
        good = engine[engine["max_error_%"] <= peer["max_error_%"]]
        head = f"  peer at rtol {peer.rtol:g} ({peer['max_error_%']:.3g} %, " \
               f"{peer.time_ms:.3g} ms): "
        if good.empty:
            lines.append(head + "no engine run of the table is as accurate")
            continue
        best_run = good.loc[good.time_ms.idxmin()]
        lines.append(head + f"{best_run.run} at rtol {best_run.rtol:g} "
                     f"({best_run['max_error_%']:.3g} %, {best_run.time_ms:.3g} ms), "
                     f"{best_run.time_ms / peer.time_ms:.2f} times the peer's time")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
