"""The compiled engine's integrators: singly diagonally implicit Runge-Kutta schemes.

Every scheme is an ESDIRK (explicit first stage, singly diagonally implicit): with the
Butcher tableau ``(A, b, c)``, ``a_ii = gamma`` for the stages ``i >= 1`` and the last row of
``A`` equal to ``b`` (stiffly accurate), a step from ``t`` to ``t + h`` is

- ``K_0 = f(t, y)``;
- for ``i = 1 .. s-1``: ``Z_i = y + h sum_{j<i} a_ij K_j + gamma h f(t + c_i h, Z_i)``, solved
  by simplified Newton with the one matrix ``I - gamma h J`` for every stage
  (:func:`newton`), and ``K_i = (Z_i - y - h sum_{j<i} a_ij K_j) / (gamma h)`` from the
  stage's own equation (no evaluation);
- ``y1 = Z_{s-1}``.

The local error is ``h sum_j (b_j - d_j) K_j`` with the embedded weights ``d``, filtered
through the Newton matrix (Hairer and Wanner, 1996, IV.8), which keeps the estimate bounded
on stiff components; the step size follows it with the exponent ``1 / (p + 1)``, ``p`` the
embedded order. The schemes (:data:`SCHEMES`), all L-stable and stiffly accurate:

- ``trbdf2``: TR-BDF2 (Bank et al., 1985; Hosea and Shampine, 1996), 3 stages, order 2
  with an embedded order 3;
- ``esdirk3``: ESDIRK3(2)4L[2]SA (Kennedy and Carpenter, 2016, NASA/TM-2016-219173),
  4 stages, order 3 (embedded 2);
- ``esdirk4``: ESDIRK4(3)6L[2]SA, the implicit half of ARK4(3)6L[2]SA (Kennedy and
  Carpenter, 2003, Appl. Numer. Math. 44, 139-181), 6 stages, order 4 (embedded 3).

Newton starts the first stage from the cubic Hermite interpolant of the step before carried
on to the stage (:func:`hermite_on`; Euler's step after a restart, or where the step is more
than twice the one before), and every later one from the quadratic through ``y``, its slope
and the stage before. The predictors take their slopes from the stages' own equations,
``K_i = (Z_i - B_i) / (gamma h)``, not from evaluations: where a chamber is stiff (a dead
volume breathing through an open exhaust near ambient, a time constant of tens of
microseconds), an evaluated slope multiplies the state's error within tolerance by the
inverse time constant, and carried over a step of milliseconds it started Newton kilopascals
from the root, where it failed; the stage slope divides that error by ``gamma h`` instead.
Without tubes the step's end slope (the error estimate's last ``K``, the next step's
``K_0`` and the dense output's slope at the end) is the last stage's, from its own
equation, too: a step costs one evaluation less (two tubeless cycles: 10-19 % fewer with
TR-BDF2, 9-12 % with ``esdirk3``, 4-6 % with ``esdirk4``, the same errors). A Jacobian,
a difference against that slope, first evaluates it. With tubes it is evaluated: the waves
the tubes send at the step's end are read from that evaluation's outputs, and their slopes
are differenced along it (:func:`pneusim.engines.compiled.wave_slopes`); with the stage's
slope there instead, the reference task took 1,681 steps instead of 1,054 at rtol 1e-4 and
35,116 instead of 2,766 at 1e-6.

The stage loop and the error norm are written out in the loop of
:func:`pneusim.engines.compiled.integrate_span`, whose comments name each step: called as
functions, with their dozen arrays each, they made a run slower (numba passes every array
field by field and counts its references). The Jacobian is a forward difference over the
states that feed back (:func:`jacobian`); the quadratures enter no derivative, so the
matrix has a block form that is factored on its dynamic block only
(:func:`newton_matrix`), and Newton iterates the feedback states alone, the quadratures
set once from its last iteration (:func:`newton`). Between the
step's ends the solution is the cubic Hermite interpolant (:func:`hermite`), on which
switches are located and the output grid is sampled.

All compiled (:func:`pneusim.engines.cache.compiled`); ``k`` is the model's constants,
``d`` the discrete state, ``(ht, hw, hn)`` the tubes' delay history.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..model import assembly
from ..model.layout import (
    JACOBIAN_PAIR,
    JACOBIAN_PAIR_ROWS,
    N_DYN,
    NY,
    keep_resting_positions,
)
from ..model.tubes import hermite_basis
from . import rules
from .cache import compiled

NEWTON_TOL = 0.03
"""Newton has converged when its weighted correction falls below this."""
NEWTON_MAXIT = 7


class Scheme(NamedTuple):
    """An integrator as the compiled loop reads it.

    An ESDIRK's tableau, or the NDF's coefficients (:data:`pneusim.engines.ndf.SCHEME`).
    """

    A: np.ndarray
    """The stage coefficients ``a_ij`` (``s x s``, lower triangular, ``a_00 = 0``)."""
    e: np.ndarray
    """The error weights ``b - d``."""
    c: np.ndarray
    """The stage times, fractions of the step."""
    gamma: float
    """The diagonal ``a_ii`` of the implicit stages."""
    exponent: float
    """The step controller's exponent, ``1 / (p + 1)`` for an embedded order ``p``."""
    slow_newton: float
    """A step whose stages took more Newton iterations than this on average refreshes the
    Jacobian (chosen by measurement, per scheme)."""
    ndf: np.ndarray
    """The variable-order NDF's coefficients (:data:`pneusim.engines.ndf.TABLE`), when the
    scheme is that integrator rather than an ESDIRK (whose table is empty, ``3 x 0``)."""


