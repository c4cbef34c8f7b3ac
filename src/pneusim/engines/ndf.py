"""The compiled engine's variable-order integrator: the numerical differentiation formulas.

The NDF of orders 1 to 5 (Shampine and Reichelt, 1997, SIAM J. Sci. Comput. 18, 1-22), in
the form of scipy's ``BDF`` method, which uses them by default: the solution's backward
differences ``D_j = nabla^j y_n`` (``j = 0 .. q + 2``), kept for a constant step ``h`` and
rescaled when the step changes, carry the history. A step of order ``q`` from ``t_n`` to
``t_n + h``:

- predictor ``y_p = sum_{j=0}^{q} D_j``;
- corrector ``y_{n+1} = y_p + d``, with ``d`` solving ``c f(t_{n+1}, y_p + d) = psi + d``,
  ``c = h / alpha_q`` and ``psi = sum_{j=1}^{q} gamma_j D_j / alpha_q``; that is
  ``y_{n+1} = b + c f(t_{n+1}, y_{n+1})`` with ``b = y_p - psi``, the equation the ESDIRK
  stages solve (:func:`pneusim.engines.esdirk.newton`, with ``gh = c``), so the slope at the
  step's end is ``(y_{n+1} - b) / c``, from the corrector's own equation (no evaluation);
- local error ``E_q d``, in the norm of the ESDIRKs' error, its weights ``atol + rtol
  max(|y_n|, |y_p|)`` (:func:`pneusim.model.layout.tolerance_weights`) from the predictor,
  the same for Newton's iteration;
- then ``D_{q+2} = d - D_{q+1}``, ``D_{q+1} = d`` and ``D_j += D_{j+1}`` for ``j = q .. 0``.

with ``gamma_j = sum_{i<=j} 1/i``, ``alpha_j = (1 - kappa_j) gamma_j`` and ``E_j = kappa_j
gamma_j + 1/(j + 1)`` (:data:`TABLE`), ``kappa`` the NDF's coefficients (zero at order 5:
there the formula is BDF5). After ``q + 1`` steps of the same size the order may change by
one: the error estimates at orders ``q - 1`` (``E_{q-1} D_q``) and ``q + 1`` (``E_{q+1}
D_{q+2}``) are set beside the present one, and the order whose step would be longest is
taken (:func:`choose_order`). The step then changes by that factor (at most
:data:`MAX_FACTOR`, with scipy's safety factor ``0.9 (2 m + 1) / (2 m + n)``, ``m`` Newton's
most iterations and ``n`` those taken).

Every restart (a mode switch, a new span of commands) starts again at order 1 from the slope
there, as LSODA restarted at the same times would.

Why: on two tubeless reference cycles scipy's ``BDF`` (a lean Python right-hand side)
took 4,287 evaluations at rtol 1e-6 and 7,152 at 1e-8, against ``esdirk3``'s 7,276 and
23,685, at errors of the same order. Compiled here, on the same task
(``benchmarks/peers.py``), it takes 2,526 / 3,477 / 5,910 evaluations at rtol 1e-4 /
1e-6 / 1e-8 (TR-BDF2 3,538 / 6,039 / 19,053, ``esdirk4`` 5,604 / 8,911 / 13,024) and
0.82 / 0.67 / 0.38 of TR-BDF2's time, at errors of 0.022 / 0.00055 / 0.000014 % of the
stroke times and supply air (TR-BDF2 0.033 / 0.0016 / 0.000069 %). With the reference
tubes its steps are bounded by the segments' delay as the others' are, and it has no
inner stages against which the history's cubic is checked: at a given rtol its errors
there are several times TR-BDF2's (``benchmarks/ensemble.py``), which stays the default.

Tried and not kept:

- a first step after each restart from Hairer, Norsett and Wanner's estimate (one
  evaluation more): over the 16 variants of ``benchmarks/ensemble.py`` -3 to +1 % in
  evaluations, the median errors 1.3 times larger at rtol 1e-4 and 1e-6, 0.7 at 1e-8;
- Newton's tolerance 0.1 instead of 0.03: 2-10 % fewer evaluations over the 16 variants,
  the median error 3.5 times larger at rtol 1e-4; 0.01: 5-14 % more on the task alone;
- ODEPACK's corrector test (the correction times ``min(1, 1.5 rate)`` within ``0.5 /
  (q + 2)`` of what the error estimate allows, and ten times tighter): errors of percents
  and steps by the ten thousand on the task alone;
- halving the step after a failed Newton instead of quartering it: 0-8 % more evaluations.
"""

from __future__ import annotations

import numpy as np

from .cache import compiled
from .esdirk import Scheme

MAX_ORDER = 5
"""The highest order."""
MAX_FACTOR = 10.0
"""The most a step may grow at an order choice."""
MIN_FACTOR = 0.2
"""The most a rejected step shrinks in one retry."""
KAPPA = np.array([0.0, -0.1850, -1 / 9, -0.0823, -0.0415, 0.0])
"""The NDF's coefficients ``kappa_q`` by order (Shampine and Reichelt, 1997, Table 1)."""


def _table() -> np.ndarray:
    """Rows ``gamma_j``, ``alpha_j`` and ``E_j`` for ``j = 0 .. MAX_ORDER + 1``."""
    j = np.arange(1, MAX_ORDER + 1)
    gamma = np.concatenate(([0.0], np.cumsum(1.0 / j), [0.0]))
    kappa = np.concatenate((KAPPA, [0.0]))
    alpha = (1.0 - kappa) * gamma
    error = kappa * gamma + 1.0 / np.arange(1, MAX_ORDER + 3)
    return np.vstack((gamma, alpha, error))


