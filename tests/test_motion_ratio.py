"""Installation (motion) ratios against independent references: a constant
ratio is the same corner with its rates referred to the wheel by hand (k·MR²,
c·MR², tables x/MR and F·MR: quarter, half and full car, and the shipped
HMMWV corner); a ratio table against energy conservation of the undamped
corner (potential and ratio integrated by SciPy), the static equilibrium
solved by hand (brentq) and its linearisation (the wheel rate
MR'·F + MR²·F'); constant ratios tuned and swept; bad input."""

from __future__ import annotations

import copy
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

import susopt
from susopt.config import load

G = 9.81
CONFIGS = Path(__file__).resolve().parents[1] / "configs"
BUMP = {"kind": "bump", "height": 0.05, "length": 1.0, "speed": 10.0, "start": 0.2}
OUTPUTS = ("body_displacement", "wheel_displacement", "suspension_travel", "body_acceleration", "tire_load_ratio")


def _load(tables):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load(tables)


def _run(tables):
    config = _load(tables)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return config, config.simulation().run(config.params)


def _assert_same(traj, ref, names, tol):
    for name in names:
        scale = max(np.abs(ref.output(name)).max(), 1e-3)
        err = np.abs(traj.output(name) - ref.output(name)).max()
        assert err <= tol * scale, (name, err / scale)


# -- constant ratios on linear elements: the linear model with k·MR², c·MR² -----------------------
RATIOS = {"spring": 0.62, "damper": 0.71}


def _linear_tables(kind):
    """(tables with element-side rates and motion ratios, the same car with wheel rates)."""
    if kind == "quarter_car":
        base = {"model": {"kind": kind, "params": {"spring_stiffness": 42000.0, "damping": 2600.0}},
                "road": BUMP, "simulation": {"t_end": 1.5, "dt": 0.001}}
        prefixes = [""]
    else:
        text = (CONFIGS / f"{kind}.toml").read_text()
        import tomllib
        base = tomllib.loads(text)
        base["road"], base["simulation"] = BUMP, {"t_end": 1.5, "dt": 0.001}
        prefixes = ["front_", "rear_"]
    installed, wheel = copy.deepcopy(base), copy.deepcopy(base)
    params = base["model"].setdefault("params", {})
    model = _load(base).model
    for prefix in prefixes:
        for role, key in (("spring", "spring_stiffness"), ("damper", "damping")):
            name, ratio = f"{prefix}{key}", RATIOS[role] + (0.05 if prefix == "rear_" else 0.0)
            value = params.get(name, model.param(name).default)
            installed["model"]["params"][name] = value
            installed["model"]["params"][f"{prefix}{role}_motion_ratio"] = ratio
            wheel["model"]["params"][name] = value * ratio ** 2
    return installed, wheel


@pytest.mark.parametrize("kind", ["quarter_car", "half_car", "full_car"])
def test_constant_ratios_on_linear_elements_are_the_linear_model_with_k_mr2_c_mr2(kind):
    installed, wheel = _linear_tables(kind)
    config, traj = _run(installed)
    reference, ref = _run(wheel)
    assert not config.model.nonlinear and reference.model.statics is None  # the corner model; the linear car
    names = [n for n in reference.model.output_names if n in config.model.output_names
             and not n.startswith(("tire_force", "force"))]  # the corner reports the total tyre force
    assert {"body_displacement", "suspension_travel" + ("" if kind == "quarter_car" else "_front")} & set(names)
    _assert_same(traj, ref, names, 1e-12)
    ours = [(m.frequency_hz, m.damping_ratio) for m in config.model.modes(config.params)]
    theirs = [(m.frequency_hz, m.damping_ratio) for m in reference.model.modes(reference.params)]
    np.testing.assert_allclose(ours, theirs, rtol=1e-12)


def test_a_linear_ratio_may_also_be_given_on_the_element_table():
    installed, wheel = _linear_tables("quarter_car")
    params = installed["model"]["params"]
    installed["model"]["spring"] = {"kind": "linear", "motion_ratio": params.pop("spring_motion_ratio")}
    installed["model"]["damper"] = {"kind": "linear", "motion_ratio": params.pop("damper_motion_ratio")}
    config, traj = _run(installed)
    assert config.params["spring_motion_ratio"] == RATIOS["spring"]
    _assert_same(traj, _run(wheel)[1], OUTPUTS, 1e-12)


