"""Smoke subset: every command end to end through the CLI (``COMMANDS`` below
must list every command of ``susopt.cli``), on the shipped configs or small
ones: simulate, frequency, tune, sweep (grid and a tiny Sobol sweep for
scipy.stats.qmc / sobol_indices), control, validate (the exact exponential and
SciPy's DOP853 with events on a nonlinear corner), identify (the shipped
excerpt of a real MR damper record) and export (the MPC as C, built with gcc
and run on its test vectors).
Deselected by default (the other tests cover the same code at the installed
versions); run them with ``python -m pytest -m smoke``.

``.ci/run`` runs ``pytest -m smoke`` in a fresh venv holding exactly the
dependency floors declared in pyproject.toml, so these tests are what proves
the floors work: keep them fast and let them touch every third-party API the
package uses (CasADi codegen, OSQP, SciPy Riccati/qmc/Sobol, pandas, matplotlib).
"""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from susopt import cli

pytestmark = pytest.mark.smoke

CONFIGS = Path(__file__).resolve().parents[1] / "configs"

SOBOL = """
[model]
kind = "quarter_car"
[road]
kind = "bump"
[simulation]
t_end = 1.0
dt = 0.002
[sweep]
method = "sobol"
samples = 16
metrics = ["peak_displacement", "rms_acceleration"]
[sweep.variables]
damping = { min = 500.0, max = 3000.0 }
spring_stiffness = { min = 10000.0, max = 30000.0 }
"""


@pytest.mark.parametrize("command, config, files", [
    ("simulate", "quarter_car.toml", ["trajectory.csv", "metrics.json", "response.png"]),
    ("control", "control_quarter_car.toml", ["metrics.csv", "trajectories.csv", "comparison.png"]),
    ("sweep", "sweep_quarter_car.toml", ["sweep.csv", "sensitivity.csv", "sweep.json", "heatmap.png"]),
    ("frequency", "quarter_car.toml", ["frequency_response.csv", "frequency_response.png"]),
])
def test_command_on_shipped_config(run_cli, tmp_path, command, config, files):
    code, out, err = run_cli(command, CONFIGS / config)
    assert code == 0, err
    for name in files:
        assert (tmp_path / "out" / name).stat().st_size > 0, name


def test_tune_reaches_the_documented_optimum(run_cli, tmp_path):
    code, _, err = run_cli("tune", CONFIGS / "quarter_car.toml")
    assert code == 0, err
    for name in ["result.json", "trajectory.csv", "comparison.png"]:
        assert (tmp_path / "out" / name).stat().st_size > 0, name
    result = json.loads((tmp_path / "out" / "result.json").read_text())
    assert result["status"] == "optimal"
    # README and docs/guide/tune.md: 14319 N/m, 800 N s/m on the tyre-load limit, VDV 2.25 -> 1.91
    assert result["tuned"]["min_tire_load_ratio"] == pytest.approx(0.3, abs=1e-6)
    assert result["variables"]["spring_stiffness"] == pytest.approx(14319, rel=1e-3)
    assert result["variables"]["damping"] == pytest.approx(800, rel=1e-3)
    assert result["tuned"]["vdv_weighted_acceleration"] == pytest.approx(1.91, abs=5e-3)


def test_sobol_sweep(run_cli, write_toml, tmp_path):
    code, _, err = run_cli("sweep", write_toml(SOBOL))
    assert code == 0, err
    assert (tmp_path / "out" / "sobol.csv").stat().st_size > 0


COMMANDS = ("simulate", "frequency", "tune", "sweep", "control", "validate", "identify", "export")
"""Every command, each run by a test of this file."""

VALIDATE_LINEAR = """
[model]
kind = "quarter_car"
[road]
kind = "bump"
height = 0.05
start = 0.2
[simulation]
t_end = 1.0
dt = 0.001
"""

VALIDATE_CORNER = (CONFIGS / "bmw_e90_front_corner.toml").read_text().replace("t_end = 2.0", "t_end = 0.5")


def test_every_command_is_in_the_smoke_subset():
    assert set(COMMANDS) == set(cli.COMMANDS)


def test_validate_linear_against_the_exact_reference(run_cli, write_toml, tmp_path):
    code, _, err = run_cli("validate", write_toml(VALIDATE_LINEAR))
    assert code == 0, err
    result = json.loads((tmp_path / "out" / "validation.json").read_text())
    assert result["reference"].startswith("exact exponential") and result["reference_error"] < 1e-12
    assert abs(result["methods"]["rk4"]["observed_order"] - 4) <= 0.3
    assert (tmp_path / "out" / "validation.png").stat().st_size > 0


def test_validate_nonlinear_against_dop853(run_cli, write_toml, tmp_path):
    code, _, err = run_cli("validate", write_toml(VALIDATE_CORNER))
    assert code == 0, err
    result = json.loads((tmp_path / "out" / "validation.json").read_text())
    assert result["reference"].startswith("DOP853") and result["reference_error"] < 1e-10
    assert set(result["methods"]) == {"rk4", "euler"}


def test_identify_on_the_real_excerpt(run_cli, write_toml, tmp_path):
    text = (CONFIGS / "identify_bingham.toml").read_text().replace(
        '"../tests/data/', f'"{Path(__file__).parent / "data"}/').replace("window = [0.0, 1.5]", "window = [0.0, 1.0]")
    code, _, err = run_cli("identify", write_toml(text))
    assert code == 0, err
    doc = json.loads((tmp_path / "out" / "identified.json").read_text())
    assert doc["status"] == "optimal"
    for name in ["fit.csv", "validation.csv", "fit.png", "params.toml"]:
        assert (tmp_path / "out" / name).stat().st_size > 0, name


EXPORT = """
[model]
kind = "quarter_car"
[road]
kind = "bump"
height = 0.05
start = 0.1
[simulation]
t_end = 0.4
dt = 0.001
[controllers.mpc]
horizon = 20
[controllers.mpc.constraints]
force = 2000.0
"""


def test_export_builds_with_gcc_and_reproduces_python(run_cli, write_toml, tmp_path, gcc):
    code, _, err = run_cli("export", write_toml(EXPORT), "--controller", "mpc")
    assert code == 0, err
    folder = tmp_path / "out"
    command = re.search(r"^    (gcc .*)$", (folder / "README.md").read_text(), re.M).group(1)
    subprocess.run(command, shell=True, cwd=folder, check=True, capture_output=True)
    run = subprocess.run(["./mpc", "test_vectors.csv"], cwd=folder, check=True, capture_output=True, text=True)
    c = np.array([float(v) for v in run.stdout.split()])
    python = pd.read_csv(folder / "test_vectors.csv")["force"].to_numpy()
    assert len(c) == len(python) > 0 and np.abs(python).max() > 100
    assert np.all(np.abs(c - python) <= 1e-6 * np.abs(python) + 1e-9)
