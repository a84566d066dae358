"""Command line: ``susopt COMMAND CONFIG [--out DIR]``.

Every command is load -> call -> save over the public API: the adapter of
each command below loads the config, calls the job's public function
(:mod:`susopt.jobs`), saves the result and prints a summary. The CLI alone
prints: errors (:class:`susopt.SusoptError`, a bad argument, an ``OSError``)
become one line and their exit code, warnings one ``susopt: warning:`` line
each; every line it prints goes through :func:`susopt.errors.printable`
(control characters escaped, overlong text cut with its length), so a name
or path holding a newline or a terminal escape cannot split or forge a line.
Only the CLI chooses a matplotlib backend (headless ``Agg``, unless
``MPLBACKEND`` is set).
"""

from __future__ import annotations

import argparse
import errno
import os
import shlex
import sys
import time
import warnings
from pathlib import Path

from .errors import SusoptError, printable

EXIT = {0: "done", 2: "bad usage, config, data or output folder (one line on stderr names the file and key)",
        3: "not optimal: a solver did not converge (status not_converged) or no design meets the limits "
           "(status infeasible); the results are still written, with the status and the solver's own",
        4: "the output folder is being written by another susopt run (named on stderr)",
        130: "interrupted (Ctrl-C); outputs are the previous set or untouched"}
"""Exit codes of every command."""

OPTIONAL = {"dask": "dask", "distributed": "dask", "do_mpc": "bench"}
"""Optional packages -> the extra that installs them."""


LINE = 4000
"""Longest line the CLI prints (longer ones are cut, their length said)."""


def _err(line: str) -> None:
    """One safe line on stderr."""
    print(printable(line, LINE), file=sys.stderr)


def _say(line: str) -> None:
    """One safe line on stdout."""
    print(printable(line, LINE))


def _table(frame) -> None:
    """A DataFrame on stdout, every text cell made safe first (one row per line)."""
    frame = frame.copy()
    for column in frame.columns:
        frame[column] = frame[column].map(lambda v: printable(v, 200) if isinstance(v, str) else v)
    frame.columns = [printable(c, 200) for c in frame.columns]
    print(frame.to_string(index=False))


# -- the adapters: load -> call -> save -> summary -----------------------------------------------

def _simulate(config, out, args) -> int:
    from .jobs.simulate import simulate
    result = simulate(config)
    result.save(out)
    from .metrics import REGISTRY
    shock = {k: v for k, v in result.report.items() if k in REGISTRY and k not in result.metrics}
    for key, value in {**result.metrics, **shock}.items():  # shock: the MTVV and crest factor (metrics.json)
        _say(f"{key:>32s}: {value:.6g}")
    for key in ("comfort", "seat_comfort", "wheel_lift_off"):
        if key in result.report:
            value = result.report[key]
            _say(f"{key:>32s}: {str(value).lower() if isinstance(value, bool) else value}")
    _err(f"wrote {out}: {', '.join(result.files)}")
    return 0


def _validate(config, out, args) -> int:
    from .jobs.validate import validate
    result = validate(config, progress=lambda line: _err(f"susopt validate: {line}"))
    result.save(out)
    for method, info in result.methods.items():
        if info["asymptotic"]:
            _say(f"{method}: observed order {info['observed_order']:.3f} "
                 f"(expected {info['expected_order']}), reference: {result.reference}")
        else:
            _say(f"{method}: no observed order (expected {info['expected_order']}): the ladder is not in the "
                 f"asymptotic range: {info['order_note']}; reference: {result.reference}")
        if "slope_all" in info:
            at = info["error_at_dt"]
            _say(f"{method}: slope over all steps {info['slope_all']:.3f} (kinks of the force elements "
                 f"lower the order); error at dt = {config.dt:g} s: "
                 + (f"{at:.3e} m" if at is not None else "not in the ladder"))
    _err(f"wrote {out}: {', '.join(result.files)}")
    return 0


def _frequency(config, out, args) -> int:
    from .jobs.frequency import frequency
    result = frequency(config)
    result.save(out)
    for mode in result.modes:
        _say(f"mode {mode.frequency_hz:10.4f} Hz   damping ratio {mode.damping_ratio:.4f}")
    _err(f"wrote {out}: {', '.join(result.files)}")
    return 0


