"""The compiled engine's integrators: their tableaux, their order, and what they compute."""

import numpy as np
import pytest

import pneusim
from pneusim.engines.esdirk import SCHEMES
from pneusim.engines.options import SCHEMES as OPTION_SCHEMES

ORDERS = {"trbdf2": (2, 3), "esdirk3": (3, 2), "esdirk4": (4, 3)}
"""Each scheme's order and its embedded order."""


def order_residuals(b, A, c, order):
    """The Runge-Kutta order conditions up to ``order`` (at most 4), residuals."""
    conds = [(b.sum(), 1.0)]
    if order >= 2:
        conds.append((b @ c, 1 / 2))
    if order >= 3:
        conds += [(b @ c**2, 1 / 3), (b @ (A @ c), 1 / 6)]
    if order >= 4:
        conds += [(b @ c**3, 1 / 4), (b @ (c * (A @ c)), 1 / 8), (b @ (A @ c**2), 1 / 12),
                  (b @ (A @ (A @ c)), 1 / 24)]
    return np.array([got - want for got, want in conds])


def stability(z, A, b):
    """The stability function ``R(z) = 1 + z b^T (I - z A)^-1 1``."""
    s = len(b)
    return 1.0 + z * b @ np.linalg.solve(np.eye(s) - z * A, np.ones(s))


def test_every_scheme_is_offered_as_an_option():
    from pneusim.engines.compiled import SCHEMES as ENGINE_SCHEMES

    assert set(SCHEMES) == set(ORDERS)
    assert set(OPTION_SCHEMES) == set(ENGINE_SCHEMES) == set(SCHEMES) | {"bdf"}


@pytest.mark.parametrize("name", sorted(SCHEMES))
def test_a_tableau_has_its_orders_and_shape(name):
    A, e, c, gamma, exponent, _, ndf = SCHEMES[name]
    assert ndf.shape == (3, 0)  # an ESDIRK, not the NDF
    order, embedded = ORDERS[name]
    b = A[-1]
    d = b - e
    assert np.abs(A.sum(axis=1) - c).max() < 1e-15  # c_i = sum_j a_ij
    assert np.all(np.triu(A, 1) == 0.0) and A[0, 0] == 0.0  # explicit first stage
    assert np.all(np.diag(A)[1:] == gamma)  # one Newton matrix for every stage
    assert c[-1] == 1.0  # stiffly accurate: the last stage is the step's end
    assert np.abs(order_residuals(b, A, c, order)).max() < 1e-14
    assert np.abs(order_residuals(d, A, c, embedded)).max() < 1e-14
    # and not one order more: the error estimate measures what it should
    higher = order_residuals(b, A, c, order + 1) if order < 4 else None
    if higher is not None:
        assert np.abs(higher).max() > 1e-4
    assert exponent == pytest.approx(1.0 / (min(order, embedded) + 1))


@pytest.mark.parametrize("name", sorted(SCHEMES))
def test_each_scheme_is_stable_on_the_imaginary_axis_and_l_stable(name):
    A = SCHEMES[name].A
    b = A[-1]
    # A-stable: |R| <= 1 on the imaginary axis; L-stable: R -> 0 far out on the left
    for w in np.logspace(-3, 6, 200):
        assert abs(stability(1j * w, A, b)) <= 1.0 + 1e-12
    assert abs(stability(-1e8, A, b)) < 1e-6


@pytest.mark.parametrize("name", sorted(OPTION_SCHEMES))
def test_each_scheme_matches_the_reference_path(name):
    # a tubeless cycle, with stick-slip friction, stops and the condition of each stroke
    system = pneusim.System().with_overrides({"tube.L_t": 0.0})
    task = pneusim.reference_task(False)
    ref = pneusim.simulate(system, task, pneusim.SolverOptions(engine="scipy", rtol=1e-9,
                                                               max_step=1e-3))
    errors = {}
    for rtol in (1e-5, 1e-7):
        res = pneusim.simulate(system, task, pneusim.SolverOptions(rtol=rtol, scheme=name))
        errors[rtol] = max(abs(res.summary[k] / ref.summary[k] - 1)
                           for k in ("extension_time_s", "retraction_time_s", "supply_air_kg"))
        assert errors[rtol] < 100 * rtol, (rtol, errors[rtol])
    assert errors[1e-7] < errors[1e-5]  # a tighter tolerance is closer