# -- constant ratios on tables: the tables referred to the wheel by hand ---------------------------
CORNER = {
    "model": {"kind": "quarter_car",
              "params": {"sprung_mass": 300.0, "unsprung_mass": 40.0, "tire_stiffness": 200000.0},
              "spring": {"kind": "table", "compression": [-0.05, 0.0, 0.03, 0.055],
                         "force": [2300.0, 4905.0, 6800.0, 9500.0]},
              "damper": {"kind": "table", "velocity": [-0.8, -0.07, 0.0, 0.07, 0.8],
                         "force": [-2400.0, -800.0, 0.0, 2200.0, 5100.0]},
              "bump_stop": {"compression": [0.012, 0.02, 0.035, 0.05], "force": [0.0, 700.0, 3500.0, 16000.0]},
              "rebound_stop": {"extension": [0.03, 0.045], "force": [0.0, 7000.0]},
              "tire": {"lift_off": True}},
    "road": {"kind": "bump", "height": 0.12, "length": 1.0, "speed": 8.0, "start": 0.2},
    "simulation": {"t_end": 1.5, "dt": 0.0005}}
TABLE_RATIOS = {"spring": 0.6, "damper": 0.55, "bump_stop": 0.6, "rebound_stop": 0.5}
AXES = {"spring": "compression", "damper": "velocity", "bump_stop": "compression", "rebound_stop": "extension"}


def _at_wheel(tables, ratios):
    """The element tables referred to the wheel: points x/MR, forces F·MR (damper velocities v/MR);
    asymmetric damper rates c·MR²."""
    out = copy.deepcopy(tables)
    for role, ratio in ratios.items():
        element = out["model"][role]
        del element["motion_ratio"]
        if element.get("kind") == "asymmetric":
            for key in ("rebound", "compression"):
                element[key] = element[key] * ratio ** 2
            continue
        element[AXES[role]] = [x / ratio for x in element[AXES[role]]]
        element["force"] = [f * ratio for f in element["force"]]
    return out


def test_constant_ratios_on_tables_are_the_tables_referred_to_the_wheel():
    installed = copy.deepcopy(CORNER)
    for role, ratio in TABLE_RATIOS.items():
        installed["model"][role]["motion_ratio"] = ratio
    installed["model"]["spring"]["force"] = [f / TABLE_RATIOS["spring"] for f in CORNER["model"]["spring"]["force"]]
    config, traj = _run(installed)
    reference, ref = _run(_at_wheel(installed, TABLE_RATIOS))
    assert ref.metrics()["max_bump_stop_force"] > 0 and ref.metrics()["tire_lift_off_time"] > 0
    assert (ref.output("rebound_stop_force") > 0).any()
    _assert_same(traj, ref, OUTPUTS, 1e-9)
    # element outputs are on the element's own side: forces / MR, damper velocity · MR
    for name, role in (("spring_force", "spring"), ("bump_stop_force", "bump_stop"),
                       ("rebound_stop_force", "rebound_stop"), ("damper_force", "damper")):
        _assert_same_values(traj.output(name) * TABLE_RATIOS[role], ref.output(name), 1e-9)
    _assert_same_values(traj.output("damper_velocity"), TABLE_RATIOS["damper"] * ref.output("damper_velocity"), 1e-9)
    ours, theirs = config.model.static_report, reference.model.static_report
    assert ours["wheel_compression"] == pytest.approx(theirs["wheel_compression"], abs=1e-14)
    assert ours["spring_compression"] == pytest.approx(TABLE_RATIOS["spring"] * theirs["wheel_compression"], abs=1e-14)
    for key in ("bump_stop_clearance", "rebound_stop_clearance"):
        assert ours[key] == pytest.approx(theirs[key], abs=1e-14)


def _assert_same_values(a, b, tol):
    assert np.abs(a - b).max() <= tol * max(np.abs(b).max(), 1.0)