def _scheme(rows: list[list[float]], d: list[float], c: list[float], p_embedded: int,
            slow_newton: float) -> Scheme:
    """A :class:`Scheme` from the rows of ``A`` (``b`` is the last) and the weights ``d``."""
    s = len(rows)
    A = np.zeros((s, s))
    for i, row in enumerate(rows):
        A[i, :len(row)] = row
    return Scheme(A, A[-1] - np.asarray(d, dtype=float), np.asarray(c, dtype=float),
                  float(A[-1, -1]), 1.0 / (p_embedded + 1), slow_newton, np.zeros((3, 0)))


_R2 = math.sqrt(2.0)
_G3 = 0.4358665215084589994160194511935568425293
SCHEMES: dict[str, Scheme] = {
    "trbdf2": _scheme(
        [[0.0], [1 - _R2 / 2, 1 - _R2 / 2], [_R2 / 4, _R2 / 4, 1 - _R2 / 2]],
        [(1 - _R2 / 4) / 3, (3 * _R2 / 4 + 1) / 3, (2 - _R2) / 6],
        [0.0, 2 - _R2, 1.0], 2, 2.0),
    "esdirk3": _scheme(
        [[0.0], [_G3, _G3],
         [0.2576482460664272457999960162840797092643,
          -0.09351476757488624521601546747763655179361, _G3],
         [0.1876410243467238251612921441668043913795,
          -0.5952974735769549480478230275858851737782,
          0.9717899277217721234705114322255239398694, _G3]],
        [0.1088966176158644541561307380704960821824,
         -0.9153258118707127534816380978168183454991,
         1.271273597302152167844715894135642876535,
         0.5351555969526961314807914656106793867813],
        [0.0, 2 * _G3, 0.6, 1.0], 2, 3.0),
    "esdirk4": _scheme(
        [[0.0], [1 / 4, 1 / 4], [8611 / 62500, -1743 / 31250, 1 / 4],
         [5012029 / 34652500, -654441 / 2922500, 174375 / 388108, 1 / 4],
         [15267082809 / 155376265600, -71443401 / 120774400, 730878875 / 902184768,
          2285395 / 8070912, 1 / 4],
         [82889 / 524892, 0.0, 15625 / 83664, 69875 / 102672, -2260 / 8211, 1 / 4]],
        [4586570599 / 29645900160, 0.0, 178811875 / 945068544, 814220225 / 1159782912,
         -3700637 / 11593932, 61727 / 225920],
        [0.0, 1 / 2, 83 / 250, 31 / 50, 17 / 20, 1.0], 3, 3.0),
}
"""The schemes by name (coefficients as published, see the module's text)."""


@compiled(borrows=True)
def wnorm(v: np.ndarray, w: np.ndarray) -> float:
    """Root-mean-square norm of ``v`` weighted by ``w``."""
    s = 0.0
    for i in range(v.size):
        q = v[i] / w[i]
        s += q * q
    return math.sqrt(s / v.size)


@compiled(borrows=True)
def slope(t, y, k, d, ht, hw, hn, f, out, pv):
    """The right-hand side ``f`` (and the outputs ``out``) at ``(t, y)``.

    The tubes' nodes start from ``pv`` and leave their pressures there
    (:func:`pneusim.model.assembly.evaluate_from`). Called through a compiled function that
    borrows its arrays, as every other caller of the model is: called from the integrator's
    loop itself, which counts references, numba would compile the whole model a second time.
    """
    assembly.evaluate_from(t, y, k, d, ht, hw, hn, f, out, pv[0], pv[1])
    assembly.node_pressures(out, pv)


@compiled(borrows=True)
def evaluation(t, y, k, d, ht, hw, hn, f, out, pv):
    """:func:`slope`, the tubes' nodes started from ``pv``, which is left as it is."""
    assembly.evaluate_from(t, y, k, d, ht, hw, hn, f, out, pv[0], pv[1])