TABLE = _table()
"""``TABLE[0, j] = gamma_j``, ``TABLE[1, j] = alpha_j``, ``TABLE[2, j] = E_j``."""
ROWS = MAX_ORDER + 3
"""Rows of the differences ``D``."""


@compiled(borrows=True)
def start(y, f, h, D):
    """The differences at a (re)start: ``D_0 = y``, ``D_1 = h f``, the others zero."""
    for i in range(y.size):
        D[0, i] = y[i]
        D[1, i] = h * f[i]
        for j in range(2, D.shape[0]):
            D[j, i] = 0.0


@compiled(borrows=True)
def step_matrix(factor, q1, M):
    """``M_ij = prod_{m=1}^{i} (m - 1 - factor j) / m`` for ``i, j < q1`` (scipy's ``R``)."""
    for j in range(q1):
        M[0, j] = 1.0
    for i in range(1, q1):
        M[i, 0] = 0.0
        for j in range(1, q1):
            M[i, j] = M[i - 1, j] * (i - 1 - factor * j) / i


UNIT = np.empty((MAX_ORDER + 1, MAX_ORDER + 1))
getattr(step_matrix, "py_func", step_matrix)(1.0, MAX_ORDER + 1, UNIT)
"""The rescaling's ``U`` (:func:`rescale`), :func:`step_matrix` for ``factor = 1``: the
same for every order (each order's is its leading block) and every step, made once."""


@compiled(borrows=True)
def rescale(D, order, factor, R, T):
    """The differences ``D_0 .. D_q`` for a step ``factor`` times the one they were kept for.

    ``D <- (R U)^T D`` with ``R`` the :func:`step_matrix` of ``factor`` and ``U`` that of 1
    (scipy's ``change_D``; ``U`` is :data:`UNIT`); ``R``: ``(q + 1)``-square scratch at
    least, ``T``: ``(q + 1) x n`` scratch.
    """
    U = UNIT
    q1 = order + 1
    step_matrix(factor, q1, R)
    n = D.shape[1]
    for a in range(q1):  # T = (R U)^T D: row a of it is sum_b (R U)_{b a} D_b
        for i in range(n):
            T[a, i] = 0.0
        for b in range(q1):
            ru = 0.0
            for m in range(q1):
                ru += R[b, m] * U[m, a]
            if ru != 0.0:
                for i in range(n):
                    T[a, i] += ru * D[b, i]
    for a in range(q1):
        for i in range(n):
            D[a, i] = T[a, i]


@compiled(borrows=True)
def predict(D, order, table, yp, b):
    """The predictor ``yp = sum_{j<=q} D_j`` and the corrector's ``b = yp - psi``."""
    for i in range(yp.size):  # row by row: the inner loops run along D's rows
        yp[i] = D[0, i]
        b[i] = 0.0
    for j in range(1, order + 1):
        g = table[0, j]
        for i in range(yp.size):
            yp[i] += D[j, i]
            b[i] += g * D[j, i]
    r = 1.0 / table[1, order]
    for i in range(yp.size):
        b[i] = yp[i] - b[i] * r


@compiled(borrows=True)
def update(D, order, dd):
    """The differences after an accepted step whose correction was ``dd``."""
    for i in range(dd.size):
        D[order + 2, i] = dd[i] - D[order + 1, i]
        D[order + 1, i] = dd[i]
    for j in range(order, -1, -1):
        for i in range(dd.size):
            D[j, i] += D[j + 1, i]


@compiled(borrows=True)
def scaled_norm(c, v, wt):
    """``|c v|`` in the weighted root-mean-square norm."""
    s = 0.0
    for i in range(v.size):
        q = c * v[i] / wt[i]
        s += q * q
    return np.sqrt(s / v.size)


@compiled(borrows=True)
def choose_order(D, order, table, wt, en, safety):
    """``(order, factor)`` after ``q + 1`` equal steps, ``D`` updated, ``en`` the step's error.

    The order of the three (``q - 1``, ``q``, ``q + 1``, within 1 .. :data:`MAX_ORDER`) whose
    error estimate allows the longest step, and that step's factor.
    """
    best_order = order
    best = en ** (-1.0 / (order + 1)) if en > 0.0 else np.inf
    if order > 1:
        em = scaled_norm(table[2, order - 1], D[order], wt)
        fm = em ** (-1.0 / order) if em > 0.0 else np.inf
        if fm > best:
            best, best_order = fm, order - 1
    if order < MAX_ORDER:
        ep = scaled_norm(table[2, order + 1], D[order + 2], wt)
        fp = ep ** (-1.0 / (order + 2)) if ep > 0.0 else np.inf
        if fp > best:
            best, best_order = fp, order + 1
    return best_order, min(MAX_FACTOR, safety * best)


SCHEME = Scheme(np.zeros((2, 2)), np.zeros(2), np.array([0.0, 1.0]), 1.0, 0.5, 3.0, TABLE)
"""The NDF as the compiled loop reads a scheme: one implicit "stage" a step (``c = (0,
1)``: ``K_0`` the slope at the step's start, ``K_1`` the one at its end), ``slow_newton``
the Newton iterations past which a step refreshes the Jacobian, and the coefficients in
``ndf``; the tableau's other fields are not read."""