def test_the_hmmwv_corner_given_at_the_strut_is_its_wheel_conversion():
    """The shipped HMMWV corner (strut-side tables, motion ratio 0.49245)
    equals the same tables referred to the wheel by hand."""
    import tomllib
    tables = tomllib.loads((CONFIGS / "hmmwv_front_corner.toml").read_text())
    ratios = {role: tables["model"][role]["motion_ratio"] for role in TABLE_RATIOS}
    assert set(ratios.values()) == {0.49245}
    config, traj = _run(tables)
    _, ref = _run(_at_wheel(tables, ratios))
    _assert_same(traj, ref, OUTPUTS, 1e-9)
    # the static design: the spring carries the corner at 0.0432 m (strut side), clear of both stops
    static = config.model.static_report
    assert static["spring_compression"] == pytest.approx(0.49245 * static["wheel_compression"], rel=1e-14)
    assert static["bump_stop_clearance"] == pytest.approx(0.189 / 0.49245 - static["wheel_compression"], rel=1e-12)
    assert static["rebound_stop_clearance"] == pytest.approx(static["wheel_compression"], rel=1e-12)
    assert static["rebound_stop_clearance"] > 0.08 and static["bump_stop_clearance"] > 0.29
    assert traj.metrics()["max_bump_stop_force"] == 0.0 and traj.output("rebound_stop_force").max() == 0.0


# -- a ratio table --------------------------------------------------------------------------------
TRAVEL = [-0.06, 0.0, 0.04, 0.09]
RATIO = [0.55, 0.6, 0.68, 0.8]
SPRING = ([-0.04, 0.0, 0.03, 0.06], [2000.0, 4000.0, 6000.0, 9500.0])


def _ratio(c):
    """The ratio table: np.interp, held at its end values."""
    return float(np.interp(c, TRAVEL, RATIO))


def _element_travel(c):
    """x_e(c) = ∫₀ᶜ MR(s) ds by adaptive quadrature."""
    return quad(_ratio, 0.0, c, points=[t for t in TRAVEL if min(0, c) < t < max(0, c)], epsabs=1e-14,
                epsrel=1e-13, limit=200)[0]


def _table(x, xs, ys):
    xs, ys = np.asarray(xs), np.asarray(ys)
    if x < xs[0]:
        return ys[0] + (ys[1] - ys[0]) / (xs[1] - xs[0]) * (x - xs[0])
    if x > xs[-1]:
        return ys[-1] + (ys[-1] - ys[-2]) / (xs[-1] - xs[-2]) * (x - xs[-1])
    return float(np.interp(x, xs, ys))


def _spring_energy(x):
    """∫₀ˣ F(y) dy of the spring table (its points and end-slope extensions)."""
    return quad(lambda y: _table(y, *SPRING), 0.0, x, points=[p for p in SPRING[0] if min(0, x) < p < max(0, x)],
                epsabs=1e-10, epsrel=1e-13, limit=200)[0]


def _ratio_corner(**extra):
    return {"model": {"kind": "quarter_car",
                      "params": {"sprung_mass": 420.0, "unsprung_mass": 45.0, "tire_stiffness": 230000.0,
                                 "tire_damping": 0.0, **extra.pop("params", {})},
                      "spring": {"kind": "table", "compression": SPRING[0], "force": SPRING[1],
                                 "motion_ratio": {"travel": TRAVEL, "ratio": RATIO}}, **extra},
            "road": {"kind": "step", "height": 0.0}, "simulation": {"t_end": 1.0, "dt": 0.0001}}


def _static_by_hand(weight):
    """The wheel compression where MR(c)·F(x_e(c)) carries the weight (brentq)."""
    return brentq(lambda c: _ratio(c) * _table(_element_travel(c), *SPRING) - weight, -0.1, 0.2, xtol=1e-15)


def test_static_equilibrium_of_a_ratio_table_by_hand():
    config = _load(_ratio_corner(params={"damping": 1000.0}))
    static = config.model.static_report
    c = _static_by_hand(420.0 * G)
    assert c > 0.04  # the static position lies on the ratio table's third segment
    assert static["wheel_compression"] == pytest.approx(c, abs=1e-12)
    assert static["spring_compression"] == pytest.approx(_element_travel(c), abs=1e-12)
    assert static["tire_load"] == pytest.approx(465.0 * G, rel=1e-14)


