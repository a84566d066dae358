"""Metric functions on signals with known answers (docs/metrics.md).

The reference signals are the closed-form second-order responses, written
here independently of ``susopt.analysis.analytic``: with omega_d = omega_n sqrt(1 - zeta²),
the free response from x0 at rest is

    x(t) = x0 e^{-zeta omega_n t} (cos omega_d t + zeta/sqrt(1 - zeta²) sin omega_d t),
    x'(t) = -x0 omega_n/sqrt(1 - zeta²) e^{-zeta omega_n t} sin omega_d t,

and the unit step response is 1 - x(t)/x0. The local maxima of |x| are at
t_n = n pi/omega_d with value x0 e^{-zeta omega_n t_n}; so the exact settling
instant (last time |x| = band x0) lies in [t_n, t_(n+1)] for the last n whose
maximum exceeds the band, where |x| has a single crossing: found with brentq.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.optimize import brentq

from susopt.excitation import roads
from susopt.metrics import forms, registry as metrics
from susopt.models import build
from susopt.sim.simulation import Simulation

ZETA, OMEGA = 0.3651483716701107, 3.651483716701107  # the example oscillator: m 1.5, c 4, k 20
DT = 1e-3


def free(t, x0=1.0, zeta=ZETA, omega=OMEGA):
    wd = omega * math.sqrt(1 - zeta ** 2)
    return x0 * np.exp(-zeta * omega * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta ** 2) * np.sin(wd * t))


def free_rate(t, x0=1.0, zeta=ZETA, omega=OMEGA):
    s = math.sqrt(1 - zeta ** 2)
    return -x0 * omega / s * np.exp(-zeta * omega * t) * np.sin(omega * s * t)


def exact_settling(band=0.02, zeta=ZETA, omega=OMEGA):
    """Last instant with |x(t)| = band · x0 (x0 = 1), by brentq on the closed form."""
    wd = omega * math.sqrt(1 - zeta ** 2)
    decay = zeta * omega * math.pi / wd  # log decrement between successive maxima of |x|
    n = math.ceil(math.log(1 / band) / decay) - 1  # last maximum above the band
    assert math.exp(-n * decay) > band >= math.exp(-(n + 1) * decay)
    return brentq(lambda t: free(t) ** 2 - band ** 2, n * math.pi / wd, (n + 1) * math.pi / wd, xtol=1e-15)


def interpolation_tolerance(t_star, dt, x0=1.0):
    """Bound on the error of the linearly interpolated crossing: dt²/8 max|x''|
    over the interval, divided by the slope |x'(t*)|, with a factor 2 margin."""
    s = np.linspace(t_star - dt, t_star + dt, 201)
    acc = -(2 * ZETA * OMEGA * free_rate(s, x0) + OMEGA ** 2 * free(s, x0))
    return 2 * dt ** 2 / 8 * np.max(np.abs(acc)) / abs(free_rate(t_star, x0))


# -- peak and rms ---------------------------------------------------------------
def test_peak_of_known_signals():
    t = np.linspace(0, 1, 1001)
    assert metrics.peak(0.3 * np.sin(2 * np.pi * t)) == pytest.approx(0.3, abs=1e-15)  # t = 0.25 on the grid
    y = np.zeros(50)
    y[17] = -2.5
    y[3] = 1.0
    assert metrics.peak(y) == 2.5  # abs: a negative excursion counts
    assert metrics.peak(free(t)) == 1.0  # the free response peaks at t = 0


def test_rms_of_known_signals():
    t = np.arange(1000) / 1000  # whole periods, endpoint excluded
    assert metrics.rms(0.3 * np.sin(2 * np.pi * 5 * t)) == pytest.approx(0.3 / math.sqrt(2), rel=1e-13)
    assert metrics.rms(np.full(7, -2.0)) == 2.0
    assert metrics.rms(np.array([3.0, -4.0])) == pytest.approx(math.sqrt(12.5), rel=1e-15)


def test_peak_and_rms_along_last_axis():
    y = np.random.default_rng(0).normal(size=(3, 4, 50))
    np.testing.assert_array_equal(metrics.peak(y), [[metrics.peak(r) for r in m] for m in y])
    np.testing.assert_allclose(metrics.rms(y), [[metrics.rms(r) for r in m] for m in y], rtol=1e-15)


