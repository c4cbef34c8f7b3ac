"""The compiled engine's growing arrays: the tubes' delay history and the recorded rows.

Both are preallocated and grow by doubling; the delay history is also trimmed to what the
delay still needs, so that its memory does not grow with the length of a run. Making room
(:func:`room_for_waves`, :func:`room_for_rows`, which return the arrays to use from then
on) is Python's, between calls of the integrator's loop, which pauses before a step that
might not find room (:data:`pneusim.engines.compiled.ROOM`); writing into them
(:func:`store_waves`, :func:`record`, :func:`record_span`) is compiled, and only borrows
the arrays.

A step's rows on the output grid are written in two halves. While the loop runs, what
depends on the moment (the time, the discrete state, the step, the waves arriving then and
the nodes' pressures, :func:`record_moment`) goes into the rows, and the step itself (its
ends and their slopes) into a small buffer of spans; the rows' states (the step's cubic
Hermite, :func:`record_state`) are filled in from the buffer when it is full and before the
call returns (:func:`fill_spans`), all at once. Filled in a tight loop, a row costs about
half what it cost inside the integrator's loop, and each row is the same to the last bit:
the same arithmetic on the same numbers.
"""

from __future__ import annotations

import numpy as np

from ..model import assembly
from ..model.layout import (
    N_REC,
    ND,
    NO,
    NY,
    REC_D,
    REC_O,
    REC_PV,
    REC_STEP,
    REC_T,
    REC_W,
    REC_Y,
    keep_chambers_between,
)
from ..model.tubes import interval_tangents
from .cache import compiled
from .esdirk import hermite

SPAN_ROWS = 64
"""Steps a call of the integrator's loop keeps in its buffer of spans before their rows'
states are filled in (:func:`fill_spans`); a buffer of 42 kB, which stays in the cache."""
SP_T, SP_H, SP_R0, SP_R1 = 0, 1, 2, 3
"""A span's columns: the step's start and length, s, and the rows it has, ``[r0, r1)``."""
SP_Y0 = 4
SP_F0 = SP_Y0 + NY
SP_Y1 = SP_F0 + NY
SP_F1 = SP_Y1 + NY
N_SPAN = SP_F1 + NY
"""Then the step's start state, its slope there, its end state and its slope there."""


def room_for_waves(t: float, ht: np.ndarray, hw: np.ndarray, hn: int, tau_keep: float
                   ) -> tuple[np.ndarray, np.ndarray, int]:
    """Room in the history for one more entry after ``t``: trimmed, or grown when it is full.

    Trimming keeps the last point at or before ``t - tau_keep`` and everything after it;
    where there is none to drop, the arrays are doubled. Returns ``(ht, hw, hn)``. Called
    from Python between calls of the integrator's loop, which pauses for it (the loop then
    never replaces an array, whose references it would count at every step).
    """
    i0 = int(np.searchsorted(ht[1:hn], t - tau_keep, side="right"))
    if i0 > 0:
        m = hn - i0
        ht[:m] = ht[i0:hn].copy()
        hw[:m] = hw[i0:hn].copy()
        return ht, hw, m
    ht2 = np.empty(2 * ht.size)
    hw2 = np.zeros((2 * ht.size, hw.shape[1]))
    ht2[:hn] = ht[:hn]
    hw2[:hn] = hw[:hn]
    return ht2, hw2, hn


@compiled(borrows=True)
def store_waves(t, ht, hw, hn, w):
    """Append the waves sent at ``t`` and their slopes (room made before); the new count.

    ``w`` holds the ``n`` waves, then their ``n`` slopes, which the row keeps for the
    intervals before and after ``t`` alike, and the tangents of the interval that ends
    there (:data:`pneusim.model.tubes.HISTORY_BLOCKS`). A value at the last stored time
    replaces it.
    """
    if not (hn > 0 and t <= ht[hn - 1]):
        hn += 1
    ht[hn - 1] = t
    n = w.size // 2
    for j in range(n):
        hw[hn - 1, j] = w[j]
        hw[hn - 1, n + j] = w[n + j]
        hw[hn - 1, 2 * n + j] = w[n + j]
    if hn > 1:
        interval_tangents(ht, hw, hn - 1)
    return hn


