"""MPC on OSQP: equals LQR without active constraints, stays feasible, meets the config's targets."""

import numpy as np
import pytest

import susopt
from susopt.controllers import MPC, ClosedLoop
from susopt.controllers.linear import discretise, lqr_gain, performance
from susopt.models import build

WEIGHTS = {"body_acceleration": 1.0, "suspension_travel": 1e4, "tire_deflection": 1e5, "force": 1e-6}


def bound_mpc(**options):
    model = build("quarter_car")
    sim = susopt.Simulation(model, susopt.excitation.roads.Excitation(), t_end=0.2, dt=1e-3, compile=False)
    mpc = MPC(dt=0.01, horizon=30, weights=WEIGHTS, **options)
    ClosedLoop(mpc, sim, compile=False)
    mpc.reset()
    return model, mpc


@pytest.mark.parametrize("x0", [[0.01, 0.0, 0.0, 0.0], [0.0, 0.1, 0.002, -0.3], [-0.005, 0.05, 0.001, 0.2]])
def test_unconstrained_mpc_with_dare_terminal_gives_lqr_input(x0):
    model, mpc = bound_mpc(eps_abs=1e-10, eps_rel=1e-10, max_iter=100000)
    ss = model.state_space()
    Q, R, S = performance(model, ss, WEIGHTS).lq()
    Ad, Bd, _, _ = discretise(ss["A"], ss["B"], ss["L"], 0.01)
    K, _ = lqr_gain(Ad, Bd, Q, R, S)
    u = mpc.command(0.0, np.array(x0), np.zeros((2, 31)))
    u_lqr = -K @ np.array(x0)
    # with polishing OSQP returns the KKT solution to ~1e-9 relative
    assert np.allclose(u, u_lqr, rtol=1e-6, atol=1e-6 * abs(u_lqr).max())
    # the whole predicted input sequence is the LQR feedback along the prediction
    X, U, _, _ = mpc.prediction()
    assert np.allclose(U, -(K @ X[:, :-1]), rtol=1e-6, atol=1e-6 * abs(u_lqr).max())


def test_qp_stays_feasible_when_the_travel_limit_cannot_be_met():
    """At 1 m/s against a 2 cm limit the hard QP is infeasible; the soft QP
    solves, the slack equals the violation and the force stays in its limit."""
    _, mpc = bound_mpc(travel_limit=0.02, force_limit=2500.0, eps_abs=1e-7, eps_rel=1e-7, max_iter=100000)
    x0 = np.array([0.0, 1.0, 0.0, 0.0])
    u = mpc.command(0.0, x0, np.zeros((2, 31)))
    assert mpc.statuses[-1] == "solved"
    X, U, Z, S = mpc.prediction()
    travel = Z[list(mpc.signals).index("suspension_travel")]
    assert S.max() > 0.01
    assert np.allclose(np.maximum(np.abs(travel) - 0.02, 0.0), S[0], atol=1e-5)
    assert np.abs(U).max() <= 2500.0 * (1 + 1e-5) and np.isclose(u[0], -2500.0, rtol=1e-5)


def test_preview_bounds_use_the_discretised_road():
    model, mpc = bound_mpc()
    ss = model.state_space()
    _, _, L0, L1 = discretise(ss["A"], ss["B"], ss["L"], 0.01)
    road = np.vstack([np.linspace(0, 0.05, 31), np.full(31, 0.5)])
    l, u, _ = (np.array(v).ravel() for v in mpc.pre(np.zeros(4), road, np.zeros(mpc.n_state)))
    r, rs = mpc.row_offsets, mpc.row_scale
    assert np.allclose(l[r[1]:r[1] + 4] / rs[r[1]:r[1] + 4], L0 @ road[:, 0] + L1 @ road[:, 1])
    assert np.allclose(u[r[2] - 4:r[2]] / rs[r[2] - 4:r[2]], L0 @ road[:, 29] + L1 @ road[:, 30])


def test_config_mpc_with_preview_meets_the_targets():
    config = susopt.load("configs/control_quarter_car.toml")
    by_name = {c.name: c for c in susopt.controllers.section(config)}
    sim = config.simulation(compile=False)
    passive = ClosedLoop(by_name["passive"], sim, config.params, compile=False).run().metrics()
    mpc = by_name["mpc"]
    result = ClosedLoop(mpc, sim, config.params, compile=False).run()
    m = result.metrics()
    assert mpc.has_preview
    assert m["peak_displacement"] <= 0.65 * passive["peak_displacement"]
    assert m["settling_time"] <= 1.5
    assert m["max_force"] <= 2500.0 * (1 + 1e-9)
    assert m["max_suspension_travel"] <= 0.08 * 1.02
    assert set(mpc.statuses) == {"solved"}
    assert m["solve_time_median"] > 0 and np.isfinite(m["solve_time_max"])


