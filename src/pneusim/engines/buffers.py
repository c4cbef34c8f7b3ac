"""The compiled engine's growing arrays: the tubes' delay history and the recorded rows.

Both are preallocated and grow by doubling; the delay history is also trimmed to what the
delay still needs, so that its memory does not grow with the length of a run. Making room
(:func:`room_for_waves`, :func:`room_for_rows`, which return the arrays to use from then
on) is Python's, between calls of the integrator's loop, which pauses before a step that
might not find room (:data:`pneusim.engines.compiled.ROOM`); writing into them
(:func:`store_waves`, :func:`record`, :func:`record_span`) is compiled, and only borrows
the arrays.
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
def record(t, y, k, d, ht, hw, hn, step, rec, nrec, pv):
    """Write one row into the record array ``rec`` at ``nrec``; returns ``nrec + 1``.

    Room must have been made (:func:`room_for_rows`). A row holds the time, the state, the
    chambers' states among the outputs (:func:`~pneusim.model.assembly.held_outputs`), the
    discrete state, the step and the waves arriving at the tubes' ends (the columns
    :data:`~pneusim.model.layout.REC_T` on), with ``pv``, the pressures its tubes' nodes
    are to be solved from: what its other outputs are evaluated from when they are read
    (:func:`fill_outputs`). Nothing else is evaluated here.
    """
    rec[nrec, REC_T] = t
    for i in range(NY):
        rec[nrec, REC_Y + i] = y[i]
    assembly.held_outputs(y, k, rec, nrec, REC_O)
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
                yp, pv):
    """Record the output grid points in ``(t, t_b]`` of the step from ``t`` (Hermite).

    Room for :func:`rows_due` rows must have been made (:func:`room_for_rows`, before the
    integrator's loop takes the step). Returns ``(nrec, n_out)``.
    """
    while n_out * dt_out <= t_b:
        tg = n_out * dt_out
        if tg > t:
            s = (tg - t) / h
            hermite(s, h, y, f0, y1, f1, yp)
            keep_chambers_between(s, y, y1, yp)
            nrec = record(tg, yp, k, d, ht, hw, hn, step, rec, nrec, pv)
        n_out += 1
    return nrec, n_out