# -- settling time --------------------------------------------------------------
def test_exact_settling_reference_is_a_band_crossing():
    t_star = exact_settling()
    assert abs(free(t_star)) == pytest.approx(0.02, abs=1e-14)
    s = np.linspace(t_star + 1e-9, t_star + 20, 200001)
    assert np.all(np.abs(free(s)) <= 0.02)  # stays inside afterwards
    assert 0 < t_star < math.log(1 / (0.02 * math.sqrt(1 - ZETA ** 2))) / (ZETA * OMEGA)  # envelope bound


@pytest.mark.parametrize("dt", [1e-3, 4e-3, 1.6e-2])
@pytest.mark.parametrize("x0", [0.1, -0.1])
def test_settling_time_of_free_response(dt, x0):
    t = dt * np.arange(int(15 / dt) + 1)
    t_star = exact_settling()
    got = metrics.settling_time(t, free(t, x0), final=0.0, amplitude=abs(x0), onset=0.0, band=0.02)
    tol = interpolation_tolerance(t_star, dt)
    assert abs(got - t_star) <= tol
    assert tol < 0.05 * dt  # linear interpolation, not the sample resolution dt


def test_settling_time_interpolation_is_second_order():
    t_star = exact_settling()
    errors = []
    for dt in (8e-3, 4e-3, 2e-3):
        t = dt * np.arange(int(15 / dt) + 1)
        errors.append(abs(metrics.settling_time(t, free(t), 0.0, 1.0) - t_star))
    assert max(errors) < 1e-5
    # ratios of an O(dt²) error that depends on where the grid falls: bounded by 4 on average
    assert errors[2] < errors[0] / 4


@pytest.mark.parametrize("band", [0.05, 0.02, 0.01])
def test_settling_time_of_step_response(band):
    t = DT * np.arange(20001)
    y = 1.0 - free(t)
    got = metrics.settling_time(t, y, final=1.0, amplitude=1.0, band=band)
    t_star = exact_settling(band)
    assert abs(got - t_star) <= interpolation_tolerance(t_star, DT)


def test_settling_time_measured_from_onset():
    t0 = 0.5
    t = DT * np.arange(20001)
    y = np.where(t >= t0, free(np.maximum(t - t0, 0.0), 0.1), 0.0)
    got = metrics.settling_time(t, y, final=0.0, amplitude=0.1, onset=t0)
    t_star = exact_settling()
    assert abs(got - t_star) <= interpolation_tolerance(t_star, DT)


def test_settling_time_onset_after_last_exit_is_zero():
    t = DT * np.arange(2001)
    y = np.where(t < 0.3, 1.0, 0.0)  # outside the band only before the onset
    assert metrics.settling_time(t, y, 0.0, 1.0, onset=0.5) == 0.0


def test_settling_time_never_leaves_band_is_zero():
    t = DT * np.arange(1001)
    assert metrics.settling_time(t, 0.01 * np.sin(7 * t), 0.0, 1.0) == 0.0
    assert metrics.settling_time(t, np.zeros_like(t), 0.0, 0.0) == 0.0  # zero amplitude, zero signal


def test_settling_time_still_outside_at_end_is_nan():
    t = DT * np.arange(1001)  # 1 s: the oscillator's free response has not settled
    assert np.isnan(metrics.settling_time(t, free(t), 0.0, 1.0))
    y = np.zeros_like(t)
    y[-1] = 1.0  # only the last sample outside
    assert np.isnan(metrics.settling_time(t, y, 0.0, 1.0))


def test_settling_time_of_a_diverged_run_is_nan():
    """NaN samples (a run that blew up) count as outside the band, never as settled."""
    t = DT * np.arange(1001)
    y = np.zeros_like(t)
    y[600:] = np.nan
    assert np.isnan(metrics.settling_time(t, y, 0.0, 1.0))
    y[600:] = np.inf
    assert np.isnan(metrics.settling_time(t, y, 0.0, 1.0))


def test_settling_time_crossing_between_two_samples():
    """A straight line leaving the band: the exact instant by interpolation."""
    t = np.array([0.0, 1.0, 2.0, 3.0])
    y = np.array([1.0, 0.5, 0.0, 0.0])  # crosses 0.2 at t = 1.6
    assert metrics.settling_time(t, y, 0.0, 1.0, band=0.2) == pytest.approx(1.6, abs=1e-15)
    assert metrics.settling_time(t, -y, 0.0, 1.0, band=0.2) == pytest.approx(1.6, abs=1e-15)
    assert metrics.settling_time(t, 3.0 + y, 3.0, 1.0, band=0.2, onset=0.5) == pytest.approx(1.1, abs=1e-15)