def _tune(config, out, args) -> int:
    from .errors import SolverError
    from .jobs.tune import tune
    result = tune(config, progress=lambda line: _err(f"susopt tune: {line}"))
    result.save(out)  # written whatever the status: exit 3 says it is not optimal
    summary = ", ".join(f"{k} = {v:.6g}" for k, v in result.variables.items())
    if result.status == "infeasible":
        broken = [f"{m} = {c['value']:.6g} " + (f"> limit {c['limit']:.6g}" if "limit" in c and c["value"] > c["limit"]
                                                 else f"< lower limit {c['lower_limit']:.6g}")
                  + f" (tune.constraints.{m})" for m, c in result.constraints.items() if not c["satisfied"]]
        chance = result.unmet_chance()
        what = "no start satisfies the constraints" if broken else "the Monte-Carlo check does not meet a chance constraint"
        raise SolverError(f"infeasible: {what}; best design found: {summary}; violated: " + "; ".join(broken + chance)
                          + f" ({result.solver_status}); written to {out}", result.solver_status)
    if result.uncertainty is not None:
        base, tuned = result.uncertainty["baseline"], result.uncertainty["tuned"]
        _err(f"susopt tune: yield (every limit met) over {tuned['samples']} samples: baseline "
             f"{100 * base['yield']:.2f} %, tuned {100 * tuned['yield']:.2f} % (95 % Wilson interval "
             f"{100 * tuned['yield_ci95'][0]:.2f} to {100 * tuned['yield_ci95'][1]:.2f} %)")
    line = (f"{result.status}: {summary}; objective {result.objective['baseline']:.6g} -> "
            f"{result.objective['tuned']:.6g} ({result.solver_status})")
    if result.status == "not_converged":
        raise SolverError(f"{line}; the best design meets the limits but its solve did not converge "
                          f"([tune.solver] max_iter, tol); written to {out}", result.solver_status)
    _err(f"susopt tune: {line}; wrote {out}")
    return 0


def _sweep(config, out, args) -> int:
    from .errors import ConfigError
    from .jobs.sweep import section, sweep
    from .jobs.sweep.checkpoint import CHECKPOINT, freed_when_full, remove_unused
    from .output.folder import work_folder
    if args.workers is not None and args.workers < 1:
        raise ConfigError(config.path, "", f"--workers must be >= 1, got {args.workers}")
    section(config)
    bar = ProgressBar("sweep", "designs")
    parts = work_folder(out, CHECKPOINT)
    try:
        result = sweep(config, workers=args.workers, scheduler=args.scheduler, checkpoint=parts, progress=bar)
    except BaseException:
        bar.close(finished=False)
        remove_unused(parts)  # refused or stopped before its first chunk: no folder left behind
        raise
    bar.close()
    with freed_when_full(parts):  # a full disk: the parts go, not only the unfinished set
        result.save(out)
    _say(result.headline())
    if result.nan.get("settling_time"):
        _err(f"susopt: warning: settling_time is NaN for {result.nan['settling_time']} of {result.points} "
             "design(s): still outside the band at the end of the horizon")
    _err(f"{result.points} designs ({result.computed} computed, {result.resumed_chunks} chunk(s) resumed) "
         f"in {result.elapsed:.2f} s: {result.rate:,.0f} designs/s")
    _err(f"wrote {', '.join(result.files)} in {out}")
    return 0


def _control(config, out, args) -> int:
    from .errors import SolverError
    from .jobs.control import control
    result = control(config)
    result.save(out)  # written even when a solve failed: the exit code says so
    frame = result.metrics
    cols = [c for c in ("controller", "peak_displacement", "peak_displacement_change_pct", "settling_time",
                        "max_suspension_travel", "max_force", "solve_time_median") if c in frame]
    _table(frame[cols])
    _say(f"wrote {out}: {', '.join(result.files)}")
    if result.failed:
        name, status = result.failed[0]
        raise SolverError(f"{len(result.failed)} QP solves did not converge (first: {name}: {status}); "
                          f"outputs written to {out}", status)
    return 0


def _identify(config, out, args) -> int:
    from .errors import SolverError
    from .jobs.identify import identify
    result = identify(config)
    result.save(out)
    _table(result.to_frame())
    for part in ("fit", "validation"):
        for name, s in (getattr(result, part) or {}).items():
            _say(f"{part} {name}: rmse {s['rmse']:.4g}, nrmse {s['nrmse']:.4f}, r2 {s['r2']:.4f}")
    for item in result.poorly_identified:
        _err(f"poorly identified: {item['hint']}")
    _say(f"wrote {out}: {', '.join(result.files)} ({result.wall_time:.1f} s)")
    if not result.converged:
        raise SolverError(f"the estimator did not converge ({result.estimator['message']}); "
                          f"the best estimate is written to {out}", result.estimator["message"])
    return 0


