"""Nonlinear force elements against an independent reference (numpy
Newton–Euler equations, scipy root and solve_ivp with kink events:
``tests/nonlinear_reference.py``), the linear limit, sign conventions,
static equilibrium, lift-off, bump stops, linearisation and bad input."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from nonlinear_reference import Corner, Vehicle, table
from scipy.optimize import brentq

from susopt.config import load
from susopt.models import build

G = 9.81
# a passenger-car corner: progressive spring with preload, digressive asymmetric damper,
# jounce bumper after 20 mm; values in the range of published corners (test data only)
SPRING = ([-0.08, 0.0, 0.05, 0.09], [1400.0, 2943.0, 4100.0, 5600.0])
DAMPER = ([-1.0, -0.1, 0.0, 0.1, 1.0], [-1500.0, -500.0, 0.0, 1400.0, 3200.0])
BUMP = ([0.02, 0.035, 0.05, 0.07], [0.0, 400.0, 2000.0, 9000.0])

QUARTER = f"""
[model]
kind = "quarter_car"
[model.params]
sprung_mass = 300.0
unsprung_mass = 40.0
tire_stiffness = 200000.0
[model.spring]
kind = "table"
compression = {SPRING[0]}
force = {SPRING[1]}
[model.damper]
kind = "table"
velocity = {DAMPER[0]}
force = {DAMPER[1]}
[model.bump_stop]
compression = {BUMP[0]}
force = {BUMP[1]}
[model.tire]
lift_off = true
[road]
kind = "bump"
height = 0.12
length = 1.0
speed = 8.0
start = 0.2
[simulation]
t_end = 1.5
dt = 0.00025
"""


def _f(points):
    return lambda x: table(x, *points)


def _stop(points):
    return lambda x: table(x, *points, floor=True)


def _bump_road(h, length, speed, start, lags):
    def road(t):
        out = []
        for lag in lags:
            s = t - start - lag
            inside = 0 <= s <= length / speed
            w = 2 * np.pi * speed / length
            out += [h / 2 * (1 - np.cos(w * s)) if inside else 0.0,
                    h / 2 * w * np.sin(w * s) if inside else 0.0]
        return np.array(out)
    return road


def _quarter_reference():
    corner = Corner(0.0, 0.0, 40.0, 200000.0, _f(SPRING), _f(DAMPER), bump=_stop(BUMP), lift_off=True,
                    kinks_c=SPRING[0][1:-1] + BUMP[0][:-1], kinks_v=DAMPER[0][1:-1])
    return Vehicle(300.0, [corner])


def _run(config):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        c = load(config)
        return c, c.simulation().run(c.params)


def test_quarter_car_corner_over_a_large_bump_matches_the_reference(write_toml):
    config, traj = _run(write_toml(QUARTER))
    ref = _quarter_reference()
    start, length, speed = 0.2, 1.0, 8.0
    Y, qs = ref.simulate(_bump_road(0.12, length, speed, start, [0.0]), traj.t,
                         breakpoints=[start, start + length / speed])
    body, wheel = Y[0] - qs[0], Y[1] - qs[1]
    assert np.abs(traj.output("body_displacement") - body).max() < 2e-6  # RK4 is second order across kinks
    assert np.abs(traj.output("wheel_displacement") - wheel).max() < 2e-6
    # the events of the reference happened: contact and lift-off on this bump
    tire = 200000.0 * (np.array([_bump_road(0.12, length, speed, start, [0.0])(t)[0] for t in traj.t]) - Y[1])
    assert (tire <= 0).sum() > 10 and traj.metrics()["tire_lift_off_time"] > 0
    assert abs(traj.metrics()["tire_lift_off_time"] - config.dt * (tire <= 0).sum()) <= 2 * config.dt
    bump = np.array([_stop(BUMP)(c) for c in (Y[1] - Y[0])])
    assert traj.metrics()["max_bump_stop_force"] == pytest.approx(bump.max(), rel=1e-4)
    assert traj.metrics()["max_bump_stop_force"] == pytest.approx(traj.output("bump_stop_force").max())


def test_static_compression_is_the_inverse_of_the_spring_and_bump_stop(write_toml):
    config, _ = _run(write_toml(QUARTER.replace("1400.0, 2943.0", "1400.0, 2000.0")))
    weight = 300.0 * G
    c0 = brentq(lambda c: _f(([-0.08, 0.0, 0.05, 0.09], [1400.0, 2000.0, 4100.0, 5600.0]))(c)
                + _stop(BUMP)(c) - weight, -0.08, 0.09, xtol=1e-15)
    static = config.model.static_report
    assert static["spring_compression"] == pytest.approx(c0, abs=1e-12)
    assert static["tire_load"] == pytest.approx(340.0 * G, rel=1e-14)
    assert c0 > 0.02  # the bump stop carries part of the weight here


HALF_FULL_ELEMENTS = """
[model.front_spring]
kind = "table"
compression = [-0.08, 0.0, 0.06, 0.1]
force = [{f1}, {f2}, {f3}, {f4}]
[model.rear_damper]
kind = "asymmetric"
rebound = {cr}
compression = {cc}
knee_velocity = 0.15
rebound_high = {crh}
compression_high = {cch}
[model.front_bump_stop]
compression = [0.025, 0.04, 0.07]
force = [0.0, 800.0, 6000.0]
[model.rear_rebound_stop]
extension = [0.05, 0.07]
force = [0.0, 4000.0]
[model.tire]
lift_off = true
[road]
kind = "bump"
height = 0.1
length = 1.0
speed = 10.0
start = 0.1
[simulation]
t_end = 1.2
dt = 0.00025
"""


def _asym(cr, cc, vk, crh, cch):
    def f(v):
        if v >= 0:
            return cr * min(v, vk) + crh * max(v - vk, 0.0)
        return -(cc * min(-v, vk) + cch * max(-v - vk, 0.0))
    return f


@pytest.mark.parametrize("kind", ["half_car", "full_car"])
def test_half_and_full_car_match_the_reference(write_toml, kind):
    per = 1 if kind == "half_car" else 2
    front_load = 1200 * G * 1.2 / 2.1 / per
    f = [front_load - 0.08 * 30000 / per, front_load, front_load + 0.06 * 40000 / per,
         front_load + 0.06 * 40000 / per + 0.04 * 80000 / per]
    damp = dict(cr=2400.0 / per, cc=900.0 / per, crh=1000.0 / per, cch=400.0 / per)
    text = f"[model]\nkind = \"{kind}\"\n"
    if kind == "full_car":
        text += "[model.params]\nfront_anti_roll_stiffness = 30000.0\nrear_anti_roll_stiffness = 10000.0\n"
    text += HALF_FULL_ELEMENTS.format(f1=f[0], f2=f[1], f3=f[2], f4=f[3], **damp)
    config, traj = _run(write_toml(text))
    P = config.params
    spring_f = ([-0.08, 0.0, 0.06, 0.1], f)
    bump_f = ([0.025, 0.04, 0.07], [0.0, 800.0, 6000.0])
    reb_r = ([0.05, 0.07], [0.0, 4000.0])
    a, b = P["front_axle_distance"], P["rear_axle_distance"]
    ys = [0.0] if kind == "half_car" else [0.5 * P["front_track"], -0.5 * P["front_track"]]
    corners = []
    for axle, x in (("front", a), ("rear", -b)):
        for y in ys:
            if axle == "front":
                corners.append(Corner(x, y, P["front_unsprung_mass"], P["front_tire_stiffness"], _f(spring_f),
                                      lambda v, c=P["front_damping"]: c * v, bump=_stop(bump_f), lift_off=True,
                                      kinks_c=spring_f[0][1:-1] + bump_f[0][:-1]))
            else:
                k_r = P["rear_spring_stiffness"]
                # a linear spring carries its design share of the weight (seat included) at c = 0
                load = (1200 * G * a + (80 * G * (a - P["seat_x"]) if kind == "full_car" else 0)) / (a + b) / per
                corners.append(Corner(x, y, P["rear_unsprung_mass"], P["rear_tire_stiffness"],
                                      lambda c, k=k_r, L=load: L + k * c,
                                      _asym(damp["cr"], damp["cc"], 0.15, damp["crh"], damp["cch"]),
                                      rebound=_stop(reb_r), lift_off=True, kinks_c=(-0.05,),
                                      kinks_v=(0.0, 0.15, -0.15)))
    if kind == "full_car":
        seat = (P["seat_mass"], P["seat_stiffness"], P["seat_damping"], P["seat_x"], P["seat_y"])
        arb = {(0, 1): (30000.0, P["front_track"]), (2, 3): (10000.0, P["rear_track"])}
        vehicle = Vehicle(P["sprung_mass"], corners, P["pitch_inertia"], P["roll_inertia"], seat, arb)
    else:
        vehicle = Vehicle(P["sprung_mass"], corners, P["pitch_inertia"])
    lag = (a + b) / 10.0
    lags = [0.0] * len(ys) + [lag] * len(ys)
    Y, qs = vehicle.simulate(_bump_road(0.1, 1.0, 10.0, 0.1, lags), traj.t,
                             breakpoints=[0.1, 0.2, 0.1 + lag, 0.2 + lag])
    names = ["body_displacement", "pitch"] + (["roll"] if kind == "full_car" else [])
    names += [f"wheel_displacement_{c}" for c in config.model.corners]
    for i, name in enumerate(names):
        err = np.abs(traj.output(name) - (Y[i] - qs[i])).max()
        assert err < 4e-6, (name, err)  # RK4 is second order across the kinks (1.25e-4 s: < 2e-6)
    assert traj.metrics()["tire_lift_off_time"] > 0 and traj.metrics()["max_bump_stop_force"] > 0


LINEAR_TABLES = """
[model]
kind = "quarter_car"
[model.spring]
kind = "table"
compression = [-0.1, 0.1]
force = [{lo}, {hi}]
[model.damper]
kind = "table"
velocity = [-1.0, 1.0]
force = [-1000.0, 1000.0]
[road]
kind = "bump"
height = 0.05
length = 2.0
speed = 10.0
start = 0.5
[simulation]
t_end = 3.0
dt = 0.001
"""


def test_two_point_tables_reproduce_the_linear_model(write_toml):
    w = 300.0 * G
    config, traj = _run(write_toml(LINEAR_TABLES.format(lo=w - 1600.0, hi=w + 1600.0)))
    lin = build("quarter_car")
    from susopt.excitation.roads import make
    from susopt.sim.simulation import Simulation
    ref = Simulation(lin, make("bump", height=0.05, length=2.0, speed=10.0, start=0.5), 3.0, 1e-3).run()
    for name in ("body_displacement", "wheel_displacement", "suspension_travel", "body_acceleration"):
        scale = max(np.abs(ref.output(name)).max(), 1.0)
        assert np.abs(traj.output(name) - ref.output(name)).max() < 1e-9 * scale, name
    assert config.model.static_report["spring_compression"] == pytest.approx(0.0, abs=1e-15)


def test_asymmetric_damper_sign_convention():
    groups = _groups("quarter_car", {"damper": {"kind": "asymmetric", "rebound": 3000.0, "compression": 1000.0}})
    from susopt.models import suspension
    model = suspension.build("quarter_car", groups)
    p = model.param_vector()
    out = dict(zip(model.output_names, np.array(model.h([0, 0.1, 0, 0], 0, [0, 0], p)).ravel()))
    # body rising away from the wheel: extension (rebound), the damper pulls in tension
    assert out["damper_velocity"] == pytest.approx(0.1)
    assert out["damper_force"] == pytest.approx(300.0)
    assert out["body_acceleration"] == pytest.approx(-300.0 / 300.0)
    out = dict(zip(model.output_names, np.array(model.h([0, -0.1, 0, 0], 0, [0, 0], p)).ravel()))
    assert out["damper_force"] == pytest.approx(-100.0)  # compression: negative, the softer side


def _groups(kind, tables):
    from susopt.config.model import groups
    from susopt.config.schema import Table
    return groups(Table(tables, "test.toml", "model"), kind)


def test_linearisation_uses_the_mean_slope_and_warns():
    from susopt.models import suspension
    groups = _groups("quarter_car", {"damper": {"kind": "asymmetric", "rebound": 3000.0, "compression": 1000.0}})
    model = suspension.build("quarter_car", groups)
    with pytest.warns(UserWarning, match="linearisation at the static equilibrium"):
        A = model.state_space()["A"]
    lin = build("quarter_car").state_space({"damping": 2000.0})["A"]
    np.testing.assert_allclose(A, lin, rtol=1e-12, atol=1e-9)


def test_simulate_cli_reports_static_and_lift_off(write_toml, run_cli, tmp_path):
    code, out, err = run_cli("simulate", write_toml(QUARTER))
    assert code == 0, err
    assert "linearisation at the static equilibrium" in err and err.count("nonlinear") == 1
    report = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert report["static"]["tire_load"] == pytest.approx(340 * G)
    assert report["tire_lift_off_time"] > 0 and report["wheel_lift_off"] is True  # the flag and the time agree
    assert (tmp_path / "out" / "damper.png").is_file()


def test_linear_tyre_in_tension_is_flagged(write_toml, run_cli, tmp_path):
    text = LINEAR_TABLES.format(lo=300 * G - 1600, hi=300 * G + 1600).replace("height = 0.05", "height = 0.2")
    text = text.replace("length = 2.0", "length = 1.0")
    code, out, err = run_cli("simulate", write_toml(text))
    assert code == 0, err
    report = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert report["min_tire_load_ratio"] <= 0 and report["wheel_lift_off"] is True
    assert "lift off" in err


BAD = [
    ("[model.spring]\nkind = \"table\"\ncompression = [0.0, 0.0, 0.1]\nforce = [1.0, 2.0, 3.0]",
     "model.spring.compression", "increase strictly"),
    ("[model.spring]\nkind = \"table\"\ncompression = [0.1, 0.0]\nforce = [1.0, 2.0]",
     "model.spring.compression", "increase strictly"),
    ("[model.damper]\nkind = \"table\"\nvelocity = [-1.0, 1.0]\nforce = [-900.0, 1000.0]",
     "model.damper.force", "(0, 0)"),
    ("[model.damper]\nkind = \"table\"\nvelocity = [-1.0, 0.0, 0.5, 1.0]\nforce = [-900.0, 0.0, 800.0, 700.0]",
     "model.damper.force", "monotone"),
    ("[model.damper]\nkind = \"table\"\nvelocity = [-1.0, 0.0, 1.0]\nforce = [-900.0, 0.0]",
     "model.damper.force", "one value per"),
    ("[model.bump_stop]\ncompression = [0.02, 0.05]\nforce = [100.0, 2000.0]",
     "model.bump_stop.force", "zero force"),
    ("[model.bump_stop]\ncompression = [0.02, nan]\nforce = [0.0, 2000.0]",
     "model.bump_stop.compression", "finite"),
    ("[model.spring]\nkind = \"table\"\ncompression = [-0.1, 0.1]\nforce = [1000.0, inf]",
     "model.spring.force", "finite"),
    ("[model.damper]\nkind = \"asymmetric\"\nrebound = -3000.0\ncompression = 1000.0",
     "model.damper.rebound", "negative"),
    ("[model.damper]\nkind = \"asymmetric\"\nrebound = 3000.0\ncompression = 1000.0\nknee_velocity = 0.1\n"
     "rebound_high = 1000.0\ncompression_high = -5.0", "model.damper.compression_high", "negative"),
    ("[model.params]\ndamping = 1500.0\n[model.damper]\nkind = \"asymmetric\"\nrebound = 3000.0\n"
     "compression = 1000.0", "model.params.damping", "both"),
    ("[model.params]\nspring_stiffness = 15000.0\n[model.spring]\nkind = \"table\"\n"
     "compression = [-0.1, 0.1]\nforce = [1000.0, 5000.0]", "model.params.spring_stiffness", "both"),
    ("[model.spring]\nkind = \"table\"\ncompression = [-0.1, 0.1]\nforce = [500.0, 2000.0]",
     "model.spring.force", "add 943 N of preload"),
    ("[model.params]\n\"static.body_displacement\" = 0.1\n[model.tire]\nlift_off = true",
     "model.params.static.body_displacement",
     "computed by susopt"),
]


@pytest.mark.parametrize("tables,key,problem", BAD)
def test_bad_element_input_exits_2_naming_the_key(write_toml, run_cli, tables, key, problem):
    text = f"[model]\nkind = \"quarter_car\"\n{tables}\n[road]\nkind = \"bump\"\n"
    code, out, err = run_cli("simulate", write_toml(text))
    assert code == 2, err
    lines = [line for line in err.splitlines() if "error" in line]
    assert len(lines) == 1 and f": {key}:" in lines[0] and problem in lines[0], err
    assert "Traceback" not in err


@pytest.mark.parametrize("name", ["bmw_e90_front_corner", "hmmwv_front_corner"])
def test_shipped_vehicle_corners_load_and_sit_at_their_static_equilibrium(name):
    from pathlib import Path
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        config = load(Path(__file__).parent.parent / "configs" / f"{name}.toml")
    static = config.model.static_report
    weight = config.params["sprung_mass"] * G
    assert static["tire_load"] == pytest.approx(weight + config.params["unsprung_mass"] * G, rel=1e-12)
    if name == "bmw_e90_front_corner":  # linear spring 29770 N/m with 5600 N at the design position
        assert static["spring_compression"] == pytest.approx((weight - 5600.0) / 29770.0, abs=1e-12)
    else:  # the Chrono HMMWV table (at the spring, through its motion ratio) carries the corner weight
        c = static["spring_compression"]
        curve = config.model.groups[""].elements["spring"].curve
        assert config.params["spring.motion_ratio"] * curve(c) - weight == pytest.approx(0.0, abs=1e-8)


TUNE_CORNER = {
    "model": {"kind": "quarter_car",
              "params": {"sprung_mass": 300.0, "unsprung_mass": 40.0, "tire_stiffness": 200000.0},
              "spring": {"kind": "table", "compression": SPRING[0], "force": SPRING[1]},
              "damper": {"kind": "table", "velocity": DAMPER[0], "force": DAMPER[1]},
              "bump_stop": {"compression": BUMP[0], "force": BUMP[1]}},
    "road": {"kind": "bump", "height": 0.05, "length": 1.0, "speed": 8.0, "start": 0.1},
    "simulation": {"t_end": 1.5, "dt": 0.001}}
SCALES = {"damper.rebound_scale": [0.3, 3.0], "damper.compression_scale": [0.3, 3.0]}


def _independent_optimum(config, limits):
    """SLSQP on re-simulations of the plain model (finite differences), each
    limit split into smooth sides: max(y) <= L and -min(y) <= L."""
    from scipy.optimize import minimize
    sim = config.simulation()

    def run(z):
        return sim.run({**config.params, "damper.rebound_scale": z[0], "damper.compression_scale": z[1]})

    sides = [{"type": "ineq", "fun": lambda z, n=name, L=lim, s=s: L - (s * run(z).output(n)).max()}
             for name, lim in limits.items() for s in (1.0, -1.0)]
    result = minimize(lambda z: run(z).metrics()["rms_acceleration"], [1.0, 1.0], method="SLSQP",
                      bounds=list(SCALES.values()), constraints=sides, options={"ftol": 1e-12, "eps": 1e-7})
    assert result.success, result.message
    return result.x, result.fun, run(result.x).metrics()


@pytest.mark.filterwarnings("ignore:the quarter_car model is nonlinear")
@pytest.mark.parametrize("metric,output,limit", [("max_suspension_travel", "suspension_travel", 0.048),
                                                 ("max_bump_stop_force", "bump_stop_force", 1500.0)])
def test_tuned_damper_table_scales_under_an_active_limit_match_an_independent_optimum(metric, output, limit):
    """Minimum rms_acceleration over the damper table scales with a peak limit
    that binds at the optimum; the reference: SLSQP on re-simulations."""
    import susopt
    config = load(TUNE_CORNER)
    result = susopt.tune(config, spec={"objective": "rms_acceleration", "variables": SCALES,
                                       "constraints": {metric: limit}, "starts": 2, "samples": 9})
    z_ref, f_ref, m_ref = _independent_optimum(config, {output: limit})
    _, _, free = _independent_optimum(config, {})
    assert free[metric] > 1.05 * limit  # the limit is active: the free optimum violates it
    assert m_ref[metric] == pytest.approx(limit, rel=1e-6)
    again = config.simulation().run({**config.params, **result.variables}).metrics()  # re-simulated
    assert again[metric] <= limit * (1 + 1e-9) and result.constraints[metric]["satisfied"]
    assert again["rms_acceleration"] == pytest.approx(result.tuned["rms_acceleration"], rel=1e-12)
    assert again["rms_acceleration"] == pytest.approx(f_ref, rel=1e-2)  # measured: 3e-11
    assert [result.variables[k] for k in SCALES] == pytest.approx(z_ref, rel=1e-4)
