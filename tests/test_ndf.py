"""The variable-order NDF: its coefficients, its differences, and what it computes."""

import numpy as np
import pytest

import pneusim
from pneusim.engines import ndf


def python(f):
    """The Python of a compiled function (itself where numba is off)."""
    return getattr(f, "py_func", f)


def differences(values: np.ndarray, rows: int) -> np.ndarray:
    """Backward differences ``nabla^j`` of the last of ``values`` (oldest first), j < rows."""
    D = np.zeros((rows, values.shape[1]))
    v = values.copy()
    for j in range(rows):
        D[j] = v[-1]
        v = v[1:] - v[:-1]
    return D


def polynomial(q: int, seed: int) -> np.polynomial.Polynomial:
    """A polynomial of degree ``q`` (random coefficients)."""
    return np.polynomial.Polynomial(np.random.default_rng(seed).normal(size=q + 1))


def test_the_coefficients_are_the_ndfs():
    # by hand: gamma_q = 1 + 1/2 + ... + 1/q; alpha_q = (1 - kappa_q) gamma_q; E_q = kappa_q
    # gamma_q + 1/(q + 1), with kappa = -0.185, -1/9, -0.0823, -0.0415, 0 (Shampine and
    # Reichelt, 1997, Table 1)
    gamma, alpha, error = ndf.TABLE
    np.testing.assert_allclose(gamma[1:6], [1, 3 / 2, 11 / 6, 25 / 12, 137 / 60], rtol=1e-15)
    np.testing.assert_allclose(alpha[1:6], [1.185, 5 / 3, 11 / 6 * 1.0823, 25 / 12 * 1.0415,
                                            137 / 60], rtol=1e-15)
    np.testing.assert_allclose(error[1:6], [0.5 - 0.185, 1 / 3 - 1 / 6,
                                            0.25 - 0.0823 * 11 / 6, 0.2 - 0.0415 * 25 / 12,
                                            1 / 6], rtol=1e-14)
    # and they are scipy's BDF's (its default NDF form), orders 0..5
    from scipy.integrate import BDF

    s = BDF(lambda t, y: -y, 0.0, np.ones(1), 1.0)
    np.testing.assert_allclose(gamma[:6], s.gamma, rtol=1e-15)
    np.testing.assert_allclose(alpha[:6], s.alpha, rtol=1e-15)
    np.testing.assert_allclose(error[:6], s.error_const, rtol=1e-15)


@pytest.mark.parametrize("q", [1, 2, 3, 4, 5])
def test_a_polynomial_of_the_order_is_predicted_and_corrected_exactly(q):
    # For p of degree q the predictor sum_{j<=q} D_j is p(t_n + h), and the corrector's
    # equation y = b + c f holds for y = p(t_n + h), f = p'(t_n + h), c = h / alpha_q:
    # the NDF's term in kappa vanishes (nabla^{q+1} p = 0) and BDF_q is exact there.
    p = polynomial(q, q)
    h, tn = 0.3, 1.1
    t = tn - h * np.arange(q + 2)[::-1]
    D = np.zeros((ndf.ROWS, 2))
    D[: q + 2] = differences(np.column_stack((p(t), 2 * p(t))), q + 2)
    yp, b = np.empty(2), np.empty(2)
    python(ndf.predict)(D, q, ndf.TABLE, yp, b)
    want = p(tn + h) * np.array([1.0, 2.0])
    np.testing.assert_allclose(yp, want, rtol=1e-11)
    c = h / ndf.TABLE[1, q]
    np.testing.assert_allclose(b + c * p.deriv()(tn + h) * np.array([1.0, 2.0]), want,
                               rtol=1e-11)