def test_the_newton_matrix_is_factored_and_solved_as_numpy_solves_it():
    from numba import njit

    from pneusim.engines import esdirk
    from pneusim.model.layout import N_DYN, NY

    @njit
    def factor_and_solve(J, gh, LU, piv, C, r, x):
        # the engine's helpers are called from compiled code only
        ok = esdirk.newton_matrix(J, gh, LU, piv, C)
        if ok:
            esdirk.solve(LU, piv, C, r, x)
        return ok

    rng = np.random.default_rng(7)
    for _ in range(20):
        # rows of very different sizes, as a chamber's air and a piston's speed have
        J = rng.normal(size=(NY, NY)) * 10.0 ** rng.uniform(-3, 6, size=(NY, 1))
        J[:, N_DYN:] = 0.0  # the quadratures feed nothing back
        gh = 10.0 ** rng.uniform(-6, -2)
        LU, piv = np.empty((N_DYN, N_DYN)), np.zeros(N_DYN, dtype=np.int64)
        C = np.empty((N_DYN, NY - N_DYN))
        r, x = rng.normal(size=NY), np.empty(NY)
        assert factor_and_solve(J, gh, LU, piv, C, r, x)
        M = np.eye(NY) - gh * J
        assert np.allclose(x, np.linalg.solve(M, r), rtol=1e-9, atol=1e-12 * np.abs(x).max())
    # a singular dynamic block is reported, not divided by
    J = np.zeros((NY, NY))
    J[0, 0] = 1.0
    LU, piv = np.empty((N_DYN, N_DYN)), np.zeros(N_DYN, dtype=np.int64)
    assert not factor_and_solve(J, 1.0, LU, piv, np.empty((N_DYN, NY - N_DYN)), np.zeros(NY),
                                np.empty(NY))


def test_the_quadratures_are_set_where_the_full_block_iteration_would_end():
    # One Newton iteration on all states, x + M^-1 r, gives the quadratures
    # b_q + gh f_q(x) + (gh J_qd) delta_d whatever their present iterate: so Newton iterates
    # the feedback states alone and sets the quadratures from its last iteration.
    from numba import njit

    from pneusim.engines import esdirk
    from pneusim.model.layout import N_DYN, NY

    @njit
    def both(J, gh, LU, piv, C, r, delta, x, b, fx):
        esdirk.newton_matrix(J, gh, LU, piv, C)
        esdirk.solve(LU, piv, C, r, delta)
        esdirk.quadratures(x, b, gh, fx, C, delta)

    rng = np.random.default_rng(11)
    for _ in range(10):
        J = rng.normal(size=(NY, NY)) * 10.0 ** rng.uniform(-3, 6, size=(NY, 1))
        J[:, N_DYN:] = 0.0
        gh = 10.0 ** rng.uniform(-6, -2)
        x, b, fx = rng.normal(size=NY), rng.normal(size=NY), rng.normal(size=NY)
        r = -(x - b - gh * fx)  # the residual at x, whose slope is fx
        full = x + np.linalg.solve(np.eye(NY) - gh * J, r)
        LU, piv = np.empty((N_DYN, N_DYN)), np.zeros(N_DYN, dtype=np.int64)
        C, delta, got = np.empty((N_DYN, NY - N_DYN)), np.empty(NY), x.copy()
        both(J, gh, LU, piv, C, r, delta, got, b, fx)
        assert np.allclose(got[N_DYN:], full[N_DYN:], rtol=1e-10,
                           atol=1e-12 * np.abs(full).max())
        np.testing.assert_array_equal(got[:N_DYN], x[:N_DYN])  # the others left as they are


