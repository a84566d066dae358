"""What the force elements report: contact forces exactly 0.0 out of contact
(and the plots shading contact only where the force is positive), one
warning line per element table a run leaves (simulate, control, the tuned
design, a sweep's count), each stop's clearance at rest and a warning when a
stop carries load at rest. References: the trajectory's own coordinates
against the tables' points, single simulations for the sweep, the static
equilibrium solved by hand (brentq)."""

from __future__ import annotations

import copy
import json
import re
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

import susopt
from susopt.config import load
from susopt.models import elements

G = 9.81
CONFIGS = Path(__file__).resolve().parents[1] / "configs"
WARNING = re.compile(r"^susopt: warning: (.*)$", re.M)


def _tables(name):
    return tomllib.loads((CONFIGS / f"{name}.toml").read_text())


def _run(config):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        config = load(config)
        return config, config.simulation().run(config.params)


# -- contact forces exactly zero --------------------------------------------------------------------
@pytest.mark.parametrize("name", ["bmw_e90_front_corner", "hmmwv_front_corner"])
def test_contact_forces_are_exactly_zero_out_of_contact(name):
    """Stop forces are 0.0 (not round-off) wherever the stop's coordinate is
    short of its first point, positive past it; the lift-off tyre is 0.0
    exactly while the wheel is in the air."""
    config, traj = _run(CONFIGS / f"{name}.toml")
    static = config.model.static_report
    group = config.model.groups[""]
    compression = static["wheel_compression"] - traj.output("suspension_travel")  # from the design position
    ratio = {r: config.params.get(f"{r}.motion_ratio", 1.0) for r in ("bump_stop", "rebound_stop")}
    for role, coordinate in (("bump_stop", ratio["bump_stop"] * compression),
                             ("rebound_stop", -ratio["rebound_stop"] * compression)):
        force = traj.output(f"{role}_force")
        first = group.elements[role].curve.x[0]
        away = coordinate < first - 1e-12
        assert np.all(force[away] == 0.0) and np.all(force >= 0.0)
        assert np.all(force[coordinate > first + 1e-12] > 0.0)
    tire = traj.output("tire_force")
    assert tire.min() == 0.0 and traj.metrics()["tire_lift_off_time"] == pytest.approx(config.dt * (tire == 0).sum())
    if name == "hmmwv_front_corner":  # never reaches a stop on this bump
        assert traj.metrics()["max_bump_stop_force"] == 0.0 and traj.output("rebound_stop_force").max() == 0.0