def _export(config, out, args) -> int:
    from .jobs.export import export
    done = export(config, args.controller, fmu=args.fmu)
    done.save(out)
    if not args.fmu:
        _say(f"wrote {out}: main.c, controller_fns.c, osqp/, test_vectors.csv ({len(done.forces)} steps), README.md")
        folder = str(out) if not str(out).startswith("-") else f"./{out}"  # not an option of cd
        _say(f"build: (cd {shlex.quote(folder)} && {done.build})")
        return 0
    for name, spec in done.specs.items():
        counts = {k: sum(v.causality == k for v in spec.variables) for k in ("parameter", "input", "output")}
        _say(f"wrote {out / (name + '.fmu')}: FMI 2.0 co-simulation, {counts['parameter']} parameters, "
              f"{counts['input']} inputs, {counts['output']} outputs, step {spec.experiment['stepSize']:g} s")
    return 0


def _identify_config(path):
    from .jobs.identify import load
    return load(path)


COMMANDS = {
    "simulate": (_simulate, "simulate the config and write trajectory.csv, metrics.json, response.png"),
    "validate": (_validate, "RK4 and Euler against the closed form or a tight variable-step "
                            "reference over a ladder of dt: validation.csv/.json/.png"),
    "tune": (_tune, "tune model (and controller) parameters with IPOPT: result.json, "
                    "trajectory.csv, comparison.png"),
    "sweep": (_sweep, "sensitivity sweep over the [sweep] table: sweep.csv, sensitivity.csv, plots"),
    "control": (_control, "compare the [controllers.*] in closed loop: metrics.csv, "
                          "trajectories.csv, comparison.png"),
    "export": (_export, "write an MPC controller as dependency-free C with a test harness, "
                        "test vectors and the gcc command: main.c, osqp/, README.md; with "
                        "--fmu, FMI 2.0 co-simulation FMUs of the plant or a controller"),
    "frequency": (_frequency, "transmissibility of every output to the road and the actuators "
                              "from the state space: frequency_response.csv/.png"),
    "identify": (_identify, "estimate model parameters from a measured record: identified.json, "
                            "fit.csv, fit.png, params.toml"),
}
"""Command -> (adapter, help)."""

LOADERS = {"identify": _identify_config}
"""Commands whose config is not a vehicle config (default: :func:`susopt.load`)."""


class ProgressBar:
    """``progress(done, total)`` callback drawing one line on stderr: done/total,
    rate and ETA (redrawn at most 5 times a second; on a non-terminal only the
    final line, at :meth:`close`)."""

    def __init__(self, label: str, unit: str):
        self.label, self.unit = label, unit
        self.live = sys.stderr.isatty() or os.environ.get("SUSOPT_PROGRESS") == "1"
        self.done = self.total = self.first = None
        self.t0 = self.last = time.perf_counter()

    def __call__(self, done: int, total: int):
        if self.first is None:
            self.first, self.t0 = done, time.perf_counter()
        self.done, self.total = done, total
        now = time.perf_counter()
        if self.live and (now - self.last > 0.2 or done >= total):
            self.last = now
            print("\r" + self.line(), end="", file=sys.stderr, flush=True)

    def line(self) -> str:
        elapsed = time.perf_counter() - self.t0
        rate = (self.done - self.first) / elapsed if elapsed > 0 else 0.0
        frac = self.done / self.total if self.total else 1.0
        eta = (self.total - self.done) / rate if rate > 0 else None
        eta_text = time.strftime("%H:%M:%S", time.gmtime(eta)) if eta is not None else "--:--:--"
        return (f"{self.label} [{'#' * int(24 * frac):<24}] {100 * frac:5.1f}% {self.done:,}/{self.total:,} "
                f"{self.unit} {rate:,.0f}/s ETA {eta_text}")

    def close(self, finished: bool = True):
        """Print the final line; for a run that failed (not ``finished``) only end
        the live line, so that the error gets a line of its own."""
        if self.total is None:
            return
        if finished:
            print(("\r" if self.live else "") + self.line(), file=sys.stderr)
        elif self.live:
            print(file=sys.stderr)


EPILOG = """\
examples:
  susopt simulate configs/quarter_car.toml          # writes results/quarter_car/
  susopt validate configs/sdof.toml --out /tmp/v     # convergence orders of RK4 and Euler
  susopt tune configs/quarter_car.toml               # the tuned damper and spring

Configs are TOML in SI units; docs/configuration.md lists every key. Exit codes:
""" + "\n".join(f"  {code:>3}  {text}" for code, text in EXIT.items())


