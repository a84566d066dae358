"""The public plant step (susopt.sim.plant): a loop of ``plant.step`` is ``Simulation.run``,
a loop closed by hand is ``ClosedLoop.run``, and the inputs it takes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import susopt
from susopt.controllers import LQR, MPC, ClosedLoop, Kalman, skyhook

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
pytestmark = pytest.mark.filterwarnings("ignore::susopt.LinearisationWarning", "ignore:settling_time")


def close(a, b, tol=1e-12):
    """Equal to ``tol`` relative to the largest magnitude of ``b`` (row by row)."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    scale = np.maximum(np.abs(b).max(axis=1, keepdims=True), 1e-300)
    return np.abs(a - b).max() <= tol * scale.max() and np.all(np.abs(a - b) <= tol * scale)


def stepped(plant, n, u=None):
    """States (n_x × (n+1)) and outputs (n_y × (n+1)) of ``n`` steps from a reset."""
    ys, xs = [list(plant.reset().values())], [plant.x]
    for _ in range(n):
        ys.append(list(plant.step(u).values()))
        xs.append(plant.x)
    return np.array(xs).T, np.array(ys).T


@pytest.mark.parametrize("config", ["quarter_car", "half_car", "full_car", "bmw_e90_front_corner"])
def test_a_loop_of_steps_with_zero_force_is_the_run(config):
    """Quarter, half, full car (ISO 8608 road, wheelbase delay) and a nonlinear corner
    (tables, stops, lift-off): every state and output at every grid time to 1e-12."""
    sim = susopt.load(CONFIGS / f"{config}.toml").simulation(compile=False)
    reference = sim.run()
    X, Y = stepped(sim.plant(), sim.n_steps)
    assert close(X, reference.X) and close(Y, reference.Y)


def test_the_compiled_plant_parameters_and_the_grid(c_compiler):
    config = susopt.load(CONFIGS / "quarter_car.toml")
    sim = config.simulation()
    plant = sim.plant({"damping": 2500.0})
    reference = sim.run({"damping": 2500.0})
    X, Y = stepped(plant, sim.n_steps)
    assert close(X, reference.X) and close(Y, reference.Y)
    assert plant.k == sim.n_steps and plant.t == sim.times[-1] == sim.t_end
    assert np.array_equal(plant.times, sim.times) and plant.dt == sim.dt == config.dt
    assert plant.params == sim.param_dict({"damping": 2500.0})


def test_stepping_beyond_t_end_continues_the_road():
    config = susopt.load(CONFIGS / "half_car.toml")
    short, longer = (susopt.Simulation(config.model, config.excitation, t_end, config.dt, compile=False,
                                       params=config.params) for t_end in (0.6, 1.2))
    X, Y = stepped(short.plant(), longer.n_steps)
    reference = longer.run()
    assert close(X, reference.X) and close(Y[:, :-1], reference.Y[:, :-1])


def test_the_road_given_per_step_and_the_forms_of_u_and_w():
    config = susopt.load(CONFIGS / "quarter_car.toml")
    sim = config.simulation(compile=False)
    forces = 300.0 * np.sin(np.arange(sim.n_steps) * 0.01)[None, :]
    reference = sim.run(forces=forces)
    W = sim.disturbance()
    plant = sim.plant()
    plant.reset()
    xs = [plant.x]
    for k in range(sim.n_steps):  # the road given as stage samples (n_w x 3), the force as a dict
        plant.step({"force": forces[0, k]}, W[:, k].reshape(3, -1).T)
        xs.append(plant.x)
    assert close(np.array(xs).T, reference.X)
    plant.reset()
    held = plant.step(0.0, [0.01, 0.0])  # one value per disturbance, held over the step
    assert held["tire_deflection"] == pytest.approx(plant.x[2] - 0.01, abs=1e-15)
    with pytest.raises(ValueError, match="1 inputs"):
        plant.step([1.0, 2.0])
    with pytest.raises(KeyError, match="no input 'forse'"):
        plant.step({"forse": 1.0})
    with pytest.raises(ValueError, match="w must hold 2 values"):
        plant.step(0.0, np.zeros((2, 2)))
    with pytest.raises(ValueError, match="4 states"):
        plant.reset([0.0])


def test_reset_at_a_state_returns_its_outputs():
    sim = susopt.load(CONFIGS / "sdof.toml").simulation(compile=False)
    plant = sim.plant()
    y = plant.reset([0.01, 0.2])
    assert (y["displacement"], y["velocity"], plant.t) == (0.01, 0.2, 0.0)
    reference = sim.run(x0=[0.01, 0.2])
    plant.reset([0.01, 0.2])
    for _ in range(100):
        plant.step()
    assert close(plant.x, reference.X[:, 100])


def by_hand(controller, sim, mpc=False):
    """The closed loop written with the public API only: measure (the full state, or an
    MPC's sensors with its seeded noise), command, apply the MPC's ``delay`` samples later, step."""
    loop = ClosedLoop(controller, sim)  # binds the controller; n_samples, m: its grid
    plant = sim.plant()
    y = plant.reset()
    sensors, delay = (controller.sensors, controller.delay) if mpc else ((), 0)
    rng = np.random.default_rng(controller.estimator.seed) if sensors else None
    controller.reset()
    sent, applied = [], np.zeros(len(plant.inputs))
    for j in range(loop.n_samples):
        preview = plant.road(controller.dt * np.arange(j, j + controller.preview + 1))
        if sensors:
            measured = np.array([y[s] for s in sensors])
            command = controller.step(measured + controller.noise * rng.standard_normal(len(sensors)), preview)
        else:
            command = controller.command(plant.t, plant.x, preview)
        sent.append(command)
        applied = sent[j - delay] if j >= delay else np.zeros(len(plant.inputs))
        for _ in range(loop.m):
            y = plant.step(applied)
    return loop, np.array(sent).T


@pytest.mark.parametrize("controller", [LQR("lqr", dt=0.01), skyhook(semi_active=False, gain=2000.0, dt=0.002)],
                         ids=["lqr", "active-skyhook"])
def test_a_law_closed_by_hand_is_the_closed_loop(controller):
    config = susopt.load(CONFIGS / "control_quarter_car.toml")
    sim = susopt.Simulation(config.model, config.excitation, 1.0, config.dt, compile=False, params=config.params)
    loop, sent = by_hand(controller, sim)
    run = loop.run()
    assert close(sent, run.commands, 1e-12)


def test_an_mpc_with_kalman_filter_and_delay_closed_by_hand_is_the_closed_loop():
    road = susopt.excitation.roads.make("bump", height=0.05, length=2.0, speed=10.0, start=0.1)
    sim = susopt.Simulation(susopt.models.build("quarter_car"), road, t_end=0.6, dt=1e-3, compile=False)
    sensors = {"body_acceleration": 0.05, "suspension_travel": 5e-4}
    mpc = MPC(dt=0.01, horizon=20, delay=1, weights={"body_acceleration": 1.0, "suspension_travel": 1e4,
                                                      "force": 1e-6, "force_rate": 1e-9},
              constraints={"force": 2000.0, "force_rate": 1e5}, estimator=Kalman(list(sensors), sensors, seed=4))
    loop, sent = by_hand(mpc, sim, mpc=True)
    run = loop.run()
    assert close(sent, run.sent, 1e-9)
    assert np.array_equal(run.commands[:, 1:], run.sent[:, :-1])