@compiled(borrows=True)
def restart_waves(hw, hn, w):
    """The slopes ``w[n:2n]`` as the last stored row's after its time: a switch's there."""
    n = w.size // 2
    for j in range(n):
        hw[hn - 1, 2 * n + j] = w[n + j]


def room_for_rows(rec: np.ndarray, nrec: int, n_rows: int) -> np.ndarray:
    """The record array with room for ``n_rows`` rows in all, its first ``nrec`` kept.

    Doubled as often as it takes; called from Python between calls of the loop, as
    :func:`room_for_waves` is.
    """
    if n_rows <= rec.shape[0]:
        return rec
    size = rec.shape[0]
    while size < n_rows:
        size *= 2
    grown = np.empty((size, N_REC))
    grown[:nrec] = rec[:nrec]
    return grown


@compiled(borrows=True)
def recorded(rec, nrec, t):
    """Whether the records ``rec[:nrec]`` end at time ``t`` (or later) already."""
    return nrec > 0 and rec[nrec - 1, REC_T] >= t


@compiled()
def rows_due(t_b, dt_out, n_out):
    """The most output grid points ``n dt_out`` (``n >= n_out``) up to ``t_b``."""
    return max(0, int(t_b / dt_out) - n_out + 2)


@compiled(borrows=True)
def record_moment(t, k, d, ht, hw, hn, step, rec, nrec, pv):
    """Write into row ``nrec`` what depends on the moment ``t``; returns ``nrec + 1``.

    The time, the discrete state, the step and the waves arriving at the tubes' ends
    (:func:`~pneusim.model.assembly.arriving_waves`), with ``pv``, the pressures its tubes'
    nodes are to be solved from. The row's state is written by :func:`record_state`.
    """
    rec[nrec, REC_T] = t
    for i in range(ND):
        rec[nrec, REC_D + i] = d[i]
    rec[nrec, REC_STEP] = step
    c1v, c1c, c2v, c2c = assembly.arriving_waves(t, k, ht, hw, hn)
    rec[nrec, REC_W] = c1v
    rec[nrec, REC_W + 1] = c1c
    rec[nrec, REC_W + 2] = c2v
    rec[nrec, REC_W + 3] = c2c
    rec[nrec, REC_PV] = pv[0]
    rec[nrec, REC_PV + 1] = pv[1]
    return nrec + 1


@compiled(borrows=True)
def record_state(y, k, rec, r):
    """Write the state ``y`` and the chambers' states among the outputs into row ``r``.

    The chambers' states: :func:`~pneusim.model.assembly.held_outputs`.
    """
    for i in range(NY):
        rec[r, REC_Y + i] = y[i]
    assembly.held_outputs(y, k, rec, r, REC_O)


@compiled(borrows=True)
def record(t, y, k, d, ht, hw, hn, step, rec, nrec, pv):
    """Write one row into the record array ``rec`` at ``nrec``; returns ``nrec + 1``.

    Room must have been made (:func:`room_for_rows`). A row holds the time, the state, the
    chambers' states among the outputs (:func:`~pneusim.model.assembly.held_outputs`), the
    discrete state, the step and the waves arriving at the tubes' ends (the columns
    :data:`~pneusim.model.layout.REC_T` on), with ``pv``, the pressures its tubes' nodes
    are to be solved from: what its other outputs are evaluated from when they are read
    (:func:`fill_outputs`). Nothing else is evaluated here.
    """
    record_state(y, k, rec, nrec)
    return record_moment(t, k, d, ht, hw, hn, step, rec, nrec, pv)


