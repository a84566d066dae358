"""susopt.tune as a Python API (config object, path, dict spec; nothing written
until ``save``) and the input hardening of ``[tune]`` (box stability, search
budget): one line, exit 2, naming the key, before any computation."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

import susopt
from susopt import tuning

BASE = open("configs/quarter_car.toml").read().split("[tune]")[0]
SMALL = {"objective": "peak_displacement", "variables": {"damping": [500.0, 4000.0]}, "samples": 5,
         "starts": 1, "constraints": {"max_suspension_travel": 0.06}}


@pytest.fixture(scope="module")
def result():
    config = susopt.load("configs/quarter_car.toml")
    return susopt.tune(config, spec=SMALL)


def test_path_and_config_agree(result, tmp_path):
    """A path and a loaded config give the same design; nothing is written
    until ``save``, which writes exactly the CLI's files."""
    path = tmp_path / "qc.toml"
    path.write_text(BASE + "[tune]\nobjective = \"peak_displacement\"\nsamples = 5\nstarts = 1\n"
                    "[tune.variables]\ndamping = [500.0, 4000.0]\n[tune.constraints]\nmax_suspension_travel = 0.06\n")
    again = susopt.tune(path)
    assert again.variables == pytest.approx(result.variables, rel=1e-9)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["qc.toml"]
    out = result.save(tmp_path / "out")
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["comparison.png", "result.json",
                                                                                 "trajectory.csv"]
    saved = json.loads((out / "result.json").read_text())
    assert saved["units"]["damping"] == "N s/m" and saved["units"]["peak_displacement"] == "m"
    assert saved["units"]["objective"] == "m"


def test_frame_and_figures(result):
    frame = result.to_frame()
    assert {"t", "baseline_body_displacement", "tuned_body_displacement"} <= set(frame)
    assert np.abs(frame["tuned_body_displacement"]).max() == result.tuned["peak_displacement"]
    figures = result.plot()
    assert list(figures) == ["comparison"]
    fig = figures["comparison"]
    assert "objective" in fig.axes[0].get_title() and "limit" in fig.axes[0].get_title()
    travel = [ax for ax in fig.axes if ax.get_ylabel().startswith("suspension travel")][0]
    assert any(line.get_label().startswith("limit") for line in travel.lines)


def test_dict_spec_parsed_against_the_simulation():
    """No config: the spec is validated against the simulation's model."""
    config = susopt.load("configs/quarter_car.toml")
    with pytest.raises(susopt.ConfigError, match="tune.variables.dampng"):
        susopt.tune(simulation=config.simulation(), params=config.params,
                    spec={"objective": "peak_displacement", "variables": {"dampng": [1.0, 2.0]}})


@pytest.mark.parametrize("tune_text, key, message", [
    ('[tune.variables]\ntire_stiffness = [150000.0, 1.0e9]', "tune.variables.tire_stiffness",
     "tire_stiffness = 1e+09 N/m RK4 is unstable at dt = 0.001 s (stability limit"),
    ('[tune.variables]\nsprung_mass = [100.0, 1.0e300]', "tune.variables.sprung_mass",
     "physically plausible"),
    ('[tune.variables]\ndamping = [300.0, inf]', "tune.variables.damping", "finite"),
    ('samples = 100000\n[tune.variables]\ndamping = [300.0, 6000.0]', "tune.samples",
     "beyond the search budget"),
])
def test_box_and_budget_refused_before_work(write_toml, run_cli, tune_text, key, message):
    t0 = time.perf_counter()
    code, out, err = run_cli("tune", write_toml(BASE + '[tune]\nobjective = "peak_displacement"\n' + tune_text + "\n"))
    assert code == 2
    assert key in err and message in err
    assert len(err.strip().splitlines()) == 1 and not out
    assert time.perf_counter() - t0 < 10


def test_box_points_cover_corners():
    pts = tuning.box_points(3)
    corners = {tuple(p) for p in pts if set(p) <= {0.0, 1.0}}
    assert len(corners) == 8 and len(pts) == 8 + tuning.BOX_INTERIOR
