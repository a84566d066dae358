"""The hand-written bounded Levenberg-Marquardt of ``susopt.jobs.identify.lsq``
against ``scipy.optimize.least_squares(method="trf", x_scale="jac")`` given the
same exact CasADi Jacobian, on the same problems, from the same starts, in one run.

Problems (the residuals, scaled coordinates, box and compiled rollouts are
susopt's in every case, so only the solver differs):

1. quarter car on a rig, 3 parameters, 20,000 samples (synthetic, as in
   ``bench_identify.py``);
2. Spencer MR damper, the shipped config (11 parameters) on the shipped
   excerpt of the real record (``tests/data``, fit window 0-1.5 s);
3. Spencer, the shipped config's 11 parameters on 0-6 s of the full record;
4. Spencer, the paper's 13 parameters on 0-6 s of the full record (an exact
   scaling symmetry: a null direction of the Jacobian).

The full record is S. Dyke, "Prototype MR Damper Characterization Tests Using
White Noise", NEES-2012-1158, Experiment 3 (ranran_50), DesignSafe-CI,
DOI 10.4231/D3V11VM6X. SciPy is run twice: ``jac`` recomputing the residual with
sensitivities at the points it asks for (trial points cost a plain rollout),
and ``fun`` computing both and ``jac`` returning the cached Jacobian (every
point costs a sensitivity rollout, as in the hand solver).

    python benchmarks/bench_identify_lsq.py RECORD.csv [--only 1,2,3,4] [--repeat 5]

The short cases (1, 2) run each solver ``--repeat`` times, interleaved, and
report the median wall time; the long ones once.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
from bench_identify import PAPER13, quarter_car_tables, spencer_tables

from susopt.jobs.identify.lsq import levenberg_marquardt
from susopt.jobs.identify.problem import IdentificationProblem
from susopt.jobs.identify.spec import load

ROOT = Path(__file__).resolve().parents[1]
EXCERPT = ROOT / "tests" / "data" / "mr_damper_ranran50_excerpt.csv"


class Counted:
    """The problem's residual with counts of plain and sensitivity rollouts."""

    def __init__(self, problem: IdentificationProblem):
        self.problem, self.plain, self.sens = problem, 0, 0
        self.cache = None

    def both(self, phi):
        self.sens += 1
        return self.problem.residual_single(phi)

    def residual(self, phi):
        self.plain += 1
        out = self.problem.residual_single(phi, jacobian=False)
        return out[0] if out is not None else np.full(self.problem.record.mask.sum() * len(self.problem.weights),
                                                      np.inf)

    def jacobian(self, phi):
        self.problem.accept(phi)  # SciPy asks for the Jacobian at accepted points only
        out = self.both(phi)
        return out[1]

    def residual_caching(self, phi):
        out = self.both(phi)
        if out is None:
            return np.full(self.problem.record.mask.sum() * len(self.problem.weights), np.inf)
        self.cache = (phi.copy(), out[1])
        return out[0]

    def jacobian_cached(self, phi):
        self.problem.accept(phi)
        if self.cache is not None and np.array_equal(self.cache[0], phi):
            return self.cache[1]
        return self.both(phi)[1]


def timed(fn):
    cpu, began = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.perf_counter() - began, time.process_time() - cpu


def run_hand(problem, phi0, opts):
    counted = Counted(problem)
    problem.release()
    res, wall, cpu = timed(lambda: levenberg_marquardt(counted.both, phi0, problem.lower, problem.upper,
                                                       max_iter=opts["max_iterations"], ftol=opts["ftol"],
                                                       xtol=opts["xtol"], on_accept=problem.accept))
    return {"solver": "hand LM", "wall": wall, "cpu": cpu, "ssr": res.ssr, "iterations": res.iterations,
            "plain": counted.plain, "sens": counted.sens, "status": res.status, "phi": res.phi}


