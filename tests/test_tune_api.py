"""susopt.tune as a Python API (config object, path, dict spec; nothing written
until ``save``) and the input hardening of ``[tune]`` (box stability, search
budget): one line, exit 2, naming the key, before any computation."""

from __future__ import annotations

import json

import numpy as np
import pytest

import susopt
from susopt.jobs.tune import spec as tune_spec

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
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["comparison.png", "report.html",
                                                                                 "result.json", "run.json",
                                                                                 "trajectory.csv", "tuned.toml"]
    saved = json.loads((out / "result.json").read_text())
    assert saved["units"]["damping"] == "N s/m" and saved["units"]["peak_displacement"] == "m"
    assert saved["units"]["objective"] == "m"


def test_frame_and_figures(result):
    frame = result.to_frame()
    assert {"t", "baseline.body_displacement", "tuned.body_displacement"} <= set(frame)
    assert np.abs(frame["tuned.body_displacement"]).max() == result.tuned["peak_displacement"]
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
def test_box_and_budget_refused_before_work(write_toml, run_cli, monkeypatch, tune_text, key, message):
    def no_work(*args, **kwargs):
        raise AssertionError("the tune started simulating")

    monkeypatch.setattr(susopt.Simulation, "run", no_work)
    code, out, err = run_cli("tune", write_toml(BASE + '[tune]\nobjective = "peak_displacement"\n' + tune_text + "\n"))
    assert code == 2
    assert key in err and message in err
    assert len(err.strip().splitlines()) == 1 and not out


def test_box_points_cover_corners():
    pts = tune_spec.box_points(3)
    corners = {tuple(p) for p in pts if set(p) <= {0.0, 1.0}}
    assert len(corners) == 8 and len(pts) == 8 + tune_spec.BOX_INTERIOR


def test_road_height_sensitivity_matches_finite_differences():
    """With the road height a design variable (the road input is linear in it),
    the sensitivity rollout's Jacobian and Hessian agree with central
    differences of plain runs on the scaled road."""
    import dataclasses

    from susopt.jobs.tune.nlp import road_input
    from susopt.sim.sensitivity import sensitivity_rollout
    config = susopt.load("configs/quarter_car.toml")
    sim = susopt.Simulation(config.model, config.excitation, t_end=1.0, dt=1e-3)
    model, row = sim.model, [sim.model.output_index("body_displacement")]
    D = np.zeros((model.p.numel(), 2))
    D[model.param_names.index("damping"), 0] = 5.7e3
    unit = road_input(sim, {"height": 1.0}, config.params)
    nw, n, span = model.w.numel(), sim.n_steps, 0.06
    RW, RG = np.zeros((3 * nw, 2 * n)), np.zeros((nw, 2 * (n + 1)))
    RW[:, 1::2], RG[:, 1::2] = span * unit, span * np.hstack([unit[:nw], unit[2 * nw:, -1:]])
    F = sensitivity_rollout(model, n, 2, row, road=True)
    p = model.param_vector({**config.params, "damping": 1500.0})
    h0 = 0.03
    Y, JY, HY = (np.array(a) for a in F(model.initial_state, np.zeros((1, n)), h0 * unit, p, D, sim.dt, RW, RG))

    def y(c, h):
        run = dataclasses.replace(config.excitation, height=h)
        return susopt.Simulation(model, run, t_end=1.0, dt=1e-3).run({**config.params, "damping": c}).Y[row]

    assert np.abs(Y - y(1500.0, h0)).max() <= 1e-15
    e = 1e-4
    fd = (y(1500.0, h0 + e * span) - y(1500.0, h0 - e * span)) / (2 * e)
    assert np.abs(JY[1] - fd).max() <= 1e-6 * np.abs(fd).max()
    fd2 = (y(1500.0 + e * 5.7e3, h0 + e * span) - y(1500.0 + e * 5.7e3, h0 - e * span)
           - y(1500.0 - e * 5.7e3, h0 + e * span) + y(1500.0 - e * 5.7e3, h0 - e * span)) / (4 * e * e)
    assert np.abs(HY[1] - fd2).max() <= 1e-5 * np.abs(fd2).max()  # row i + n_o (a + n_z b), a = 1, b = 0
    assert np.abs(HY[3]).max() == 0.0  # linear in the height: no second derivative


def test_road_height_tune_reaches_the_fixed_height_optimum():
    """Peak displacement over damping and road height: the lowest height,
    with the damping of a tune at that fixed height."""
    import dataclasses
    config = susopt.load("configs/quarter_car.toml")
    box = {"damping": [300.0, 6000.0]}
    spec = {"objective": "peak_displacement", "samples": 16, "starts": 2}
    both = susopt.tune(config, spec={**spec, "variables": {**box, "road.height": [0.02, 0.08]}})
    low = susopt.Simulation(config.model, dataclasses.replace(config.excitation, height=0.02), config.t_end, config.dt)
    fixed = susopt.tune(simulation=low, params=config.params, spec={**spec, "variables": box})
    assert both.status == "optimal" and both.variables["road.height"] == pytest.approx(0.02, abs=1e-9)
    assert both.tuned["peak_displacement"] == pytest.approx(fixed.tuned["peak_displacement"], rel=1e-7)
    assert both.units["road.height"] == "m"


@pytest.mark.parametrize("variables, key, message", [
    ('"road.speed" = [5.0, 20.0]', "tune.variables.road.speed", "no exact derivative"),
    ('road.length = [1.0, 3.0]', "tune.variables.road.length", "no exact derivative"),
    ('"road.height" = [0.01, 5.0]', "tune.variables.road.height", "bound 5.0"),
])
def test_road_variables_refused(write_toml, run_cli, variables, key, message):
    code, _, err = run_cli("tune", write_toml(BASE + '[tune]\nobjective = "peak_displacement"\n[tune.variables]\n'
                                              + variables + "\n"))
    assert code == 2 and key in err and message in err, err
    assert len(err.strip().splitlines()) == 1