@compiled(borrows=True)
def jacobian(t, y, f0, deduced, k, d, ht, hw, hn, scale, J, yp, dy, out, pv):
    """Forward-difference Jacobian of the right-hand side over the feedback states.

    The differences are taken against the slope ``f0`` at ``(t, y)``; where it is a stage's
    slope from its own equation (``deduced``), it is evaluated there first (:func:`slope`,
    into ``f0``). The tubes' nodes of every difference start from ``pv`` (left as it is).
    The two states of :data:`~pneusim.model.layout.JACOBIAN_PAIR` (the piston's and the
    spool's speed) are differenced by one evaluation, each column read off its own rows:
    the same numbers as two evaluations would give (:data:`JACOBIAN_EVALS` in all).
    Returns the evaluations made.
    """
    if deduced:
        slope(t, y, k, d, ht, hw, hn, f0, out, pv)
    host, guest = JACOBIAN_PAIR
    for j in range(NY):
        yp[j] = y[j]
    for j in range(N_DYN):
        if j == guest:  # with its host, below
            continue
        hj = rules.fd_step(y[j], scale[j])
        yp[j] = y[j] + hj
        hg = 0.0
        if j == host:
            hg = rules.fd_step(y[guest], scale[guest])
            yp[guest] = y[guest] + hg
        assembly.evaluate_from(t, yp, k, d, ht, hw, hn, dy, out, pv[0], pv[1])
        for i in range(NY):
            J[i, j] = (dy[i] - f0[i]) / hj
        yp[j] = y[j]
        if j == host:
            for i in range(NY):
                J[i, guest] = 0.0
            for i in JACOBIAN_PAIR_ROWS:
                J[i, guest] = (dy[i] - f0[i]) / hg
                J[i, host] = 0.0
            yp[guest] = y[guest]
    return JACOBIAN_EVALS + 1 if deduced else JACOBIAN_EVALS


JACOBIAN_EVALS = N_DYN - 1
"""Evaluations of the right-hand side a Jacobian takes (:func:`jacobian`)."""


@compiled(borrows=True)
def newton_matrix(J, gh, LU, piv, C):
    """LU factors of ``I - gh J`` (``gh = gamma h``), by its block form.

    The quadratures' columns are zero, so
    ``M = [[A, 0], [-gh J_qd, I]]``: ``M^-1 r = (A^-1 r_d, r_q + gh J_qd A^-1 r_d)``.
    Stores the LU factors of ``A`` with partial pivoting (``LU``, ``piv``) and
    ``C = (gh J_qd)^T`` (transposed: :func:`solve` adds it a column at a time).
    Returns False where ``A`` is singular.
    """
    for i in range(N_DYN):
        for j in range(N_DYN):
            LU[i, j] = -gh * J[i, j]
        LU[i, i] += 1.0
    ok = lu_factor(LU, piv)
    for j in range(N_DYN):
        for i in range(NY - N_DYN):
            C[j, i] = gh * J[N_DYN + i, j]
    return ok


@compiled(borrows=True)
def lu_factor(a, piv):
    """Doolittle LU factors of the square ``a`` in place, rows pivoted; False if singular.

    The matrix is small (the dynamic states), where a loop in machine code costs less than
    a call of LAPACK with its checks and copies. ``a`` keeps ``L`` below its diagonal (the
    unit diagonal implied), ``U`` above it, and on it the reciprocals of ``U``'s diagonal:
    the back substitution, a chain of steps each waiting for the last, then multiplies
    (:func:`solve_dynamic`): its share of a tubeless run fell from a fifth to a tenth
    (``scripts/profile_engine.py``), the run by 1-6 %.
    """
    n = a.shape[0]
    for c in range(n):
        p = c
        big = abs(a[c, c])
        for i in range(c + 1, n):
            if abs(a[i, c]) > big:
                big = abs(a[i, c])
                p = i
        piv[c] = p
        if big == 0.0 or not math.isfinite(big):
            return False
        if p != c:
            for j in range(n):
                tmp = a[c, j]
                a[c, j] = a[p, j]
                a[p, j] = tmp
        inv = 1.0 / a[c, c]
        for i in range(c + 1, n):
            a[i, c] *= inv
            m = a[i, c]
            if m != 0.0:
                for j in range(c + 1, n):
                    a[i, j] -= m * a[c, j]
        a[c, c] = inv
    return True


@compiled(borrows=True)
def solve(LU, piv, C, r, x):
    """``x = (I - gamma h J)^-1 r`` with the stored LU factors and block.

    The feedback states by :func:`solve_dynamic`, then the quadratures' block a column at
    a time (each ``x_i`` gathers its terms in the same order as a row at a time would, and
    a column is a loop the compiler vectorises).
    """
    for i in range(NY):
        x[i] = r[i]
    solve_dynamic(LU, piv, x)
    for j in range(N_DYN):
        xj = x[j]
        for i in range(NY - N_DYN):
            x[N_DYN + i] += C[j, i] * xj