def test_settling_time_batch_equals_rows():
    t = DT * np.arange(15001)
    rows = np.vstack([
        free(t, 0.1),                    # free response from 0.1
        1.0 - free(t),                   # unit step
        -2.0 * (1.0 - free(t)),          # negative step of 2
        np.zeros_like(t),                # never leaves the band
        free(t / 100, 0.1),              # slow: still outside at the end
    ])
    final = np.array([0.0, 1.0, -2.0, 0.0, 0.0])
    amplitude = np.array([0.1, 1.0, 2.0, 0.1, 0.1])
    batch = metrics.settling_time(t, rows, final, amplitude)
    single = [metrics.settling_time(t, r, f, a) for r, f, a in zip(rows, final, amplitude)]
    np.testing.assert_array_equal(batch, single)
    t_star = exact_settling()
    np.testing.assert_allclose(batch[:3], t_star, atol=interpolation_tolerance(t_star, DT))
    assert batch[3] == 0.0 and np.isnan(batch[4])
    cube = metrics.settling_time(t, np.stack([rows, rows[::-1]]), np.stack([final, final[::-1]]),
                                 np.stack([amplitude, amplitude[::-1]]))
    np.testing.assert_array_equal(cube[0], batch)
    np.testing.assert_array_equal(cube[1], batch[::-1])


# -- overshoot --------------------------------------------------------------------
@pytest.mark.parametrize("zeta", [0.1, ZETA, 0.7])
@pytest.mark.parametrize("height", [1.0, -0.05])
def test_overshoot_of_second_order_step(zeta, height):
    t = DT * np.arange(20001)
    y = height * (1.0 - free(t, zeta=zeta))
    exact = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2))
    # the sampled maximum misses the true one by at most dt²/8 |y''(t_p)| = dt²/8 omega² OS
    tol = 100 * DT ** 2 / 8 * OMEGA ** 2 * exact / 100 * 1.01 + 1e-12
    got = metrics.overshoot(y, height)
    assert exact - tol <= got <= exact + 1e-12


def test_overshoot_zero_without_overshoot_and_batch():
    t = DT * np.arange(5001)
    overdamped = 1.0 - (1 + 2 * t) * np.exp(-2 * t)  # critically damped step: no overshoot
    assert metrics.overshoot(overdamped, 1.0) == 0.0
    rows = np.vstack([1.0 - free(t), -3.0 * (1.0 - free(t, zeta=0.2)), overdamped])
    final = np.array([1.0, -3.0, 1.0])
    np.testing.assert_array_equal(metrics.overshoot(rows, final),
                                  [metrics.overshoot(r, f) for r, f in zip(rows, final)])


# -- summary on simulated trajectories ----------------------------------------------
def test_summary_of_the_oscillator_free_response():
    """RK4 trajectory of the oscillator (error ~1e-12 m): peak x0, settling time = exact."""
    sim = Simulation(build("sdof", displacement=0.1), None, t_end=15.0, dt=DT, compile=False)
    out = sim.run().metrics()
    assert out["peak_displacement"] == 0.1
    t_star = exact_settling()
    assert abs(out["settling_time"] - t_star) <= interpolation_tolerance(t_star, DT)
    assert "overshoot" not in out
    assert {"peak_displacement", "settling_time", "peak_acceleration", "rms_acceleration"} <= set(out)
    assert not {"max_suspension_travel", "max_tire_load_ratio"} & set(out)  # an SDOF has neither
    assert out["peak_acceleration"] == pytest.approx(OMEGA ** 2 * 0.1, rel=1e-12)  # k x0 / m at t = 0


