"""The compiled engine's growing arrays: the tubes' delay history and the recorded rows.

Both are preallocated and grow by doubling; the delay history is also trimmed to what the
delay still needs, so that its memory does not grow with the length of a run. A function
that may grow an array returns the arrays to use from then on.
"""

from __future__ import annotations

import numpy as np

from ..model import assembly
from ..model.layout import ND, NO, NY, keep_chambers_between
from .cache import compiled
from .esdirk import hermite


@compiled()
def store_waves(t, ht, hw, hn, w, tau_keep):
    """Append the waves ``w`` sent at ``t``; trim or grow the history when it is full.

    A value at the last stored time replaces it. Returns ``(ht, hw, hn)``.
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
def record(t, y, k, d, ht, hw, hn, step, rec, nrec, dy, out):
    """Append one row (time, state, outputs, discrete state, step); ``(rec, nrec + 1)``.

    ``rec`` is the tuple ``(rec_t, rec_y, rec_o, rec_d, rec_s)``, new when it had to grow.
    """
    rec_t, rec_y, rec_o, rec_d, rec_s = rec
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
    assembly.evaluate(t, y, k, d, ht, hw, hn, dy, out)
    rec_t[nrec] = t
    rec_y[nrec, :] = y
    rec_o[nrec, :] = out
    rec_d[nrec, :] = d
    rec_s[nrec] = step
    return (rec_t, rec_y, rec_o, rec_d, rec_s), nrec + 1


@compiled()
def record_span(t, t_b, h, y, f0, y1, f1, k, d, ht, hw, hn, step, dt_out, n_out, rec, nrec,
                yp, dy, out):
    """Record the output grid points in ``(t, t_b]`` of the step from ``t`` (Hermite).

    Returns ``(rec, nrec, n_out)``.
    """
    while n_out * dt_out <= t_b:
        tg = n_out * dt_out
        if tg > t:
            s = (tg - t) / h
            hermite(s, h, y, f0, y1, f1, yp)
            keep_chambers_between(s, y, y1, yp)
            rec, nrec = record(tg, yp, k, d, ht, hw, hn, step, rec, nrec, dy, out)
        n_out += 1
    return rec, nrec, n_out
