"""A custom MPC from composable terms: own cost, own bounds, a slew limit, any car.

Cost: body displacement and acceleration, a little force; bounds: soft travel ±7 cm (exact
L1 penalty), hard force 2500 N and a force slew limit of 20 kN/s (``force_rate``). The same
terms run on the quarter car of configs/control_quarter_car.toml and on the half car (one
actuator per corner, wheelbase-delayed road): nothing in the controller depends on the
model's size. Then the quarter-car loop is closed by hand on the public plant step
(``simulation.plant()``: reset, step, road), as a script driving its own controller would,
and compared with ``ClosedLoop``.   python studies/mpc_prototype.py
"""
import numpy as np

import susopt
from susopt.controllers import MPC, Bound, ClosedLoop, Cost, Passive

TERMS = dict(weights=[Cost("body_displacement", 1e6), Cost("body_acceleration", 1.0), Cost("force", 1e-7)],
             constraints=[Bound("suspension_travel", 0.07), Bound("force", 2500.0), Bound("force_rate", 2.0e4)])

config = susopt.load("configs/control_quarter_car.toml")
for kind in ("quarter_car", "half_car"):
    model = susopt.models.build(kind)
    sim = susopt.Simulation(model, config.excitation, config.t_end, config.dt, compile=False,
                            params=config.params if kind == "quarter_car" else None)
    for ctrl in (Passive(), MPC("slew_limited_mpc", dt=0.01, horizon=25, **TERMS)):
        run = ClosedLoop(ctrl, sim).run()
        m = run.metrics()
        slew = np.abs(np.diff(run.commands, axis=1)).max() / ctrl.dt
        print(f"{kind:11s} {ctrl.name:17s} peak {1e3 * m['peak_displacement']:5.1f} mm  "
              f"travel {1e3 * m['max_suspension_travel']:4.1f} mm  force {m['max_force']:6.0f} N  "
              f"slew {slew / 1e3:5.1f} kN/s  step {1e3 * m.get('solve_time_median', 0.0):.2f} ms")

# the same MPC on the quarter car, the loop closed by hand: full-state feedback every 10 ms
sim = config.simulation(compile=False)
mpc = MPC("by_hand", dt=0.01, horizon=25, **TERMS)
loop = ClosedLoop(mpc, sim)                # binds the MPC to the plant; loop.m steps per sample
plant = sim.plant()
plant.reset()
mpc.reset()
forces = []
for j in range(loop.n_samples):
    u = mpc.step(plant.x, plant.road(mpc.dt * np.arange(j, j + mpc.preview + 1)))
    forces.append(u)
    for _ in range(loop.m):
        plant.step(u)                      # one dt, u held
reference = loop.run().commands
print(f"closed by hand on plant.step: {len(forces)} samples to t = {plant.t:g} s, largest force difference "
      f"from ClosedLoop {np.abs(np.hstack(forces) - reference).max():.1e} N")