@compiled(borrows=True)
def fill_outputs(rec, nrec, k, y, d, dy, out):
    """Evaluate the outputs of the rows ``rec[:nrec]`` from what :func:`record` kept.

    Each row is evaluated at its time, state, discrete state and arriving waves, its tubes'
    nodes solved from the pressures it kept
    (:func:`pneusim.model.assembly.evaluate_with_waves`): the outputs an evaluation while
    the run recorded it would have given, to the last bit. ``y``, ``d``, ``dy`` (``NY``,
    ``ND``, ``NY`` long) and ``out`` (``NO``) are scratch. It borrows them, as the model's
    own functions do: numba compiles a function once for each set of options its callers
    are compiled with, and this way the model's evaluation compiled for the integrator
    serves here too.
    """
    for r in range(nrec):
        for i in range(NY):
            y[i] = rec[r, REC_Y + i]
        for i in range(ND):
            d[i] = rec[r, REC_D + i]
        assembly.evaluate_with_waves(rec[r, REC_T], y, k, d, rec[r, REC_W], rec[r, REC_W + 1],
                                     rec[r, REC_W + 2], rec[r, REC_W + 3], dy, out,
                                     rec[r, REC_PV], rec[r, REC_PV + 1])
        for i in range(NO):
            rec[r, REC_O + i] = out[i]


@compiled(borrows=True)
def record_span(t, t_b, h, y, f0, y1, f1, k, d, ht, hw, hn, step, dt_out, n_out, rec, nrec,
                sp, nsp, yp, pv):
    """Record the output grid points in ``(t, t_b]`` of the step from ``t``.

    Room for :func:`rows_due` rows must have been made (:func:`room_for_rows`, before the
    integrator's loop takes the step). What depends on the moment is written into the rows
    now (:func:`record_moment`); the step into the buffer of spans ``sp`` at ``nsp``, from
    which the rows' states are filled in (:func:`fill_spans`, here when the buffer is full;
    ``yp`` is scratch). Returns ``(nrec, n_out, nsp)``.
    """
    r0 = nrec
    while n_out * dt_out <= t_b:
        tg = n_out * dt_out
        if tg > t:
            nrec = record_moment(tg, k, d, ht, hw, hn, step, rec, nrec, pv)
        n_out += 1
    if nrec > r0:
        sp[nsp, SP_T] = t
        sp[nsp, SP_H] = h
        sp[nsp, SP_R0] = r0
        sp[nsp, SP_R1] = nrec
        for i in range(NY):
            sp[nsp, SP_Y0 + i] = y[i]
            sp[nsp, SP_F0 + i] = f0[i]
            sp[nsp, SP_Y1 + i] = y1[i]
            sp[nsp, SP_F1 + i] = f1[i]
        nsp += 1
        if nsp == sp.shape[0]:
            nsp = fill_spans(sp, nsp, k, rec, yp)
    return nrec, n_out, nsp


@compiled(borrows=True)
def fill_spans(sp, nsp, k, rec, yp):
    """Fill in the states of the rows of the spans ``sp[:nsp]``; returns 0 (the buffer empty).

    Each row's state is its step's cubic Hermite at the row's time
    (:func:`~pneusim.engines.esdirk.hermite`), kept between the step's ends where it would
    take a chamber outside them (:func:`~pneusim.model.layout.keep_chambers_between`), and
    written with its chambers' states (:func:`record_state`). ``yp`` is scratch.
    """
    for j in range(nsp):
        t = sp[j, SP_T]
        h = sp[j, SP_H]
        y0 = sp[j, SP_Y0:SP_F0]
        y1 = sp[j, SP_Y1:SP_F1]
        for r in range(int(sp[j, SP_R0]), int(sp[j, SP_R1])):
            s = (rec[r, REC_T] - t) / h
            hermite(s, h, y0, sp[j, SP_F0:SP_Y1], y1, sp[j, SP_F1:N_SPAN], yp)
            keep_chambers_between(s, y0, y1, yp)
            record_state(yp, k, rec, r)
    return 0
