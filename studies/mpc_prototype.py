"""A custom MPC in under 40 lines: own cost, own constraints, the library's building blocks.

Cost: body displacement and acceleration; constraints: hard travel ±7 cm and a force slew
limit of 20 kN/s (not in susopt's MPC). Model discretised by susopt.controllers.linear, solved
by OSQP through CasADi's Opti, run by ClosedLoop.   python studies/mpc_prototype.py
"""
import time

import casadi as ca
import susopt
from susopt.controllers import ClosedLoop, Controller, Passive
from susopt.controllers.base import Active
from susopt.controllers.linear import discretise, select


class SlewLimitedMPC(Controller):
    kind, optimisation = "slew_limited_mpc", True

    def __init__(self, N=25, dt=0.01, fmax=2500.0, slew=2.0e4):
        super().__init__("slew_limited_mpc", dt, Active(fmax), preview=N)
        self.N, self.fmax, self.du = N, fmax, slew * dt

    def bind(self, plant):
        super().bind(plant)
        ss, N, M = plant.state_space, self.N, lambda a: ca.DM(a)  # noqa: E731
        Ad, Bd, L0, L1 = map(M, discretise(ss["A"], ss["B"], ss["L"], self.dt))
        C, D, E = map(M, select(plant.model, ss, ["body_displacement", "body_acceleration", "suspension_travel"])[1:])
        opti = ca.Opti("conic")
        X, U, x0, W, u_prev = opti.variable(4, N + 1), opti.variable(1, N), opti.parameter(4), opti.parameter(2, N + 1), opti.parameter()
        y = C @ X[:, :N] + D @ U + E @ W[:, :N]
        opti.minimize(1e6 * ca.sumsqr(y[0, :]) + ca.sumsqr(y[1, :]) + 1e-7 * ca.sumsqr(U))
        opti.subject_to([X[:, 0] == x0, X[:, 1:] == Ad @ X[:, :N] + Bd @ U + L0 @ W[:, :N] + L1 @ W[:, 1:],
                         opti.bounded(-0.07, (C[2, :] @ X)[1:], 0.07), opti.bounded(-self.fmax, U, self.fmax),
                         opti.bounded(-self.du, ca.diff(ca.horzcat(u_prev, U), 1, 1), self.du)])
        opti.solver("osqp", {"osqp": {"verbose": False, "eps_abs": 1e-6, "eps_rel": 1e-6}, "error_on_fail": False})
        self.solve, self.u = opti.to_function("mpc", [x0, W, u_prev], [U[:, 0]]), 0.0

    def command(self, t, x, road):
        t0 = time.perf_counter()
        self.u = float(self.solve(x, road, self.u if t > 0 else 0.0))
        self.solve_times.append(time.perf_counter() - t0)
        return [self.u]


config = susopt.load("configs/control_quarter_car.toml")
for ctrl in (Passive(), SlewLimitedMPC()):
    m = ClosedLoop(ctrl, config.simulation(compile=False), config.params).run().metrics()
    print(f"{ctrl.name:17s} peak {1e3 * m['peak_displacement']:5.1f} mm  settling {m['settling_time']:.2f} s  "
          f"travel {1e3 * m['max_suspension_travel']:4.1f} mm  force {m['max_force']:6.0f} N  "
          f"solve {1e3 * m.get('solve_time_median', 0.0):.2f} ms")