def _energy_drift(dt):
    """Largest change of the total energy of the undamped ratio-table corner
    in free vibration, relative to its largest kinetic energy."""
    tables = _ratio_corner(params={"damping": 0.0}, initial={"body_displacement": 0.08})
    tables["simulation"]["dt"] = dt
    config, traj = _run(tables)
    p = config.params
    zs = traj.output("body_displacement") + p["static.body_displacement"]
    zu = traj.output("wheel_displacement") + p["static.wheel_displacement"]
    vs, vu = traj.output("body_velocity"), traj.output("wheel_velocity")
    c = zu - zs
    assert c.max() > 0.09 and c.min() < 0.0  # the motion crosses every point of the ratio table
    k = np.arange(0, len(c), int(round(2e-3 / dt)))
    energy = (0.5 * 420.0 * vs[k] ** 2 + 0.5 * 45.0 * vu[k] ** 2 + G * (420.0 * zs[k] + 45.0 * zu[k])
              + 0.5 * 230000.0 * zu[k] ** 2 + np.array([_spring_energy(_element_travel(ci)) for ci in c[k]]))
    return np.abs(energy - energy[0]).max() / (0.5 * 420.0 * vs.max() ** 2)


def test_the_undamped_ratio_table_corner_conserves_its_energy():
    """Free vibration from a displaced body, no damping: kinetic + gravity +
    tyre + spring energy (the spring's potential at x_e(c), both integrated
    by SciPy) stays constant up to the integrator's error, which vanishes
    with dt (RK4, second order at the kinks: measured 1.7e-7 at 1e-4 s,
    1.3e-8 at 5e-5 s). The force transmission MR·F is what conserves it."""
    coarse, fine = _energy_drift(1e-4), _energy_drift(5e-5)
    assert fine < 3e-8 and coarse / fine > 3.0, (coarse, fine)


def test_linearisation_of_a_ratio_table_corner_uses_the_wheel_rate():
    """Modes and frequency response at the static position equal the linear
    corner with wheel rate MR'·F + MR²·F' and wheel damping MR²·c."""
    from susopt.analysis import frequency
    tables = _ratio_corner(params={"damping": 1800.0}, damper={"kind": "linear", "motion_ratio": {
        "travel": TRAVEL, "ratio": RATIO}})
    config = _load(tables)
    c = config.model.static_report["wheel_compression"]
    x = _element_travel(c)
    j = int(np.searchsorted(SPRING[0], x)) - 1  # the spring's own rate: the slope of its segment
    k = (SPRING[1][j + 1] - SPRING[1][j]) / (SPRING[0][j + 1] - SPRING[0][j])
    assert TRAVEL[2] < c < TRAVEL[3]
    slope = (RATIO[3] - RATIO[2]) / (TRAVEL[3] - TRAVEL[2])
    rate = slope * _table(x, *SPRING) + _ratio(c) ** 2 * k
    linear = _load({"model": {"kind": "quarter_car", "params": {
        "sprung_mass": 420.0, "unsprung_mass": 45.0, "tire_stiffness": 230000.0, "tire_damping": 0.0,
        "spring_stiffness": rate, "damping": 1800.0 * _ratio(c) ** 2}}, "road": {"kind": "step", "height": 0.0}})
    assert config.model.nonlinear  # the ratio table makes the wheel rate depend on travel
    ours = config.model.modes(config.params)
    theirs = linear.model.modes(linear.params)
    np.testing.assert_allclose([(m.frequency_hz, m.damping_ratio) for m in ours],
                               [(m.frequency_hz, m.damping_ratio) for m in theirs], rtol=1e-12)
    f = np.logspace(-1, 1.5, 40)
    a = frequency.response(config.model, config.params, f)
    b = frequency.response(linear.model, linear.params, f)
    for name in ("body_acceleration", "suspension_travel"):
        np.testing.assert_allclose(a(name, "road"), b(name, "road"), rtol=1e-12)


