"""Smoke subset: every main command end to end through the CLI on the shipped
configs (plus a tiny Sobol sweep for scipy.stats.qmc / sobol_indices).
Deselected by default (the other tests cover the same code at the installed
versions); run them with ``python -m pytest -m smoke``.

``.ci/run`` runs ``pytest -m smoke`` in a fresh venv holding exactly the
dependency floors declared in pyproject.toml, so these tests are what proves
the floors work: keep them fast and let them touch every third-party API the
package uses (CasADi codegen, OSQP, SciPy Riccati/qmc/Sobol, pandas, matplotlib).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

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
    assert result["tuned"]["max_suspension_travel"] == pytest.approx(0.040, abs=2e-4)


def test_sobol_sweep(run_cli, write_toml, tmp_path):
    code, _, err = run_cli("sweep", write_toml(SOBOL))
    assert code == 0, err
    assert (tmp_path / "out" / "sobol.csv").stat().st_size > 0