def run_scipy(problem, phi0, opts, cached: bool):
    from scipy.optimize import least_squares
    counted = Counted(problem)
    problem.release()
    problem.accept(phi0)
    fun = counted.residual_caching if cached else counted.residual
    jac = counted.jacobian_cached if cached else counted.jacobian
    sol, wall, cpu = timed(lambda: least_squares(fun, phi0, jac=jac, bounds=(problem.lower, problem.upper),
                                                 method="trf", x_scale="jac", ftol=opts["ftol"],
                                                 xtol=opts["xtol"], max_nfev=20 * opts["max_iterations"]))
    return {"solver": "least_squares trf" + (", cached J" if cached else ""), "wall": wall, "cpu": cpu,
            "ssr": 2 * sol.cost, "iterations": sol.njev - 1, "plain": counted.plain, "sens": counted.sens,
            "status": sol.message, "phi": sol.x}


def median_run(runs: list[dict]) -> dict:
    """The run of median wall time (the other numbers of a solver are the same in every run)."""
    return sorted(runs, key=lambda r: r["wall"])[len(runs) // 2]


def cases(record: Path, folder: Path):
    excerpt = spencer_tables(EXCERPT, False)
    excerpt["identify"]["window"] = [0.0, 1.5]
    paper13 = spencer_tables(record, True)
    assert set(paper13["identify"]["variables"]) == set(PAPER13)
    return [("quarter car, 3 parameters, 20,000 samples", quarter_car_tables(folder)),
            ("Spencer, 11 parameters, shipped excerpt 0-1.5 s (4,508 samples)", excerpt),
            ("Spencer, 11 parameters, full record 0-6 s (18,029 samples)", spencer_tables(record, False)),
            ("Spencer, 13 paper parameters, full record 0-6 s (18,029 samples)", paper13)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("record", type=Path, help="the full MR damper rig record (CSV)")
    ap.add_argument("--only", default="1,2,3,4", help="comma-separated case numbers")
    ap.add_argument("--repeat", type=int, default=5, help="runs of each solver on the short cases 1 and 2, "
                    "interleaved; the median wall time is reported")
    args = ap.parse_args(argv)
    short = {1, 2}
    import tempfile
    print(f"load average at start: {os.getloadavg()}", flush=True)
    wanted = {int(k) for k in args.only.split(",")}
    with tempfile.TemporaryDirectory() as tmp:
        for number, (label, tables) in enumerate(cases(args.record, Path(tmp)), start=1):
            if number not in wanted:
                continue
            cfg = load(tables)
            problem = IdentificationProblem(cfg.system, cfg.record, cfg.outputs, cfg.params, cfg.variables)
            phi0 = problem.phi(cfg.params)
            problem.residual_single(phi0)  # compile (or load from the cache) outside the timing
            problem.residual_single(phi0, jacobian=False)
            print(f"{number}. {label}", flush=True)
            repeats = args.repeat if number in short else 1
            runs = [[run_hand(problem, phi0, cfg.options), run_scipy(problem, phi0, cfg.options, False),
                     run_scipy(problem, phi0, cfg.options, True)] for _ in range(repeats)]  # interleaved
            rows = [median_run([r[k] for r in runs]) for k in range(3)]
            base = rows[0]
            for row in rows:
                dphi = np.max(np.abs(row["phi"] - base["phi"]))
                print(f"   {row['solver']:28s} {row['wall']:7.1f} s wall {row['cpu']:7.1f} s CPU  SSR {row['ssr']:.8g} "
                      f"(x{row['ssr'] / base['ssr']:.6f})  {row['iterations']:3d} iterations  "
                      f"{row['sens']:3d} sensitivity + {row['plain']:3d} plain rollouts  "
                      f"max|dphi| {dphi:.2e}  wall ratio {row['wall'] / base['wall']:.2f}  [{row['status']}]",
                      flush=True)
    print(f"load average at end: {os.getloadavg()}", flush=True)


if __name__ == "__main__":
    main()