# -- tunable and sweepable ------------------------------------------------------------------------
@pytest.mark.filterwarnings("ignore::UserWarning")
def test_a_tuned_damper_ratio_is_the_tuned_wheel_damping_referred_to_the_damper():
    """min rms_acceleration with a travel limit: tuning damper_motion_ratio
    (damper 3000 N s/m on its own side) finds MR* with 3000·MR*² = the tuned
    wheel damping of the linear car."""
    installed, wheel = _linear_tables("quarter_car")
    installed["model"]["params"]["damping"] = 3000.0
    limit = {"max_suspension_travel": 0.04}
    ours = susopt.tune(_load(installed), spec={"objective": "rms_acceleration", "starts": 1, "samples": 5,
                                               "variables": {"damper_motion_ratio": [0.2, 1.2]}, "constraints": limit})
    theirs = susopt.tune(_load(wheel), spec={"objective": "rms_acceleration", "starts": 1, "samples": 5,
                                             "variables": {"damping": [120.0, 4320.0]}, "constraints": limit})
    assert ours.constraints["max_suspension_travel"]["satisfied"]
    assert 3000.0 * ours.variables["damper_motion_ratio"] ** 2 == pytest.approx(theirs.variables["damping"], rel=1e-6)
    assert ours.tuned["rms_acceleration"] == pytest.approx(theirs.tuned["rms_acceleration"], rel=1e-9)


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_a_sweep_of_table_ratios_equals_single_simulations(write_toml):
    """damper.motion_ratio and bump_stop.motion_ratio swept: every metric of
    the kernel equals a single simulation (contact forces exactly zero included)."""
    installed = copy.deepcopy(CORNER)
    for role, ratio in TABLE_RATIOS.items():
        installed["model"][role]["motion_ratio"] = ratio
    installed["model"]["spring"]["force"] = [f / 0.6 for f in CORNER["model"]["spring"]["force"]]
    installed["sweep"] = {"method": "grid", "variables": {"damper.motion_ratio": {"values": [0.4, 0.55, 0.7]},
                                                          "bump_stop.motion_ratio": {"values": [0.3, 0.6]}}}
    result = susopt.sweep(_load(installed))
    frame = result.to_frame()
    base = _load(installed)
    for _, row in frame.iterrows():
        values = {**base.params, "damper.motion_ratio": row["damper.motion_ratio"],
                  "bump_stop.motion_ratio": row["bump_stop.motion_ratio"]}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            single = base.simulation().run(values).metrics()
        for key in result.spec.metrics:
            np.testing.assert_allclose(row[key], single[key], rtol=1e-12, atol=0, err_msg=key)


# -- bad input ------------------------------------------------------------------------------------
BAD = [
    ("[model.damper]\nkind = \"asymmetric\"\nrebound = 3000.0\ncompression = 1000.0\nmotion_ratio = 0.0",
     "model.damper.motion_ratio", "> 0"),
    ("[model.spring]\nkind = \"table\"\ncompression = [-0.1, 0.1]\nforce = [1000.0, 5000.0]\n"
     "motion_ratio = { travel = [0.0, 0.0], ratio = [0.6, 0.7] }", "model.spring.motion_ratio.travel",
     "increase strictly"),
    ("[model.spring]\nkind = \"table\"\ncompression = [-0.1, 0.1]\nforce = [1000.0, 5000.0]\n"
     "motion_ratio = { travel = [0.0, 0.1], ratio = [0.6, -0.1] }", "model.spring.motion_ratio.ratio", "> 0"),
    ("[model.spring]\nkind = \"table\"\ncompression = [-0.1, 0.1]\nforce = [1000.0, 5000.0]\n"
     "motion_ratio = { travel = [0.0, 0.1], ratio = [0.6] }", "model.spring.motion_ratio.ratio", "one value per"),
    ("[model.spring]\nkind = \"table\"\ncompression = [-0.1, 0.1]\nforce = [1000.0, 5000.0]\n"
     "motion_ratio = { travel = [0.0, 0.1], ratio = [0.6, 0.7], slope = 1.0 }", "model.spring.motion_ratio.slope",
     "unknown key"),
    ("[model.params]\nspring_motion_ratio = 0.6\n[model.spring]\nkind = \"linear\"\nmotion_ratio = 0.6",
     "model.params.spring_motion_ratio", "both"),
    ("[model.params]\nspring_motion_ratio = -0.6", "model.params.spring_motion_ratio", "> 0"),
    ("[model.params]\nspring_motion_ratio = 0.6\n[model.spring]\nkind = \"table\"\ncompression = [-0.1, 0.1]\n"
     "force = [1000.0, 5000.0]", "model.params.spring_motion_ratio", "unknown key"),
]


@pytest.mark.parametrize("tables,key,problem", BAD)
def test_bad_motion_ratios_exit_2_naming_the_key(write_toml, run_cli, tables, key, problem):
    text = f"[model]\nkind = \"quarter_car\"\n{tables}\n[road]\nkind = \"bump\"\n"
    code, out, err = run_cli("simulate", write_toml(text))
    assert code == 2, err
    lines = [line for line in err.splitlines() if "error" in line]
    assert len(lines) == 1 and f": {key}:" in lines[0] and problem in lines[0], err
