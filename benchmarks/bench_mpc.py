"""MPC per-step solve time: susopt (OSQP, sparse QP built once, warm-started)
against do-mpc (CasADi + IPOPT) on the same quarter-car problem, in one run.

Same prediction model (the exact ZOH/FOH discretisation of
``susopt.controllers.linear.discretise`` at T = 10 ms), horizon 30, cost
(body acceleration, travel, tyre deflection, force weights; DARE terminal
cost), hard force limit 2500 N, soft travel limit 8 cm with the same linear
(L1) slack penalty, road preview over the horizon; both run in the same closed
loop (``susopt.controllers.ClosedLoop``, RK4 at 1 ms, 5 cm bump at 10 m/s).
(do-mpc puts its soft constraints on x_0..x_{N-1}, susopt on x_1..x_N; the
travel limit is not reached on this road, so both solve the same problem.)

Reported per step: wall time of the controller call (susopt: bounds update +
warm start + solve; do-mpc: ``make_step``) and the solver's own time
(OSQP ``solve_time``; for IPOPT its iteration count), median / p95 / max, and the
largest difference of the applied forces; and the same controller exported to
C (``susopt.jobs.export``, built with its README's gcc command) timed per step on the
recorded test vectors (the README's portable build, and a native one beside it). do-mpc is a benchmark-only
dependency (``pip install -e '.[bench]'``).

    python benchmarks/bench_mpc.py [--out results/benchmarks]
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

import susopt
from susopt.controllers import MPC, ClosedLoop, Controller
from susopt.controllers.base import Active
from susopt.controllers.linear import discretise, lqr_gain, performance, select
from susopt.output import folder as io

WEIGHTS = {"body_acceleration": 1.0, "suspension_travel": 1.0e4, "tire_deflection": 1.0e5, "force": 1.0e-6}
HORIZON, DT, FORCE, TRAVEL, RHO = 30, 0.01, 2500.0, 0.08, 1.0e5


class DoMPC(Controller):
    """The same MPC formulated in do-mpc (discrete model, tvp road preview)."""

    kind = "do_mpc"
    optimisation = True

    def __init__(self):
        super().__init__("do_mpc", DT, Active(FORCE), preview=HORIZON)

    def bind(self, plant):
        super().bind(plant)
        warnings.filterwarnings("ignore", module="do_mpc")
        import do_mpc
        ss, model = plant.state_space, plant.model
        perf = performance(model, ss, WEIGHTS)
        Ad, Bd, L0, L1 = discretise(ss["A"], ss["B"], ss["L"], DT)
        Q, R, S = perf.lq()
        _, P = lqr_gain(Ad, Bd, Q, R, S)
        _, Cg, _, _ = select(model, ss, ["suspension_travel"])
        m = do_mpc.model.Model("discrete")
        x = m.set_variable("_x", "x", (4, 1))
        u = m.set_variable("_u", "F", (1, 1))
        w = m.set_variable("_tvp", "w", (2, 1))
        w1 = m.set_variable("_tvp", "w_next", (2, 1))
        M = lambda a, b: ca.mtimes(ca.DM(a), b)  # noqa: E731
        m.set_rhs("x", M(Ad, x) + M(Bd, u) + M(L0, w) + M(L1, w1))
        z = M(perf.Cz, x) + M(perf.Dz, u) + M(perf.Ez, w)
        m.set_expression("cost", ca.sumsqr(ca.sqrt(ca.DM(perf.qz)) * z) + perf.r[0] * u ** 2)
        m.set_expression("terminal", ca.bilin(ca.DM(P), x, x))
        m.set_expression("travel", M(Cg, x))
        m.setup()
        mpc = do_mpc.controller.MPC(m)
        mpc.settings.n_horizon = HORIZON
        mpc.settings.t_step = DT
        mpc.settings.store_full_solution = False
        mpc.settings.supress_ipopt_output()
        mpc.set_objective(lterm=m.aux["cost"], mterm=m.aux["terminal"])
        mpc.set_rterm(F=0.0)
        mpc.bounds["lower", "_u", "F"] = -FORCE
        mpc.bounds["upper", "_u", "F"] = FORCE
        mpc.scaling["_u", "F"] = FORCE
        mpc.set_nl_cons("travel_up", m.aux["travel"], ub=TRAVEL, soft_constraint=True, penalty_term_cons=RHO)
        mpc.set_nl_cons("travel_down", -m.aux["travel"], ub=TRAVEL, soft_constraint=True, penalty_term_cons=RHO)
        template = mpc.get_tvp_template()
        self._road = np.zeros((2, HORIZON + 2))

        def tvp(t_now):
            for k in range(HORIZON + 1):
                template["_tvp", k, "w"] = self._road[:, k]
                template["_tvp", k, "w_next"] = self._road[:, k + 1]
            return template

        mpc.set_tvp_fun(tvp)
        mpc.setup()
        self.mpc, self.iterations = mpc, []

    def reset(self):
        super().reset()
        self.iterations = []
        self._first = True

    def command(self, t, x, road):
        self._road[:, :HORIZON + 1] = road
        self._road[:, HORIZON + 1] = road[:, -1]
        if self._first:
            self.mpc.x0 = x
            self.mpc.set_initial_guess()
            self._first = False
        t0 = time.perf_counter()
        u = self.mpc.make_step(x.reshape(-1, 1))
        self.solve_times.append(time.perf_counter() - t0)
        self.iterations.append(self.mpc.solver_stats["iter_count"])
        return np.ravel(u)


def stats(seconds) -> dict:
    s = np.asarray(seconds) * 1e3
    return {"median_ms": float(np.median(s)), "p95_ms": float(np.percentile(s, 95)), "max_ms": float(s.max()),
            "steps": int(s.size)}


def c_step(ctrl, run, folder: Path) -> dict:
    """The exported C controller (``susopt export``) on the closed loop's test
    vectors: per-step wall time (``./NAME vectors timings``) of the README's
    portable build (``-O2``) and of a native one (``-O3 -march=native``, this
    machine only), and the portable build's forces against Python's."""
    import subprocess

    from susopt.jobs.export.result import Export, test_vectors
    from susopt.jobs.export.templates import gcc_command
    done = Export(ctrl, "mpc", test_vectors(ctrl, run), run)
    done.save(folder)
    subprocess.run(done.build, shell=True, cwd=folder, check=True)
    subprocess.run(gcc_command("mpc_native", ("-O3", "-march=native")), shell=True, cwd=folder, check=True)
    timings, printed = {}, {}
    for key, program in (("portable", "./mpc"), ("native", "./mpc_native")):
        printed[key] = subprocess.run([program, "test_vectors.csv", "timings.txt"], cwd=folder, check=True,
                                      capture_output=True, text=True).stdout
        timings[key] = stats(np.loadtxt(folder / "timings.txt"))
    forces = np.array([float(v) for v in printed["portable"].split()])
    python = run.sent[0]
    return {**timings["portable"], "native": timings["native"],
            "max_relative_difference": float(np.max(np.abs(forces - python)) / np.abs(python).max())}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    args = ap.parse_args(argv)
    try:  # do-mpc applies numpy functions to CasADi symbols; keep CasADi's legacy behaviour quietly
        ca.GlobalOptions.setNumpyMode(-1)
    except AttributeError:
        pass
    sim = susopt.Simulation(susopt.models.build("quarter_car"),
                            susopt.excitation.roads.make("bump", height=0.05, length=2.0, speed=10.0, start=0.5),
                            t_end=3.0, dt=1e-3, compile=False)
    ours = MPC("susopt_osqp", DT, HORIZON, WEIGHTS, force_limit=FORCE, travel_limit=TRAVEL, soft_penalty=RHO)
    theirs = DoMPC()
    results = {}
    for ctrl in (ours, theirs):
        loop = ClosedLoop(ctrl, sim)
        loop.run()  # warm-up: loads compiled code, first-call allocations
        results[ctrl.name] = loop.run()
    r_ours, r_theirs = results["susopt_osqp"], results["do_mpc"]
    report = {
        "problem": {"model": "quarter_car", "horizon": HORIZON, "dt": DT, "force_limit": FORCE,
                    "travel_limit": TRAVEL, "preview": True, "steps": int(r_ours.commands.shape[1])},
        "susopt_osqp": {"call": stats(r_ours.solve_times), "osqp": stats(ours.solver_times)},
        "do_mpc": {"call": stats(r_theirs.solve_times), "ipopt_iterations_median": float(np.median(theirs.iterations))},
        "max_force_difference_N": float(np.abs(r_ours.commands - r_theirs.commands).max()),
        "peak_displacement": {k: r.metrics()["peak_displacement"] for k, r in results.items()},
    }
    report["c_export"] = c_step(ours, r_ours, args.out / "bench_mpc_c")
    report["speedup_median"] = report["do_mpc"]["call"]["median_ms"] / report["susopt_osqp"]["call"]["median_ms"]
    report["speedup_p95"] = report["do_mpc"]["call"]["p95_ms"] / report["susopt_osqp"]["call"]["p95_ms"]
    io.write_json(report, args.out / "bench_mpc.json")
    o, d = report["susopt_osqp"]["call"], report["do_mpc"]["call"]
    q = report["susopt_osqp"]["osqp"]
    print(f"MPC per step, quarter car, horizon {HORIZON}, {o['steps']} steps (ms):")
    print(f"  susopt/OSQP call : median {o['median_ms']:.3f}  p95 {o['p95_ms']:.3f}  max {o['max_ms']:.3f}")
    print(f"  (OSQP inside)    : median {q['median_ms']:.3f}  p95 {q['p95_ms']:.3f}  max {q['max_ms']:.3f}")
    print(f"  do-mpc make_step : median {d['median_ms']:.3f}  p95 {d['p95_ms']:.3f}  max {d['max_ms']:.3f}")
    print(f"  (IPOPT iterations per step: median {report['do_mpc']['ipopt_iterations_median']:g})")
    print(f"  speed-up median {report['speedup_median']:.1f}x, p95 {report['speedup_p95']:.1f}x; "
          f"max |force difference| {report['max_force_difference_N']:.3g} N")
    c = report["c_export"]
    n = c["native"]
    print(f"  exported C step  : median {c['median_ms']:.4f}  p95 {c['p95_ms']:.4f}  max {c['max_ms']:.4f}"
          f"  (portable gcc -O2; C vs Python force max rel. diff {c['max_relative_difference']:.2g})")
    print(f"  (native build)   : median {n['median_ms']:.4f}  p95 {n['p95_ms']:.4f}  max {n['max_ms']:.4f}"
          f"  (gcc -O3 -march=native, this machine only)")
    print(f"wrote {args.out / 'bench_mpc.json'}")


if __name__ == "__main__":
    main()