def test_active_soft_limits_hold_in_closed_loop():
    """Travel and tyre-load limits tighter than the unconstrained MPC's response:
    the closed loop keeps both within 2 % (soft constraints on the sampled
    prediction; the plant is checked every 1 ms)."""
    config = susopt.load("configs/control_quarter_car.toml")
    sim = config.simulation(compile=False)
    mpc = MPC(dt=0.01, horizon=30, force_limit=2500.0, travel_limit=0.045, tire_load_limit=0.4)
    m = ClosedLoop(mpc, sim, config.params, compile=False).run().metrics()
    free = ClosedLoop(MPC(dt=0.01, horizon=30, force_limit=2500.0), sim, config.params, compile=False).run().metrics()
    assert free["max_suspension_travel"] > 0.047 and free["max_dynamic_tire_load_ratio"] > 0.5
    assert m["max_suspension_travel"] <= 0.045 * 1.02
    assert m["max_dynamic_tire_load_ratio"] <= 0.4 * 1.02
    assert set(mpc.statuses) <= {"solved", "solved inaccurate", "maximum iterations reached"}
    assert mpc.statuses.count("solved") > 0.8 * len(mpc.statuses)


def test_unconstrained_mpc_gives_lqr_input_on_the_half_car():
    """Two actuators, four disturbances (wheelbase-delayed road)."""
    model = build("half_car")
    sim = susopt.Simulation(model, susopt.excitation.roads.Excitation(), t_end=0.2, dt=1e-3, compile=False)
    mpc = MPC(dt=0.01, horizon=30, weights=WEIGHTS, eps_abs=1e-10, eps_rel=1e-10, max_iter=100000)
    ClosedLoop(mpc, sim, compile=False)
    mpc.reset()
    ss = model.state_space()
    Q, R, S = performance(model, ss, WEIGHTS).lq()
    Ad, Bd, _, _ = discretise(ss["A"], ss["B"], ss["L"], 0.01)
    K, _ = lqr_gain(Ad, Bd, Q, R, S)
    x0 = np.zeros(8)
    x0[[0, 1, 4]] = [0.01, 0.005, -0.1]  # heave, pitch, heave rate
    u = mpc.command(0.0, x0, np.zeros((4, 31)))
    assert u.shape == (2,)
    assert np.allclose(u, -K @ x0, rtol=1e-6, atol=1e-6 * np.abs(K @ x0).max())


def test_unconstrained_mpc_with_a_rate_weight_gives_the_augmented_lqr_input():
    """With a force_rate weight the terminal cost is the DARE of the state
    [x; u_prev] with input Δu: the unconstrained MPC applies that LQR's move
    (and needs no force weight, here on the half car: two forces, one heave)."""
    model = build("half_car")
    sim = susopt.Simulation(model, susopt.excitation.roads.Excitation(), t_end=0.2, dt=1e-3, compile=False)
    weights = {"body_acceleration": 1.0, "suspension_travel": 1e4, "force_rate": 1e-9}
    mpc = MPC(dt=0.01, horizon=30, weights=weights, eps_abs=1e-10, eps_rel=1e-10, max_iter=200000)
    ClosedLoop(mpc, sim, compile=False)
    ss = model.state_space()
    Q, R, S = performance(model, ss, {k: v for k, v in weights.items() if k != "force_rate"}).lq()
    Ad, Bd, _, _ = discretise(ss["A"], ss["B"], ss["L"], 0.01)
    nx, nu = Bd.shape
    W = np.block([[Q, S], [S.T, R]])
    Aa = np.block([[Ad, Bd], [np.zeros((nu, nx)), np.eye(nu)]])
    K, _ = lqr_gain(Aa, np.vstack([Bd, np.eye(nu)]), W, R + 1e-9 / 0.01 ** 2 * np.eye(nu), W[:, nx:])
    x0 = np.zeros(8)
    x0[[0, 1, 4]] = [0.01, 0.005, -0.1]
    u = mpc.command(0.0, x0, np.zeros((4, 31)))
    expected = -K @ np.concatenate([x0, np.zeros(nu)])
    assert np.allclose(u, expected, rtol=1e-5, atol=1e-5 * np.abs(expected).max())