@compiled(borrows=True)
def solve_dynamic(LU, piv, x):
    """``x[:N_DYN] = A^-1 x[:N_DYN]`` in place, ``A`` the Newton matrix's dynamic block.

    With its stored LU factors (:func:`newton_matrix`, :func:`lu_factor`): the row swaps
    first, then ``L`` (unit diagonal) forward a column at a time, then ``U`` backward by
    rows, multiplying by the stored reciprocals of its diagonal.
    """
    for i in range(N_DYN):
        p = piv[i]
        if p != i:
            tmp = x[i]
            x[i] = x[p]
            x[p] = tmp
    for j in range(N_DYN):
        xj = x[j]
        for i in range(j + 1, N_DYN):
            x[i] -= LU[i, j] * xj
    for i in range(N_DYN - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, N_DYN):
            s -= LU[i, j] * x[j]
        x[i] = s * LU[i, i]


@compiled(borrows=True)
def hermite(s, h, y0, f0, y1, f1, out):
    """Cubic Hermite interpolant at ``t0 + s h`` (bodies at rest stay exactly put)."""
    h00, h10, h01, h11 = hermite_basis(s)
    for i in range(y0.size):
        out[i] = h00 * y0[i] + h10 * h * f0[i] + h01 * y1[i] + h11 * h * f1[i]
    keep_resting_positions(out, y0, f0, f1)


@compiled(borrows=True)
def hermite_on(s, h, prev, y1, out):
    """The cubic Hermite interpolant of a step carried on to ``t0 + s h`` (``s > 1``).

    The step of length ``h`` ran from ``prev[0]`` (slope ``prev[1]``) to ``y1`` (slope
    ``prev[2]``); the first stage of the next step starts its Newton iteration there.
    """
    h00, h10, h01, h11 = hermite_basis(s)
    for i in range(y1.size):
        out[i] = (h00 * prev[0, i] + h10 * h * prev[1, i] + h01 * y1[i]
                  + h11 * h * prev[2, i])


@compiled(borrows=True)
def newton(ts, x, b, gh, k, d, ht, hw, hn, LU, piv, C, wt, fx, out, delta, pv):
    """Solve ``x = b + gh f(ts, x)`` by simplified Newton, in place; ``(converged, iters)``.

    The tubes' nodes of each evaluation start from ``pv``, which keeps the last one's.

    Only the states that feed back are iterated (the dynamic block of the Newton matrix,
    :func:`solve_dynamic`). The quadratures enter no derivative, so with the block form of
    the matrix their every iterate would be ``b_q + gh f_q(x) + gh J_qd delta`` (``x``
    the iterate the slope was evaluated at, ``delta`` its correction): they are set so
    once, from the last iteration, when the others have converged (:func:`quadratures`).
    Carried through every iteration, they took 12-17 % of the time of a tubeless run
    (16 variants, each integrator, rtol 1e-4 to 1e-8: the same evaluations within 2 % and
    the same errors).

    Converged when the weighted correction falls below ``NEWTON_TOL``, root-mean-square
    over all ``NY`` states, the quadratures' (which the iteration no longer makes) counted
    as zero; abandoned when it stops shrinking fast enough or is not finite.
    """
    nrm_prev = 0.0
    for it in range(NEWTON_MAXIT):
        slope(ts, x, k, d, ht, hw, hn, fx, out, pv)
        for i in range(N_DYN):
            delta[i] = -(x[i] - b[i] - gh * fx[i])
        solve_dynamic(LU, piv, delta)
        sq = 0.0
        for i in range(N_DYN):
            x[i] += delta[i]
            q = delta[i] / wt[i]
            sq += q * q
        nrm = math.sqrt(sq / NY)
        if not math.isfinite(nrm):
            return False, it + 1
        if nrm < NEWTON_TOL:
            quadratures(x, b, gh, fx, C, delta)
            return True, it + 1
        if it > 0 and nrm > 0.9 * nrm_prev:
            return False, it + 1
        nrm_prev = nrm
    return False, NEWTON_MAXIT


@compiled(borrows=True)
def quadratures(x, b, gh, fx, C, delta):
    """The quadratures of a converged stage: ``x_q = b_q + gh f_q + (gh J_qd)^T delta``.

    ``fx``: the slope at the last iterate the iteration evaluated, ``delta``: that
    iteration's correction of the feedback states, ``C = (gh J_qd)^T``
    (:func:`newton_matrix`): the iterate the full block iteration would have ended at.
    """
    for i in range(NY - N_DYN):
        s = b[N_DYN + i] + gh * fx[N_DYN + i]
        for j in range(N_DYN):
            s += C[j, i] * delta[j]
        x[N_DYN + i] = s