def test_the_jacobian_differences_the_spools_speed_with_the_pistons_and_loses_nothing():
    # One evaluation perturbs both speeds: the spool's enters only the spool's two rows,
    # which depend on no other state but the spool's position, so every entry is the one
    # a column of its own gives, to the bit. Checked where both bodies move (the model's
    # Python, the engine's own differencing code).
    from pneusim.engines import esdirk, rules
    from pneusim.engines.setup import set_up
    from pneusim.model import assembly
    from pneusim.model.layout import I_V, I_VS, N_DYN, NO, NY

    system = pneusim.System().with_overrides({"tube.L_t": 0.0})
    task = pneusim.reference_task(False)
    res = pneusim.simulate(system, task, pneusim.SolverOptions(rtol=1e-6))
    rows = res.rows
    moving = np.flatnonzero((np.abs(rows.y[:, I_VS]) > 1e-3) & (np.abs(rows.y[:, I_V]) > 1e-3))
    assert moving.size > 0
    setup = set_up(system, task, pneusim.SolverOptions(rtol=1e-6))
    k, scale = setup.k, setup.fd_scale
    ht, hw = np.zeros(1), np.zeros((1, 5))
    for r in moving[:: max(1, moving.size // 5)]:
        t, y, d = float(rows.t[r]), rows.y[r].copy(), rows.d[r].copy()
        f0, out = np.empty(NY), np.empty(NO)
        assembly.evaluate_from(t, y, k, d, ht, hw, 1, f0, out, np.nan, np.nan)
        J = np.full((NY, NY), np.nan)
        made = esdirk.jacobian.py_func(t, y, f0, False, k, d, ht, hw, 1, scale, J,
                                       np.empty(NY), np.empty(NY), np.empty(NO),
                                       np.full(2, np.nan))
        assert made == esdirk.JACOBIAN_EVALS == N_DYN - 1
        for j in range(N_DYN):  # a column of its own, as the difference used to be made
            yp, dy = y.copy(), np.empty(NY)
            hj = rules.fd_step(y[j], scale[j])
            yp[j] += hj
            assembly.evaluate_from(t, yp, k, d, ht, hw, 1, dy, out, np.nan, np.nan)
            np.testing.assert_array_equal(J[:, j], (dy - f0) / hj)
        assert np.any(J[:, I_VS] != 0.0)


def test_the_first_stage_is_predicted_by_the_step_before_carried_on():
    # the cubic Hermite interpolant of a step is exact for a cubic, on the step and past it
    from numba import njit

    from pneusim.engines import esdirk

    @njit
    def carried_on(s, h, prev, y1, out):
        esdirk.hermite_on(s, h, prev, y1, out)

    def cubic(t):
        return 1.0 - 2.0 * t + 0.5 * t**2 + 3.0 * t**3, -2.0 + t + 9.0 * t**2

    h = 0.2
    (y0, f0), (y1, f1) = cubic(1.0), cubic(1.0 + h)
    prev = np.array([[y0], [f0], [f1]])
    for s in (0.5, 1.0, 1.7, 3.0):
        out = np.empty(1)
        carried_on(s, h, prev, np.array([y1]), out)
        assert out[0] == pytest.approx(cubic(1.0 + s * h)[0], rel=1e-13)


@pytest.mark.parametrize("name", sorted(OPTION_SCHEMES))
def test_newton_does_not_fail_while_an_exhausted_chamber_breathes_near_ambient(name):
    # After a retraction the cap chamber's dead volume breathes out through the open exhaust
    # a pascal above ambient: a time constant of about 50 us against steps of milliseconds.
    # A predictor that carried the evaluated slope over a step started Newton kilopascals
    # from the root there (two cycles at rtol 1e-4: 341 failures); the stages' own slopes
    # do not. So half a second more of that dwell adds hardly a failure (one in esdirk3,
    # against 168 in TR-BDF2 before), and only a few steps.
    from pneusim.engines import integrate
    from pneusim.scenario import Initial, Scenario, Step

    system = pneusim.System().with_overrides({"tube.L_t": 0.0})
    retract = pneusim.reference_task(False).steps[2]
    runs = []
    for dwell in (0.5, 1.0):
        task = Scenario("retract-dwell", [retract, Step("dwell", "dwell", duration=dwell)],
                        Initial(x="extended", P1="supply", P2="ambient"))
        runs.append(integrate(system, task, pneusim.SolverOptions(rtol=1e-4, scheme=name),
                              record=False))
    short, long = runs
    assert long.n_newton_failures - short.n_newton_failures <= 2
    assert long.n_steps - short.n_steps < 80, (short.n_steps, long.n_steps)


def test_the_recorded_pressure_of_a_breathing_chamber_is_as_close_as_asked():
    # Two tubeless cycles at rtol 1e-4: in the second retracted dwell the cap chamber
    # breathes a pascal above ambient. Newton failing over and over there (the predictor of
    # evaluated slopes) left the recorded P1 157 Pa off a tight run, sixteen times rtol of
    # the pressure; it is within a pascal now.
    system = pneusim.System().with_overrides({"tube.L_t": 0.0})
    task = pneusim.reference_task(False)
    two = pneusim.Scenario("two-cycles", task.steps, task.initial, cycles=2)
    loose = pneusim.simulate(system, two, pneusim.SolverOptions(rtol=1e-4)).timeseries
    tight = pneusim.simulate(system, two, pneusim.SolverOptions(rtol=1e-10)).timeseries
    t = loose.t.to_numpy()
    dwell = (t > 2.0) & (t < 2.4)  # smooth there: the tight run's rows interpolate it
    off = np.abs(loose.P1.to_numpy()[dwell]
                 - np.interp(t[dwell], tight.t.to_numpy(), tight.P1.to_numpy()))
    assert dwell.sum() > 300 and off.max() < 1e-4 * system.ambient.Pa, off.max()
