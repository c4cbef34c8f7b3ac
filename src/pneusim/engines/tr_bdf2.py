"""TR-BDF2, the compiled engine's integrator: its stages, Newton solver, error and interpolant.

One step from ``t`` to ``t + h`` (Bank et al., 1985; Hosea and Shampine, 1996):

1. a trapezoidal stage to ``t + gamma h``, ``z = y + (gamma h / 2) (f(t, y) + f(z))``;
2. a BDF2 stage to ``t + h``, ``y1 = A_Z z - B_Y y + (gamma h / 2) f(y1)``;

with ``gamma = 2 - sqrt(2)``, so that both stages solve a system with the same matrix
``I - (gamma / 2) h J``; L-stable and second order. Each stage is solved by a simplified
Newton iteration with that matrix (:func:`newton`). The stages and the error norm are
written out in the loop of :func:`pneusim.engines.compiled.integrate_span`, whose comments
name each step: called as functions, with their dozen arrays each, they made a run 8 %
slower (numba passes every array field by field and counts its references). The local error
``(-3 gamma^2 + 4 gamma - 2) / (12 (2 - gamma)) h^3 y'''`` is estimated from the three
slopes of the step and filtered through the Newton matrix (:func:`error_norm`), which keeps
the estimate bounded on stiff components. The Jacobian is a forward difference over the
states that feed back (:func:`jacobian`); the quadratures ride along, so the matrix has a
block form that is inverted on its dynamic block only (:func:`newton_matrix`). Between the
step's ends the solution is the cubic Hermite interpolant (:func:`hermite`), on which
switches are located and the output grid is sampled.

All compiled (:func:`pneusim.engines.cache.compiled`); ``k`` is the model's constants,
``d`` the discrete state, ``(ht, hw, hn)`` the tubes' delay history.
"""

from __future__ import annotations

import math

import numpy as np

from ..model import assembly
from ..model.layout import N_DYN, NY, keep_resting_positions
from . import rules
from .cache import compiled

GAMMA = 2.0 - math.sqrt(2.0)
DG = 0.5 * GAMMA
A_Z = 1.0 / (GAMMA * (2.0 - GAMMA))
B_Y = (1.0 - GAMMA) ** 2 / (GAMMA * (2.0 - GAMMA))
C_ERR = (-3.0 * GAMMA**2 + 4.0 * GAMMA - 2.0) / (12.0 * (2.0 - GAMMA))
NEWTON_TOL = 0.03
"""Newton has converged when its weighted correction falls below this."""
NEWTON_MAXIT = 7
SLOW_NEWTON = 4
"""A step whose stages took more Newton iterations than this refreshes the Jacobian."""


@compiled()
def wnorm(v: np.ndarray, w: np.ndarray) -> float:
    """Root-mean-square norm of ``v`` weighted by ``w``."""
    s = 0.0
    for i in range(v.size):
        q = v[i] / w[i]
        s += q * q
    return math.sqrt(s / v.size)


@compiled()
def jacobian(t, y, f0, k, d, ht, hw, hn, scale, J, yp, dy, out):
    """Forward-difference Jacobian of the right-hand side over the feedback states."""
    for j in range(NY):
        yp[j] = y[j]
    for j in range(N_DYN):
        hj = rules.fd_step(y[j], scale[j])
        yp[j] = y[j] + hj
        assembly.evaluate(t, yp, k, d, ht, hw, hn, dy, out)
        for i in range(NY):
            J[i, j] = (dy[i] - f0[i]) / hj
        yp[j] = y[j]


@compiled()
def newton_matrix(J, h, Minv_dd, C):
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
def solve(Minv_dd, C, r, x):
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
def hermite(s, h, y0, f0, y1, f1, out):
    """Cubic Hermite interpolant at ``t0 + s h`` (bodies at rest stay exactly put)."""
    s2 = s * s
    s3 = s2 * s
    h00 = 2.0 * s3 - 3.0 * s2 + 1.0
    h10 = s3 - 2.0 * s2 + s
    h01 = -2.0 * s3 + 3.0 * s2
    h11 = s3 - s2
    for i in range(y0.size):
        out[i] = h00 * y0[i] + h10 * h * f0[i] + h01 * y1[i] + h11 * h * f1[i]
    keep_resting_positions(out, y0, f0, f1)


@compiled()
def newton(ts, x, b, h, k, d, ht, hw, hn, Minv, C, wt, fx, out, r, delta):
    """Solve ``x = b + DG h f(ts, x)`` by simplified Newton, in place; ``(converged, iters)``.

    Converged when the weighted correction falls below ``NEWTON_TOL``; abandoned when it
    stops shrinking fast enough or is not finite.
    """
    nrm_prev = 0.0
    for it in range(NEWTON_MAXIT):
        assembly.evaluate(ts, x, k, d, ht, hw, hn, fx, out)
        for i in range(NY):
            r[i] = -(x[i] - b[i] - DG * h * fx[i])
        solve(Minv, C, r, delta)
        for i in range(NY):
            x[i] += delta[i]
        nrm = wnorm(delta, wt)
        if not math.isfinite(nrm):
            return False, it + 1
        if nrm < NEWTON_TOL:
            return True, it + 1
        if it > 0 and nrm > 0.9 * nrm_prev:
            return False, it + 1
        nrm_prev = nrm
    return False, NEWTON_MAXIT