def test_summary_of_a_step_forcing():
    """2 N step at 0.5 s on the oscillator: final 0.1 m, overshoot and settling from the closed form."""
    step = roads.make("step", height=2.0, start=0.5)
    sim = Simulation(build("sdof"), step, t_end=15.0, dt=DT, compile=False)
    traj = sim.run()
    ctx = traj.context
    np.testing.assert_allclose(ctx.final, [0.1], rtol=1e-14)
    np.testing.assert_allclose(ctx.amplitude, [0.1], rtol=1e-14)
    assert ctx.onset == 0.5
    out = traj.metrics()
    exact_os = 100 * math.exp(-ZETA * math.pi / math.sqrt(1 - ZETA ** 2))
    assert out["overshoot"] == pytest.approx(exact_os, abs=100 * DT ** 2 * OMEGA ** 2)
    t_star = exact_settling()
    assert abs(out["settling_time"] - t_star) <= interpolation_tolerance(t_star, DT)
    assert out["peak_displacement"] == pytest.approx(0.1 * (1 + exact_os / 100), rel=1e-5)


def test_summary_warns_and_gives_nan_when_not_settled():
    sim = Simulation(build("sdof", displacement=0.1), None, t_end=1.0, dt=DT, compile=False)
    traj = sim.run()
    with pytest.warns(UserWarning, match="still outside the band"):
        out = traj.metrics()
    assert math.isnan(out["settling_time"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert Simulation(build("sdof", displacement=0.1), None, 15.0, DT, compile=False).run().metrics()


def test_summary_multi_axis_gives_the_worst_axis():
    model = build("sdof", axes=("x", "y"), displacement=[0.1, 0.2])
    sim = Simulation(model, None, t_end=15.0, dt=DT, compile=False)
    out = sim.run({"damping_y": 8.0}).metrics()
    assert out["peak_displacement"] == 0.2
    t_star = exact_settling()  # x is the oscillator; y decays faster with twice the damping
    assert abs(out["settling_time"] - t_star) <= interpolation_tolerance(t_star, DT)


def test_summary_quarter_car_keys_and_values():
    sim = Simulation(build("quarter_car"), roads.make("bump", height=0.05, start=0.5), 5.0, DT, compile=False)
    traj = sim.run()
    out = traj.metrics()
    assert {"peak_displacement", "settling_time", "peak_acceleration", "rms_acceleration",
            "max_suspension_travel", "max_tire_load_ratio"} <= set(out)
    zs, zu = traj.state("body_displacement"), traj.state("wheel_displacement")
    assert out["peak_displacement"] == np.max(np.abs(zs))
    assert out["max_suspension_travel"] == pytest.approx(np.max(np.abs(zs - zu)), rel=1e-15)
    road = roads.make("bump", height=0.05, start=0.5).value(traj.t)
    assert out["max_dynamic_tire_load_ratio"] == pytest.approx(np.max(np.abs(190000.0 * (road - zu))) / (360 * 9.81),
                                                       rel=1e-12)
    acc = traj.output("body_acceleration")
    assert out["rms_acceleration"] == pytest.approx(math.sqrt(np.mean(acc ** 2)), rel=1e-14)
    ctx = traj.context
    assert ctx.onset == 0.5 and ctx.final[0] == 0.0 and ctx.amplitude[0] == pytest.approx(0.05, rel=1e-12)
    expected = metrics.settling_time(traj.t, zs, 0.0, 0.05, 0.5)
    assert out["settling_time"] == expected and 0 < expected < 4.5


# -- the form registry --------------------------------------------------------------
def test_unknown_form_is_an_error_never_a_fallback():
    with pytest.raises(ValueError, match="unknown metric form 'peek'.*did you mean `peak`"):
        metrics.register("test_typo_metric", "displacement", "m", "peek", "a misspelt form")
    assert "test_typo_metric" not in metrics.REGISTRY
    with pytest.raises(ValueError, match="registered already"):
        forms.register_form(forms.Peak())


def test_every_metric_is_computed_by_its_form_object():
    """evaluate() is the form's numpy definition, worst output first axis;
    a stationary metric (no trajectory) is refused, not measured as a peak."""
    rng = np.random.default_rng(3)
    y = rng.normal(size=(2, 3, 200))
    grid = forms.GridContext(DT * np.arange(200), DT, np.zeros((2, 3)), np.ones((2, 3)))
    for key in ("peak_displacement", "settling_time"):
        form = metrics.REGISTRY[key].formula
        got = metrics.evaluate([key], {"displacement": y}, grid.t, grid.final, grid.amplitude)[key]
        np.testing.assert_array_equal(got, form.worst(form.values(y, grid)))
    with pytest.raises(ValueError, match="not a metric of a trajectory"):
        metrics.evaluate(["stationary_rms_acceleration"], {"acceleration": y}, grid.t, grid.final, grid.amplitude)
