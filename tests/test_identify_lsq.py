"""The bounded Levenberg-Marquardt of susopt.jobs.identify.lsq: against SciPy's
least_squares on a bounded problem, and never "converged" without meaning (a fit
that never moved from a point that is not a minimum, residuals that overflow)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares

from susopt.jobs.identify.lsq import levenberg_marquardt

T = np.linspace(0.0, 3.0, 60)
Y = 2.0 * np.exp(-1.3 * T) + 0.5 + 0.01 * np.sin(17 * T)


def exponential(q):
    a, k, c = q
    e = np.exp(-k * T)
    return a * e + c - Y, np.column_stack([e, -a * T * e, np.ones_like(T)])


def test_bounded_fit_equals_scipy_least_squares():
    """A bound that is active at the optimum (c <= 0.4) and one that is not."""
    lower, upper = np.array([0.0, 0.0, -1.0]), np.array([10.0, 10.0, 0.4])
    ours = levenberg_marquardt(exponential, np.array([1.0, 0.5, 0.0]), lower, upper, ftol=1e-14, xtol=1e-14)
    ref = least_squares(lambda q: exponential(q)[0], [1.0, 0.5, 0.0], jac=lambda q: exponential(q)[1],
                        bounds=(lower, upper), method="trf", ftol=1e-15, xtol=1e-15, gtol=1e-15)
    assert ours.converged
    np.testing.assert_allclose(ours.phi, ref.x, rtol=1e-7, atol=1e-9)
    assert ours.phi[2] == 0.4 and ours.ssr == pytest.approx(2 * ref.cost, rel=1e-10)


def test_a_start_at_the_minimum_converges_without_moving():
    best = least_squares(lambda q: exponential(q)[0], [1.0, 0.5, 0.0], jac=lambda q: exponential(q)[1],
                         method="lm", ftol=1e-15, xtol=1e-15, gtol=1e-15).x
    result = levenberg_marquardt(exponential, best, np.full(3, -10.0), np.full(3, 10.0))
    assert result.converged and result.iterations == 0


def test_a_fit_that_never_moves_from_a_non_minimum_is_not_converged():
    """A Jacobian of the wrong sign: every step increases the cost, so the estimator
    stays at its start, which is not a minimum: not converged, whatever the stopping rule says."""
    def wrong(q):
        r, J = exponential(q)
        return r, -J

    result = levenberg_marquardt(wrong, np.array([1.0, 0.5, 0.0]), np.full(3, -10.0), np.full(3, 10.0))
    assert not result.converged and result.iterations == 0
    assert result.status.startswith("no step from the start point reduces the cost")


def test_trial_points_that_never_simulate_are_not_convergence():
    start = np.array([1.0, 0.5, 0.0])
    result = levenberg_marquardt(lambda q: exponential(q) if np.array_equal(q, start) else None, start,
                                 np.full(3, -10.0), np.full(3, 10.0))
    assert not result.converged and "do not simulate" in result.status


@pytest.mark.parametrize("scale", [1e155, 1e308])
def test_residuals_whose_squares_overflow_stop_at_the_start(scale):
    def huge(q):
        r, J = exponential(q)
        return r + scale, J

    with np.errstate(all="raise"):  # no floating-point warning on the way
        result = levenberg_marquardt(huge, np.array([1.0, 0.5, 0.0]), np.full(3, -10.0), np.full(3, 10.0))
    assert not result.converged and result.iterations == 0 and result.ssr == np.inf
    assert "overflow at the start point" in result.status