class _Usage(SusoptError):
    """A bad command line (argparse's message, shown as one line, exit 2)."""

    exit_code = 2


class _Parser(argparse.ArgumentParser):
    """argparse, whose errors are one safe line (``susopt: error: ...``), not a usage block."""

    def error(self, message):
        raise _Usage(f"{message} (see `{self.prog} --help`)")


def parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="susopt", description="Suspension design workbench: simulate, "
                                 "validate, tune, sweep and control CasADi vehicle models.",
                                 epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (_, text) in COMMANDS.items():
        cmd = sub.add_parser(name, help=text, description=text)
        cmd.add_argument("config", type=Path, help="TOML config file (see configs/)")
        cmd.add_argument("--out", type=Path, default=None,
                         help="output folder (default: results/<config stem>/)")
        if name == "export":
            cmd.add_argument("--controller", default=None,
                             help="name of the [controllers.NAME] to export (required without --fmu)")
            cmd.add_argument("--fmu", action="store_true",
                             help="write FMI 2.0 co-simulation FMUs: the plant, or with --controller the "
                                  "controller (NAME.fmu)")
        if name == "sweep":
            cmd.add_argument("--workers", type=int, default=None,
                             help="worker threads/processes on this machine (default: all cores)")
            cmd.add_argument("--scheduler", default=None,
                             help="address of a Dask distributed scheduler, e.g. tcp://127.0.0.1:8786")
    text = "rebuild report.html of an output folder from its files (nothing is recomputed)"
    cmd = sub.add_parser("report", help=text, description=text)
    cmd.add_argument("folder", type=Path, metavar="OUT_DIR", help="output folder of a susopt command")
    return ap


def _warning_line(message, category, filename, lineno, file=None, line=None):
    _err(f"susopt: warning: {printable(message, 1000)}")


def _report(out: Path) -> int:
    """``susopt report OUT_DIR``: rebuild the folder's report.html."""
    from .errors import OutputError
    from .output import folder, report
    if not out.is_dir():
        raise OutputError(f"{out}: no such folder")
    with folder.claim(out, f"susopt report {out}"):  # not while a run writes the folder
        _err(f"wrote {report.write(out)}")
    return 0


def _os_error(exc: OSError) -> str:
    """An OSError as what it is: the file, the system's words and the errno name
    (``/x/y.csv: No space left on device (ENOSPC)``)."""
    what = exc.strerror or str(exc) or type(exc).__name__
    code = f" ({errno.errorcode[exc.errno]})" if exc.errno in errno.errorcode else ""
    where = "" if exc.filename is None else f"{exc.filename}" + ("" if exc.filename2 is None
                                                                 else f" -> {exc.filename2}") + ": "
    return f"{where}{what}{code}"


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = parser().parse_args(argv)
    except _Usage as exc:
        _err(f"susopt: error: {exc}")
        return exc.exit_code
    warnings.showwarning = _warning_line  # one line per warning, no source excerpt
    os.environ.setdefault("MPLBACKEND", "Agg")  # headless: files only, no window
    adapter = COMMANDS[args.command][0] if args.command != "report" else None
    from .config import load
    from .output import folder
    from .output.report import recording
    try:
        if adapter is None:
            return _report(args.folder)
        with recording(args.config, ["susopt", *argv]):  # run.json: the config, the warnings, the wall time
            config = LOADERS.get(args.command, load)(args.config)
            out = args.out if args.out is not None else Path("results") / config.stem
            with folder.claim(out, f"susopt {args.command} {args.config}"):
                return adapter(config, out, args) or 0
    except SusoptError as exc:
        _err(f"susopt: {'solver failed' if exc.exit_code == 3 else 'error'}: {exc}")
        return exc.exit_code
    except ModuleNotFoundError as exc:
        if exc.name not in OPTIONAL:
            raise
        _err(f"susopt: error: this needs the optional package `{exc.name}`: pip install 'susopt[{OPTIONAL[exc.name]}]'")
        return 2
    except OSError as exc:  # e.g. the disk is full, a folder not readable, a scheduler not reachable
        _err(f"susopt: error: {type(exc).__name__}: {_os_error(exc)}")
        return 2
    except KeyboardInterrupt as exc:
        _err(f"susopt: interrupted{': ' + printable(exc) if str(exc) else ''}")
        return 130


if __name__ == "__main__":
    sys.exit(main())
