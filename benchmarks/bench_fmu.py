"""FMU speed: the plant FMU's doStep and the MPC FMU's step against the plain C export.

- Plant: the quarter-car FMU (``susopt export --fmu``), one communication step of
  1 ms (one RK4 step), called from a tiny C driver that loads the binary
  (``dlopen``) as any importer does and times 200,000 steps in a row (median
  of 5 batches): ``fmi2DoStep`` alone, and a master's whole step (set the three
  inputs, ``fmi2DoStep``, get two outputs). Also through FMPy's low-level API
  from Python (``FMU2Slave.doStep``: the cost a Python master pays per call).
  Target: under 2 µs per doStep.
- MPC: the quarter-car MPC of ``benchmarks/bench_mpc.py`` (horizon 30, 10 ms,
  full state, force limit, soft travel limit) and the controller kit's MPC
  (``configs/control_mpc_kit.toml``: Kalman filter on noisy sensors, one
  sample of delay, force and rate limits), each run on the test vectors of
  ``susopt export --controller`` by its C harness (built with the README's
  portable command, and natively for reference) and by its FMU through the C
  driver (set the measurement and preview, get the force, doStep), timed per
  step; their forces compared. Target: the FMU step within 1.5× the C
  export's (median of 5 interleaved runs of each).

    python benchmarks/bench_fmu.py [--out results/benchmarks]
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

import susopt
from susopt.jobs.export import export as c_export
from susopt.jobs.export.templates import gcc_command
from susopt.output import folder as io
from susopt.sim.compile import compiler

DRIVER = r"""/* Tiny FMI 2.0 co-simulation master: ./driver LIB GUID MODE ...
   loop N H IN... -- OUT...   N steps of H: doStep alone, then set IN + doStep + get OUT; ns per step
   vectors CSV H N_IN OUT     per row: set the first N_IN columns, get OUT, doStep; prints OUT, s per row */
#define _POSIX_C_SOURCE 199309L
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String m, ...) {
  (void)e; (void)c;
  fprintf(stderr, "%s [%d]: %s\n", n, s, m);
}

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

#define LOAD(name) name##TYPE* name = (name##TYPE*)dlsym(lib, #name)