def test_the_sweep_kernel_gives_the_same_exact_zeros():
    """The vector-C kernel evaluates the same zero branch: a stop never
    reached gives max_bump_stop_force 0.0 in the sweep, as in a single run."""
    tables = _tables("hmmwv_front_corner")
    tables["sweep"] = {"method": "grid", "metrics": ["max_bump_stop_force", "max_suspension_travel"],
                       "variables": {"sprung_mass": {"values": [480.0, 521.63]}}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        frame = susopt.sweep(tables).to_frame()
    assert frame["max_bump_stop_force"].tolist() == [0.0, 0.0]
    _, traj = _run(_tables("hmmwv_front_corner"))
    assert frame["max_suspension_travel"].iloc[1] == pytest.approx(traj.metrics()["max_suspension_travel"], rel=1e-12)


@pytest.mark.parametrize("name", ["bmw_e90_front_corner", "hmmwv_front_corner"])
def test_plots_shade_bump_stop_contact_only_where_the_force_is_positive(name):
    from susopt.output import plots
    config, traj = _run(CONFIGS / f"{name}.toml")
    fig = plots.response({name: traj})
    ax = fig.axes[0]
    spans = [p for p in ax.patches if p.get_label() == "bump-stop contact" or
             np.allclose(p.get_facecolor()[:3], (1.0, 0.498, 0.055), atol=0.01)]
    on = traj.output("bump_stop_force") > 0
    intervals = int(np.count_nonzero(np.diff(np.concatenate([[0], on.astype(int), [0]])) == 1))
    assert len(spans) == intervals
    assert (intervals > 0) == (name == "bmw_e90_front_corner")
    import matplotlib.pyplot as plt
    plt.close(fig)


# -- table range ----------------------------------------------------------------------------------
def test_simulate_warns_once_per_table_left_with_how_far(run_cli, tmp_path):
    """The BMW damper table ends at ±1.5 m/s; the run's damper velocity (its
    own output) reaches beyond both ends: one line saying so. Its two-point
    spring and stop tables are straight lines (no line)."""
    code, out, err = run_cli("simulate", CONFIGS / "bmw_e90_front_corner.toml")
    assert code == 0, err
    frame = np.genfromtxt(tmp_path / "out" / "trajectory.csv", delimiter=",", names=True)
    v = frame["damper_velocity"]
    expected = (f"damper table spans -1.5 to 1.5 m/s; this run reached {v.min():.3g} and {v.max():.3g} m/s "
                "(extended with the end slopes)")
    assert expected.startswith("damper table spans -1.5 to 1.5 m/s; this run reached -3.9 and 4.6 m/s")
    lines = [w for w in WARNING.findall(err) if "table" in w]
    assert lines == [expected], err
    report = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert report["max_table_excess"] == pytest.approx((v.max() - 1.5) / 3.0, rel=1e-12)


CORNER = {
    "model": {"kind": "quarter_car",
              "params": {"sprung_mass": 300.0, "unsprung_mass": 40.0, "tire_stiffness": 200000.0},
              "spring": {"kind": "table", "compression": [-0.1, 0.0, 0.03, 0.1],
                         "force": [1700.0, 2943.0, 4100.0, 7800.0]},
              "damper": {"kind": "table", "velocity": [-3.0, -0.1, 0.0, 0.1, 1.5],
                         "force": [-3000.0, -400.0, 0.0, 900.0, 4000.0]}},
    "road": {"kind": "bump", "height": 0.06, "length": 1.0, "speed": 8.0, "start": 0.1},
    "simulation": {"t_end": 0.8, "dt": 0.001}}


def _lines(record):
    return [str(w.message) for w in record if issubclass(w.category, susopt.AccuracyWarning) and "table" in
            str(w.message)]


def test_a_one_sided_exit_and_a_motion_ratio_table_exit():
    """Leaving only the rebound end says "ends at"; a motion-ratio table is
    read against the wheel's compression from the design position."""
    tables = copy.deepcopy(CORNER)
    tables["model"]["damper"]["motion_ratio"] = {"travel": [-0.01, 0.01], "ratio": [0.9, 1.0]}
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        susopt.simulate(tables)
    config, traj = _run(tables)
    v = traj.output("damper_velocity")
    c = config.model.static_report["wheel_compression"] - traj.output("suspension_travel")
    assert v.min() > -3.0 and v.max() > 1.5
    assert _lines(record) == [
        f"damper table ends at 1.5 m/s; this run reached {v.max():.3g} m/s (extended with its end slope)",
        f"damper motion-ratio table spans -0.01 to 0.01 m of wheel travel; this run reached {c.min():.3g} and "
        f"{c.max():.3g} m of wheel travel (extended with the end slopes)"]


def test_control_and_the_tuned_design_warn_per_run():
    tables = copy.deepcopy(CORNER)
    tables["controllers"] = {"passive": {}}
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        susopt.control(tables)
    assert [line.split(":")[0] for line in _lines(record)] == ["passive"]
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        result = susopt.tune(load(tables), spec={"objective": "rms_acceleration", "starts": 1, "samples": 3,
                                                 "variables": {"damper.rebound_scale": [0.5, 2.0]}})
    config = load(tables)
    tuned = config.simulation().run({**config.params, **result.variables})
    assert _lines(record) == [f"tuned design: {line}" for line in elements.left_tables(config.model, tuned.output)]
    assert _lines(record)


def test_a_sweep_counts_the_designs_that_left_a_table():
    """One line for the whole sweep; the count equals the single simulations that left a table."""
    tables = copy.deepcopy(CORNER)
    tables["sweep"] = {"method": "grid", "metrics": ["rms_acceleration"],
                       "variables": {"damper.rebound_scale": {"values": [0.2, 1.0, 3.0]},
                                     "damper.compression_scale": {"values": [0.5, 2.0]}}}
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        result = susopt.sweep(tables)
    assert "max_table_excess" in result.spec.metrics  # recorded for the count
    config = load(tables)
    left = 0
    for _, row in result.to_frame().iterrows():
        design = {**config.params, "damper.rebound_scale": row["damper.rebound_scale"],
                  "damper.compression_scale": row["damper.compression_scale"]}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            traj = config.simulation().run(design)
        left += bool(elements.left_tables(config.model, traj.output))
        assert row["max_table_excess"] == pytest.approx(traj.metrics()["max_table_excess"], rel=1e-12, abs=0)
    assert 0 < left < 6
    assert _lines(record) == [f"{left} of 6 designs left an element table (max_table_excess > 0: beyond a "
                              "table's points its end slopes extend it); simulate one to see which table and how far"]


# -- static clearances ------------------------------------------------------------------------------
CHRONO_REBOUND = [-0.039, -0.037, -0.035, -0.033, -0.031, -0.029, -0.019, -0.009, 0.001, 0.011, 0.021]
"""The HMMWV rebound stop where Chrono engages it: spring length 0.30 m (its extension from the free length 0.339 m)."""


def _hmmwv(sprung_mass=None, chrono_rebound=False):
    tables = _tables("hmmwv_front_corner")
    if chrono_rebound:
        tables["model"]["rebound_stop"]["extension"] = CHRONO_REBOUND
    if sprung_mass:
        tables["model"]["params"]["sprung_mass"] = sprung_mass
    return tables


def _spring(tables):
    s = tables["model"]["spring"]
    return lambda x: np.interp(x, s["compression"], s["force"])


def test_static_clearances_of_the_hmmwv_by_hand(run_cli, tmp_path, write_toml):
    """The spring alone carries the corner: MR·F(x) = W (brentq); the stops
    begin at spring compression 0.189 m and extension 0 (0.039 m in Chrono's
    design, which sits 8.5 mm of wheel travel from it, without load)."""
    mr, weight = 0.49245, 521.63 * G
    for chrono, first in ((False, 0.0), (True, -0.039)):
        tables = _hmmwv(chrono_rebound=chrono)
        x = brentq(lambda x: mr * _spring(tables)(x) - weight, 0.0, 0.1, xtol=1e-16)
        path = write_toml(_toml(tables), name="chrono" if chrono else "fixed")
        code, out, err = run_cli("simulate", path)
        assert code == 0, err
        static = json.loads((tmp_path / "out" / "metrics.json").read_text())["static"]
        assert static["spring_compression"] == pytest.approx(x, abs=1e-13)
        assert static["wheel_compression"] == pytest.approx(x / mr, abs=1e-12)
        assert static["bump_stop_clearance"] == pytest.approx((0.189 - x) / mr, abs=1e-12)
        assert static["rebound_stop_clearance"] == pytest.approx((x + first) / mr, abs=1e-12)
        assert "at rest" not in err
    assert static["rebound_stop_clearance"] == pytest.approx(0.0085, abs=5e-5)  # Chrono's: 8.5 mm


def _toml(tables) -> str:
    """A TOML text of nested tables of numbers, strings, booleans and lists (what the configs hold)."""
    def value(v):
        return json.dumps(v) if not isinstance(v, bool) else str(v).lower()

    lines = []

    def walk(prefix, table):
        scalars = {k: v for k, v in table.items() if not isinstance(v, dict)}
        if prefix:
            lines.append(f"[{prefix}]")
        lines.extend(f"{k} = {value(v)}" for k, v in scalars.items())
        for k, v in table.items():
            if isinstance(v, dict):
                walk(f"{prefix}.{k}" if prefix else k, v)

    walk("", tables)
    return "\n".join(lines) + "\n"


def test_a_stop_carrying_load_at_rest_warns_once(run_cli, tmp_path, write_toml):
    """A lighter body on Chrono's rebound stop position: the static position
    lies inside the rebound stop, which then carries F(x) − W/MR at rest."""
    mr, weight = 0.49245, 380.0 * G
    tables = _hmmwv(sprung_mass=380.0, chrono_rebound=True)
    code, out, err = run_cli("simulate", write_toml(_toml(tables)))
    assert code == 0, err
    static = json.loads((tmp_path / "out" / "metrics.json").read_text())["static"]
    x = static["spring_compression"]
    stop = _spring(tables)(x) - weight / mr  # the rebound stop takes the spring's excess at rest
    curve = tables["model"]["rebound_stop"]
    assert stop == pytest.approx(np.interp(-x, curve["extension"], curve["force"]), rel=1e-9)
    assert static["rebound_stop_clearance"] == pytest.approx((x - 0.039) / mr, abs=1e-12) and x < 0.039
    lines = [w for w in WARNING.findall(err) if "at rest" in w]
    assert lines == [f"the rebound stop carries {stop:.4g} N at rest (the static position is "
                     f"{-1e3 * static['rebound_stop_clearance']:.3g} mm of wheel travel into it): move it "
                     "(model.rebound_stop.extension or rebound_stop.clearance_shift) or change the spring"], err
    with pytest.warns(susopt.PhysicsWarning, match="carries"):
        load(write_toml(_toml(tables), name="again"))


def test_half_car_clearances_are_per_corner(write_toml):
    text = """
        [model]
        kind = "half_car"
        [model.front_bump_stop]
        compression = [0.03, 0.05]
        force = [0.0, 2000.0]
        [model.rear_rebound_stop]
        extension = [0.04, 0.06]
        force = [0.0, 3000.0]
        motion_ratio = 0.8
        [road]
        kind = "step"
        height = 0.0
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        static = load(write_toml(text)).model.static_report
    assert static["bump_stop_clearance"] == {"front": pytest.approx(0.03, abs=1e-15)}
    assert static["rebound_stop_clearance"] == {"rear": pytest.approx(0.04 / 0.8, abs=1e-15)}
    assert set(static["wheel_compression"]) == {"front", "rear"}