@pytest.mark.parametrize("q", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("factor", [0.2, 0.5, 1.0, 1.7, 10.0])
def test_rescaled_differences_are_those_of_the_new_step(q, factor, monkeypatch):
    # for a polynomial of degree q, the differences D_0..D_q kept for a step h, rescaled,
    # are the differences on the grid of step factor h
    p = polynomial(q, 10 + q)
    h, tn = 0.25, 2.0
    D = np.zeros((ndf.ROWS, 1))
    D[: q + 1] = differences(p(tn - h * np.arange(q + 1)[::-1])[:, None], q + 1)
    R, T = np.empty((6, 6)), np.empty((6, 1))
    monkeypatch.setattr(ndf, "step_matrix", python(ndf.step_matrix))  # called from Python
    python(ndf.rescale)(D, q, factor, R, T)
    want = differences(p(tn - factor * h * np.arange(q + 1)[::-1])[:, None], q + 1)
    np.testing.assert_allclose(D[: q + 1], want, rtol=1e-11, atol=1e-12 * np.abs(want).max())


def test_the_rescalings_unit_is_the_rescaling_by_one():
    # U_ij = prod_{m<=i} (m - 1 - j) / m by hand for the first rows, and R(1) = U, so a
    # rescaling by 1 (R U = U U) leaves the differences as they are: U U = I
    U = ndf.UNIT
    np.testing.assert_array_equal(U[0], np.ones(6))
    np.testing.assert_array_equal(U[1], [0, -1, -2, -3, -4, -5])
    np.testing.assert_array_equal(U[2], [0, 0, 1, 3, 6, 10])
    np.testing.assert_allclose(U @ U, np.eye(6), atol=1e-12)


@pytest.mark.parametrize("q", [1, 3, 5])
def test_the_update_makes_the_differences_of_the_new_point(q):
    # any sequence: after the step to y_{n+1}, D_0..D_{q+1} are the backward differences
    # at n + 1, and D_{q+2} the change of D_{q+1}
    rng = np.random.default_rng(q)
    values = rng.normal(size=(q + 4, 3))
    old = differences(values[:-1], q + 3)
    D = np.zeros((ndf.ROWS, 3))
    D[: q + 2] = old[: q + 2]
    d = values[-1] - old[: q + 1].sum(axis=0)  # the step's correction to its predictor
    python(ndf.update)(D, q, d)
    new = differences(values, q + 2)
    np.testing.assert_allclose(D[: q + 2], new, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(D[q + 2], new[q + 1] - old[q + 1], rtol=1e-12, atol=1e-12)


def test_the_order_whose_step_is_longest_is_chosen(monkeypatch):
    # order 2, unit weights: error estimates E_1 |D_2|, the step's own en, E_3 |D_4|; the
    # factor of each is its estimate to the power -1/(order + 1) (1/2, 1/3, 1/4)
    monkeypatch.setattr(ndf, "scaled_norm", python(ndf.scaled_norm))  # called from Python
    gamma, alpha, E = ndf.TABLE
    wt = np.ones(4)
    D = np.zeros((ndf.ROWS, 4))
    D[2] = 1e-4 / E[1]  # order 1: estimate 1e-4, factor 100
    D[4] = 1e-12 / E[3]  # order 3: estimate 1e-12, factor 1000
    order, factor = python(ndf.choose_order)(D, 2, ndf.TABLE, wt, 1e-6, 0.9)
    assert order == 3 and factor == ndf.MAX_FACTOR  # 0.9 * 1000, at most 10
    D[2] = 0.04 / E[1]  # order 1: factor 5; the others' estimates 1 (factor 1)
    D[4] = 1.0 / E[3]
    order, factor = python(ndf.choose_order)(D, 2, ndf.TABLE, wt, 1.0, 0.9)
    assert order == 1 and factor == pytest.approx(0.9 * 5.0)
    order, factor = python(ndf.choose_order)(D, 2, ndf.TABLE, wt, 1e-9, 0.5)
    assert order == 2 and factor == pytest.approx(min(10.0, 0.5 * 1e-9 ** (-1 / 3)))
    # at the lowest and highest order only one neighbour is considered: a zero estimate
    # (an infinite factor) beyond them is not read
    D[:] = 0.0
    D[3] = 1.0 / E[2]  # order 2 from order 1: factor 1; order 0's estimate would be D[1] = 0
    order, factor = python(ndf.choose_order)(D, 1, ndf.TABLE, wt, 1e-6, 0.9)
    assert order == 1 and factor == ndf.MAX_FACTOR
    D[:] = 0.0
    D[5] = 1.0 / E[4]  # order 4 from order 5: factor 1; order 6's would be D[7] = 0
    order, factor = python(ndf.choose_order)(D, ndf.MAX_ORDER, ndf.TABLE, wt, 1e-6, 0.9)
    assert order == ndf.MAX_ORDER and factor == pytest.approx(0.9 * 1e-6 ** (-1 / 6))


def test_the_ndf_is_cheaper_than_the_esdirks_at_a_tight_tolerance():
    # a tubeless cycle at rtol 1e-8: its variable order takes fewer evaluations than every
    # ESDIRK for an error as small (on two cycles, benchmarks/peers.py: 5,910 against
    # esdirk4's 13,024, at 1.4e-5 against 2.2e-5 % of the stroke times and supply air)
    from pneusim.engines import integrate

    system = pneusim.System().with_overrides({"tube.L_t": 0.0})
    task = pneusim.reference_task(False)
    ref = pneusim.simulate(system, task, pneusim.SolverOptions(rtol=1e-11, scheme="esdirk4"))
    runs = {s: integrate(system, task, pneusim.SolverOptions(rtol=1e-8, scheme=s),
                         record=False) for s in ("bdf", "esdirk3", "esdirk4")}
    keys = ("extension_time_s", "retraction_time_s", "supply_air_kg")
    for name, run in runs.items():
        s = pneusim.analysis.summarise(system, task, run.steps, run.y0, run.y)
        err = max(abs(s[k] / ref.summary[k] - 1) for k in keys)
        assert err < 1e-6, (name, err)
    assert runs["bdf"].n_fev < 0.7 * min(runs["esdirk3"].n_fev, runs["esdirk4"].n_fev)


def test_with_the_reference_tubes_it_matches_the_reference_path(reference_run):
    # the waves' history and the tubes' rules hold for its steps as for the ESDIRKs'
    # (measured: within 8e-6 of scipy's Radau, P1 within 401 Pa on the output grid)
    ref = reference_run("scipy")
    run = pneusim.simulate(options=pneusim.SolverOptions(rtol=1e-6, scheme="bdf"))
    for key in ("extension_time_s", "retraction_time_s", "supply_air_kg"):
        assert run.summary[key] == pytest.approx(ref.summary[key], rel=1e-4), key
    both = ref.timeseries.merge(run.timeseries, on="t", suffixes=("_r", "_c"))
    assert len(both) > 1000
    assert np.abs(both.P1_r - both.P1_c).max() < 1e3  # Pa, of 7 bar