int main(int argc, char** argv) {
  void* lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
  if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
  LOAD(fmi2Instantiate); LOAD(fmi2SetupExperiment); LOAD(fmi2EnterInitializationMode);
  LOAD(fmi2ExitInitializationMode); LOAD(fmi2SetReal); LOAD(fmi2GetReal); LOAD(fmi2DoStep);
  fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
  fmi2Component c = fmi2Instantiate("bench", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
  if (!c) return 2;
  fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
  fmi2EnterInitializationMode(c);
  fmi2ExitInitializationMode(c);
  if (!strcmp(argv[3], "loop")) {
    long n = atol(argv[4]), k;
    double h = atof(argv[5]), in[16], out[16], t0, t1, t2;
    fmi2ValueReference vin[16], vout[16];
    int nin = 0, nout = 0, i = 6;
    for (; strcmp(argv[i], "--"); i++) vin[nin++] = (fmi2ValueReference)atoi(argv[i]);
    for (i++; i < argc; i++) vout[nout++] = (fmi2ValueReference)atoi(argv[i]);
    for (i = 0; i < nin; i++) in[i] = 0.01;
    fmi2SetReal(c, vin, nin, in);
    t0 = now();
    for (k = 0; k < n; k++)
      if (fmi2DoStep(c, k * h, h, fmi2True) != fmi2OK) return 3;
    t1 = now();
    for (k = n; k < 2 * n; k++) {
      for (i = 0; i < nin; i++) in[i] = 0.01 * sin(1e-3 * k + i);
      fmi2SetReal(c, vin, nin, in);
      if (fmi2DoStep(c, k * h, h, fmi2True) != fmi2OK) return 3;
      fmi2GetReal(c, vout, nout, out);
    }
    t2 = now();
    printf("%.6g %.6g %.17g\n", 1e9 * (t1 - t0) / n, 1e9 * (t2 - t1) / n, out[0]);
    return 0;
  }
  {
    FILE* fh = fopen(argv[4], "r");
    double h = atof(argv[5]), values[512], out, t0;
    int nin = atoi(argv[6]), i, row;
    fmi2ValueReference vin[512], vout = (fmi2ValueReference)atoi(argv[7]);
    char line[65536], *p;
    for (i = 0; i < nin; i++) vin[i] = (fmi2ValueReference)i;
    if (!fh || !fgets(line, sizeof(line), fh)) return 2; /* header */
    for (row = 0; fgets(line, sizeof(line), fh); row++) {
      for (p = line, i = 0; i < nin; i++) values[i] = strtod(p, &p), p++;
      t0 = now();
      fmi2SetReal(c, vin, nin, values);
      fmi2GetReal(c, &vout, 1, &out);
      if (fmi2DoStep(c, row * h, h, fmi2True) > fmi2Warning) return 3;
      printf("%.17g %.9g\n", out, now() - t0);
    }
    return 0;
  }
}
"""

MPC = {"dt": 0.01, "horizon": 30, "force_limit": 2500.0, "travel_limit": 0.08, "soft_penalty": 1.0e5,
       "weights": {"body_acceleration": 1.0, "suspension_travel": 1.0e4, "tire_deflection": 1.0e5,
                   "force": 1.0e-6}}
"""The MPC of benchmarks/bench_mpc.py."""

QUARTER = {"name": "bench_quarter_car", "model": {"kind": "quarter_car"},
           "road": {"kind": "bump", "height": 0.05, "length": 2.0, "speed": 10.0, "start": 0.5},
           "simulation": {"t_end": 3.0, "dt": 0.001}, "controllers": {"mpc": MPC}}


def unpack(fmu: Path, folder: Path) -> tuple[Path, str, dict]:
    """(binary, GUID, name -> value reference) of an FMU unpacked into ``folder``."""
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    xml = (folder / "modelDescription.xml").read_text()
    guid = re.search(r'guid="([^"]+)"', xml).group(1)
    refs = {n: int(v) for n, v in re.findall(r'name="([^"]+)" valueReference="(\d+)"', xml)}
    return next(folder.glob("binaries/*/*")), guid, refs


def build_driver(folder: Path) -> Path:
    (folder / "driver.c").write_text(DRIVER)
    include = Path(susopt.jobs.export.fmu.__file__).parent / "include"
    subprocess.run([compiler(), "-O2", "-std=c99", f"-I{include}", "driver.c", "-o", "driver", "-ldl", "-lm"],
                   cwd=folder, check=True)
    return folder / "driver"


def plant(folder: Path, driver: Path) -> dict:
    """The quarter car's doStep of 1 ms: C driver (doStep alone; set + doStep + get) and FMPy."""
    config = susopt.load({k: v for k, v in QUARTER.items() if k != "controllers"})
    path = susopt.export(config, fmu=True).save(folder / "plant") / "bench_quarter_car.fmu"
    binary, guid, refs = unpack(path, folder / "plant_unpacked")
    ins = [str(refs[n]) for n in ("force", "road_height", "road_rate")]
    outs = [str(refs[n]) for n in ("body_displacement", "tire_force")]
    step, master = [], []
    for _ in range(5):
        line = subprocess.run([str(driver), str(binary), guid, "loop", "200000", "0.001", *ins, "--", *outs],
                              check=True, capture_output=True, text=True).stdout.split()
        step.append(float(line[0]))
        master.append(float(line[1]))
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmpy = []
    for batch in range(5):
        t0 = time.perf_counter()
        for k in range(batch * 20000, (batch + 1) * 20000):
            fmu.doStep(k * 1e-3, 1e-3)
        fmpy.append((time.perf_counter() - t0) / 20000 * 1e9)
    return {"c_driver_doStep_ns": float(np.median(step)), "c_driver_set_doStep_get_ns": float(np.median(master)),
            "fmpy_doStep_ns": float(np.median(fmpy)), "target_ns": 2000.0}


def mpc(config, name: str, folder: Path, driver: Path, runs: int = 5) -> dict:
    """One MPC: the C export's harness (portable and native builds) and the FMU on the same test vectors."""
    done = c_export(config, name)
    c_folder = done.save(folder / f"{name}_c")
    subprocess.run(done.build, shell=True, cwd=c_folder, check=True)
    native = c_folder / f"{name}_native"
    subprocess.run(gcc_command(native.name, ("-O3", "-march=native")), shell=True, cwd=c_folder, check=True)
    path = susopt.export(config, name, fmu=True).save(folder / f"{name}_fmu") / f"{name}.fmu"
    binary, guid, refs = unpack(path, folder / f"{name}_unpacked")
    n_in = len(done.vectors.columns) - 1
    vectors = c_folder / "inputs.csv"
    done.vectors.iloc[:, :n_in].to_csv(vectors, index=False)
    medians = {"c_export": [], "c_export_native": [], "fmu": []}
    printed = {}
    for _ in range(runs):  # interleaved, so that the machine's load hits all three alike
        for key, command in (("c_export", [f"./{name}", "test_vectors.csv", "timings.txt"]),
                             ("c_export_native", [f"./{native.name}", "test_vectors.csv", "timings.txt"])):
            printed[key] = subprocess.run(command, cwd=c_folder, check=True, capture_output=True, text=True).stdout
            medians[key].append(float(np.median(np.loadtxt(c_folder / "timings.txt"))))
        rows = subprocess.run([str(driver), str(binary), guid, "vectors", str(vectors), str(done.controller.dt),
                               str(n_in), str(refs["force"])], check=True, capture_output=True, text=True).stdout
        fmu = np.array([[float(v) for v in line.split()] for line in rows.splitlines()])
        medians["fmu"].append(float(np.median(fmu[:, 1])))
    delay = done.controller.delay
    c = np.array([float(v) for v in printed["c_export"].split()])
    applied = fmu[delay:, 0]  # the FMU outputs the force applied: the command sent `delay` samples earlier
    report = {key: 1e3 * float(np.median(v)) for key, v in medians.items()}  # ms
    report = {f"{key}_step_ms": value for key, value in report.items()}
    report["fmu_over_c_export"] = report["fmu_step_ms"] / report["c_export_step_ms"]
    report["max_relative_force_difference"] = float(np.abs(applied - c[:len(applied)]).max() / np.abs(c).max())
    report["steps"] = len(c)
    return report


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("results/benchmarks"))
    args = ap.parse_args(argv)
    if compiler() is None or shutil.which("gcc") is None:
        raise SystemExit("bench_fmu needs gcc")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        driver = build_driver(folder)
        report = {"plant_quarter_car_1ms": plant(folder, driver),
                  "mpc_quarter_car": mpc(susopt.load(QUARTER), "mpc", folder, driver),
                  "mpc_kit_kalman_delay": mpc(susopt.load("configs/control_mpc_kit.toml"), "mpc_kalman", folder,
                                              driver)}
    io.write_json(report, args.out / "bench_fmu.json")
    p = report["plant_quarter_car_1ms"]
    print("plant FMU, quarter car, doStep of 1 ms (one RK4 step):")
    print(f"  C driver: doStep {p['c_driver_doStep_ns']:.0f} ns, set 3 inputs + doStep + get 2 outputs "
          f"{p['c_driver_set_doStep_get_ns']:.0f} ns (target < 2000 ns)")
    print(f"  FMPy FMU2Slave.doStep from Python: {p['fmpy_doStep_ns']:.0f} ns")
    for key in ("mpc_quarter_car", "mpc_kit_kalman_delay"):
        m = report[key]
        print(f"{key} ({m['steps']} steps): C export {m['c_export_step_ms']:.4f} ms (-O2), native "
              f"{m['c_export_native_step_ms']:.4f} ms; FMU {m['fmu_step_ms']:.4f} ms = "
              f"{m['fmu_over_c_export']:.2f}x the C export (target < 1.5x); forces differ by "
              f"{m['max_relative_force_difference']:.2g} (relative)")
    print(f"wrote {args.out / 'bench_fmu.json'}")


if __name__ == "__main__":
    main()
