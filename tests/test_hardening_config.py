"""Hostile configs against the config layer: implausible geometry and initial
states, roads beyond the horizon, unbounded work (tables, nesting, time and
memory estimates, workers, schedulers) and messages that must stay one safe
line with the suggestion that fits the cause. Everything here is refused (or
accepted) before any simulation runs."""

from __future__ import annotations

import copy
import os
import re
import socket
import subprocess
import sys
import threading
import time
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest

import susopt
from susopt.config import budget
from susopt.errors import ConfigError, PerformanceWarning

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"


def base(name: str) -> dict:
    """The tables of configs/``name``.toml (a fresh copy)."""
    with open(CONFIGS / f"{name}.toml", "rb") as fh:
        return tomllib.load(fh)


def refused(data: dict, job=None) -> ConfigError:
    """The ConfigError of loading ``data`` (and parsing its ``job`` table: tune or sweep)."""
    with pytest.raises(ConfigError) as err:
        config = susopt.load(data)
        if job is not None:
            job(config)
    return err.value


def tune_section(config):
    from susopt.jobs.tune.spec import section
    return section(config)


def sweep_section(config):
    from susopt.jobs.sweep.spec import section
    return section(config)


def with_params(name: str, **params) -> dict:
    data = base(name)
    data["model"].setdefault("params", {}).update(params)
    return data


def sweep_of(data: dict, variables: dict, **extra) -> dict:
    data = copy.deepcopy(data)
    data.pop("tune", None)
    data["sweep"] = {"variables": variables, **extra}
    return data


TABLE_DAMPER = {"kind": "table", "velocity": [-1.0, 0.0, 1.0], "force": [-1500.0, 0.0, 1500.0]}
ISO = {"kind": "iso8608", "class": "C", "speed": 20.0}


def tabulated_qc() -> dict:
    data = base("quarter_car")
    data["model"]["params"].pop("damping")
    data["model"]["damper"] = dict(TABLE_DAMPER)
    return data


# -- 2. plausibility: geometry, masses, static deflection, initial state -------------------------

@pytest.mark.parametrize("params, key, fragment", [
    ({"seat_y": 50.0}, "model.params.seat_y", "outside the body's footprint"),
    ({"seat_y": -0.95}, "model.params.seat_y", "half the wider track is 0.9 m"),
    ({"seat_x": 50.0}, "model.params.seat_x", "wheelbase runs from -1.2 m"),
    ({"seat_x": -1.3}, "model.params.seat_x", "rear axle"),
    ({"front_track": 0.5, "rear_track": 0.5}, "model.params.seat_y", "half the wider track is 0.25 m"),
    ({"front_track": 1e-300}, "model.params.front_track", "at least 0.001 m"),
    ({"front_axle_distance": 1e-300}, "model.params.front_axle_distance", "at least 0.001 m"),
    ({"rear_axle_distance": -1.0}, "model.params.rear_axle_distance", "must be > 0"),
    ({"front_axle_distance": 0.0}, "model.params.front_axle_distance", "must be > 0"),
    ({"seat_mass": 1e-300}, "model.params.seat_mass", "at least 1e-06 kg"),
    ({"roll_inertia": 1e-300}, "model.params.roll_inertia", "at least 1e-09 kg m^2"),
    ({"front_anti_roll_stiffness": 1e300}, "model.params.front_anti_roll_stiffness", "plausible"),
    ({"front_spring_stiffness": 1e-300}, "model.params.front_spring_stiffness", "static deflection"),
])
def test_full_car_geometry_and_masses_must_be_plausible(params, key, fragment):
    err = refused(with_params("full_car", **params))
    assert err.key == key and fragment in err.problem, str(err)


@pytest.mark.parametrize("params, key, fragment", [
    ({"sprung_mass": 1e-300}, "model.params.sprung_mass", "at least 1e-06 kg"),
    ({"unsprung_mass": 0.0}, "model.params.unsprung_mass", "must be > 0"),
    ({"spring_stiffness": 1e-300}, "model.params.spring_stiffness", "sinks"),
    ({"sprung_mass": 1e5}, "model.params.sprung_mass", "beyond 10 m"),  # 61 m under its weight
    ({"tire_stiffness": 1.0}, "model.params.tire_stiffness", "static deflection"),
])
def test_quarter_car_masses_and_springs_must_carry_the_body(params, key, fragment):
    err = refused(with_params("quarter_car", **params))
    assert err.key == key and fragment in err.problem, str(err)


def test_the_seat_on_the_footprint_edge_and_real_vehicles_are_accepted():
    susopt.load(with_params("full_car", seat_x=-1.2, seat_y=0.9))  # on the rear axle, over a wheel
    for path in sorted(CONFIGS.glob("*.toml")):
        if "identify" not in path.stem:
            susopt.load(path)


@pytest.mark.parametrize("name, initial, key, fragment", [
    ("quarter_car", {"body_displacement": 1e6}, "model.initial.body_displacement", "static deflection"),
    ("quarter_car", {"wheel_displacement": -5.0}, "model.initial.wheel_displacement", "+-2.03 m"),
    ("quarter_car", {"body_velocity": 1e6}, "model.initial.body_velocity", "fastest mode"),
    ("half_car", {"pitch": 10.0}, "model.initial.pitch", "+-1 rad"),
    ("full_car", {"roll_rate": 1e9}, "model.initial.roll_rate", "rad/s"),
    ("full_car", {"seat_displacement": float("1e300")}, "model.initial.seat_displacement", "plausible"),
    ("sdof", {"displacement": 1e6}, "model.initial.displacement", "+-100 m"),
    ("sdof_xyz", {"displacement": [0.1, 1e6, 0.0]}, "model.initial.displacement", "displacement_y"),
])
def test_initial_states_must_be_plausible(name, initial, key, fragment):
    data = base(name)
    data["model"]["initial"] = initial
    err = refused(data)
    assert err.key == key and fragment in err.problem, str(err)


def test_a_drop_test_initial_state_is_accepted():
    data = base("quarter_car")
    data["model"]["initial"] = {"body_displacement": 0.3, "wheel_displacement": 0.3, "body_velocity": -2.0}
    np.testing.assert_array_equal(susopt.load(data).model.initial_state, [0.3, -2.0, 0.3, 0.0])


@pytest.mark.parametrize("variables, key, fragment", [
    ({"seat_y": [0.3, 5.0]}, "tune.variables.seat_y", "footprint"),
    ({"front_track": [0.2, 2.0], "rear_track": [0.3, 2.0]}, "tune.variables.front_track", "seat_y = 0.37 m"),
    ({"seat_x": [-2.0, 0.0]}, "tune.variables.seat_x", "rear axle"),
])
def test_tune_boxes_with_an_implausible_corner_are_refused(variables, key, fragment):
    data = base("full_car")
    data["tune"] = {"objective": "seat_rms_weighted_acceleration", "variables": variables}
    err = refused(data, tune_section)
    assert err.key == key and fragment in err.problem, str(err)


def test_a_soft_corner_of_a_tune_or_sweep_box_is_refused():
    data = base("quarter_car")
    data["tune"]["variables"] = {"spring_stiffness": [1.0, 60000.0]}
    err = refused(data, tune_section)
    assert err.key == "tune.variables.spring_stiffness" and "sinks" in err.problem, str(err)
    err = refused(sweep_of(base("quarter_car"), {"sprung_mass": {"min": 300.0, "max": 9e4, "points": 3}}),
                  sweep_section)
    assert err.key == "sweep.variables.sprung_mass" and "static deflection" in err.problem, str(err)


@pytest.mark.parametrize("variables, key", [
    ({"seat_y": {"min": 0.0, "max": 3.0, "points": 4}}, "sweep.variables.seat_y"),
    ({"rear_track": {"values": [0.2, 1.8]}, "front_track": {"values": [0.5, 1.8]}}, "sweep.variables.front_track"),
    ({"sprung_mass": {"min": 1e-300, "max": 1500.0, "points": 3}}, "sweep.variables.sprung_mass.min"),
    ({"front_track": {"min": 1e-9, "max": 2.0}}, "sweep.variables.front_track.min"),
])
def test_sweep_plans_with_implausible_designs_are_refused(variables, key):
    method = {"method": "lhs", "samples": 8} if "values" not in str(variables) and "points" not in str(variables) \
        else {}
    err = refused(sweep_of(base("full_car"), variables, metrics=["seat_rms_acceleration"], **method),
                  sweep_section)
    assert err.key == key, str(err)


def test_a_scenario_with_an_implausible_seat_or_late_road_is_refused():
    data = sweep_of(base("full_car"), {"front_damping": {"min": 800.0, "max": 1600.0, "points": 2}},
                    metrics=["seat_rms_acceleration"], scenarios=[{"name": "wide", "params": {"seat_y": 3.0}}])
    err = refused(data, sweep_section)
    assert err.key == "sweep.scenarios[0].params.seat_y" and "footprint" in err.problem, str(err)
    data = base("quarter_car")
    data["tune"]["scenarios"] = [{"name": "late", "road": {"start": 6.0}}]
    data["tune"]["objective"] = "peak_displacement"
    err = refused(data, tune_section)
    assert err.key == "tune.scenarios[0].road.start" and "t_end = 5 s" in err.problem, str(err)


@pytest.mark.parametrize("variable", [
    {"road.start": {"min": 0.5, "max": 10.0, "points": 3}},
    {"road.start": {"values": [0.5, 5.0]}},  # exactly at t_end: never seen
    {"road": {"start": {"min": 0.0, "max": 6.0, "points": 2}}},  # TOML's dotted road.start
])
def test_a_sweep_road_starting_after_the_horizon_is_refused(variable):
    err = refused(sweep_of(base("quarter_car"), variable), sweep_section)
    assert err.key == "sweep.variables.road.start" and "not before the end of the simulation" in err.problem


def test_a_sweep_scenario_road_starting_after_the_horizon_is_refused():
    data = sweep_of(base("quarter_car"), {"damping": {"min": 500.0, "max": 2000.0, "points": 3}},
                    scenarios=[{"name": "ok"}, {"name": "late", "road": {"kind": "step", "start": 9.0}}])
    err = refused(data, sweep_section)
    assert err.key == "sweep.scenarios[1].road.start", str(err)


# -- 3. bounded work ---------------------------------------------------------------------------------

def test_element_tables_are_limited_in_points():
    data = tabulated_qc()
    v = np.linspace(-2.0, 2.0, budget.MAX_TABLE_POINTS + 1)
    data["model"]["damper"] = {"kind": "table", "velocity": v.tolist(), "force": (1500 * v).tolist()}
    err = refused(data)
    assert err.key == "model.damper.velocity" and "at most 1,000" in err.problem
    v = np.linspace(-2.0, 2.0, 20_000)  # the issue's table that ran for a minute
    data["model"]["bump_stop"] = {"compression": v.tolist(), "force": np.maximum(v, 0).tolist()}
    data["model"]["damper"] = dict(TABLE_DAMPER)
    assert refused(data).key == "model.bump_stop.compression"


def _cli(*argv, env=None, timeout=60):
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "susopt.cli", *map(str, argv)], capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, **(env or {})}, cwd=ROOT, check=False)
    return proc.returncode, proc.stdout, proc.stderr, time.perf_counter() - t0


@pytest.mark.parametrize("body", [
    "x = " + "[" * 100_000 + "]" * 100_000 + "\n",  # the issue's: a RecursionError in tomllib
    "x = " + "[" * 40 + "]" * 40 + "\n",  # parsed, but deeper than MAX_DEPTH
    "".join(f"[{'.'.join(['a'] * (i + 1))}]\n" for i in range(40)),  # tables in tables
], ids=["arrays-100000", "arrays-40", "tables-40"])
def test_deeply_nested_toml_is_one_line(tmp_path, body):
    path = tmp_path / "deep.toml"
    path.write_text(body)
    for command in ("simulate", "identify"):
        code, out, err, _ = _cli(command, path, "--out", tmp_path / "o")
        assert code == 2 and not out and len(err.strip().splitlines()) == 1, err
        assert "nested more than 32 levels" in err and "Traceback" not in err


def test_deep_dict_configs_and_huge_files_are_refused(tmp_path):
    deep: dict = {}
    inner = deep
    for _ in range(5000):
        inner["a"] = {}
        inner = inner["a"]
    with pytest.raises(ConfigError, match="nested more than"):
        susopt.load({"model": {"kind": "quarter_car"}, "x": deep})
    path = tmp_path / "huge.toml"
    path.write_text("#" * (budget.MAX_FILE_BYTES + 1) + "\n")
    with pytest.raises(ConfigError, match="bytes; a config file of at most"):
        susopt.load(path)


def estimates(monkeypatch) -> list:
    """Record every ``budget.check`` (the work estimated) without refusing."""
    seen = []
    real = budget.check

    def record(work, file, key, advice):
        seen.append((work, key))
        real(work, file, key, advice)
    monkeypatch.setattr(budget, "check", record)
    return seen


class Stop(Exception):
    """Raised instead of starting the work after the budget check."""


def stop_after_check(monkeypatch) -> list:
    seen = []

    def record(work, file, key, advice):
        seen.append((work, key))
        raise Stop
    monkeypatch.setattr(budget, "check", record)
    return seen


def test_the_shipped_configs_are_inside_the_budgets(monkeypatch):
    """Every command of every shipped config is estimated inside the default
    budgets (the longest, the full car's validate, runs 4.5 minutes in 2 GB),
    and every other command at under two minutes."""
    from susopt.controllers import section as controllers
    from susopt.jobs.identify import load as identify_load
    from susopt.jobs.validate.run import is_linear, ladder, on_grid
    seen = estimates(monkeypatch)
    for path in sorted(CONFIGS.glob("*.toml")):
        if "identify" in path.stem:
            identify_load(path)
            continue
        config = susopt.load(path)
        seen.append((budget.simulate(config), path.stem))
        dts = ladder(config)
        seen.append((budget.validate(config, dts, is_linear(config.model) and
                                     on_grid(config.excitation.breakpoints, dts[-1])), path.stem))
        if "tune" in config.tables:
            tune_section(config)
        if "sweep" in config.tables:
            sweep_section(config)
        if "controllers" in config.tables:
            seen.append((budget.closed_loops(config, controllers(config)), path.stem))
    assert len(seen) >= 30
    for work, where in seen:
        assert work.seconds < budget.TIME and work.nbytes < budget.MEMORY, (where, work)
        assert work.seconds < 120 or "rollouts of up to" in work.what, (where, work)  # only validate is long


@pytest.mark.parametrize("case", ["simulate", "validate", "sweep", "tune", "control", "identify"])
def test_half_hour_jobs_are_refused_before_any_work(case, monkeypatch, write_toml):
    def no_work(*args, **kwargs):
        raise AssertionError("work started")
    monkeypatch.setattr(susopt.Simulation, "run", no_work)
    qc = (CONFIGS / "quarter_car.toml").read_text()
    if case == "identify":
        text = (CONFIGS / "identify_mr_damper.toml").read_text().replace("[identify.inputs]",
                                                                           "starts = 60\n[identify.inputs]")
        from susopt.jobs.identify import load as identify_load
        with pytest.raises(ConfigError) as err:
            identify_load(write_toml(text.replace('"../tests/', f'"{ROOT}/tests/')))
    else:
        text = {
            "simulate": qc.replace("t_end = 5.0 ", "t_end = 1500.0 "),  # graph of 1.5e6 steps: GBs
            "validate": qc.replace("t_end = 5.0 ", "t_end = 1000.0 "),  # the issue's 2.4 GB
            "sweep": qc.split("[tune]")[0] + '[sweep]\nmethod = "lhs"\nsamples = 5000000\n[sweep.variables]\n'
                                            "damping = { min = 300.0, max = 6000.0 }\n",
            "tune": re.sub(r"(?m)^samples = .*\n", "", qc).replace("[tune.variables]",
                                                                    "starts = 50\nsamples = 200\n[tune.variables]")
                      .replace("t_end = 5.0 ", "t_end = 100.0 "),
            "control": (CONFIGS / "control_quarter_car.toml").read_text().replace("t_end = 4.0 ", "t_end = 1900.0 "),
        }[case]
        path = write_toml(text)
        with pytest.raises(ConfigError) as err:
            config = susopt.load(path)
            {"simulate": susopt.simulate, "validate": susopt.validate, "sweep": sweep_section,
             "tune": tune_section, "control": susopt.control}[case](config)
    assert "estimated" in err.value.problem and "budget" in err.value.problem, str(err.value)
    assert len(str(err.value).splitlines()) == 1


def test_the_time_budget_comes_from_the_environment(monkeypatch, tmp_path):
    code, out, err, _ = _cli("simulate", CONFIGS / "quarter_car.toml", "--out", tmp_path / "o",
                                env={"SUSOPT_TIME_BUDGET": "0.01"})
    assert code == 2 and not out and len(err.strip().splitlines()) == 1, err
    assert "simulation.t_end: estimated" in err and "SUSOPT_TIME_BUDGET" in err and not (tmp_path / "o").exists()
    for bad in ("abc", "-5", "inf", "nan"):
        monkeypatch.setenv("SUSOPT_TIME_BUDGET", bad)
        with pytest.raises(ConfigError, match="SUSOPT_TIME_BUDGET: must be a number of seconds > 0"):
            budget.time_budget()
    monkeypatch.setenv("SUSOPT_TIME_BUDGET", "1e9")
    monkeypatch.setenv("SUSOPT_MEMORY_BUDGET", str(2**40))
    seen = stop_after_check(monkeypatch)
    with pytest.raises(Stop):  # the half-hour validate passes the raised budgets (and stops here)
        susopt.validate(susopt.load(with_t_end("quarter_car", 1000.0)))
    assert seen[0][0].seconds > budget.TIME


def with_t_end(name: str, t_end: float) -> dict:
    data = base(name)
    data["simulation"]["t_end"] = t_end
    return data


def test_workers_are_capped_to_the_cores():
    cores = budget.cores()
    with pytest.warns(PerformanceWarning, match=f"10000 workers requested, this machine gives {cores}"):
        assert budget.workers(10_000) == cores
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert budget.workers(1) == 1 and budget.workers(None) is None


def test_sweep_workers_beyond_the_cores_warn_and_use_the_cores(run_cli, write_toml):
    qc = (CONFIGS / "quarter_car.toml").read_text().split("[tune]")[0].replace("t_end = 5.0 ", "t_end = 1.0 ")
    path = write_toml(qc + '[sweep]\nmetrics = ["peak_displacement"]\n[sweep.variables]\n'
                           "damping = { values = [500.0, 1000.0, 2000.0] }\n")
    code, _, err = run_cli("sweep", path, "--workers", "10000")
    assert code == 0, err
    assert f"10000 workers requested, this machine gives {budget.cores()} core(s)" in err


def _silent_listener(held: list):
    """A TCP server that accepts (keeping the connections in ``held``) and never speaks."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(4)
    threading.Thread(target=lambda: held.append(server.accept()), daemon=True).start()
    return server


@pytest.mark.parametrize("address, fragment", [
    ("tcp://127.0.0.1:1", "Connection refused"),
    ("tcp://:x", "is not a scheduler address"),
    ("tcp://no-such-host.invalid:8786", "no Dask scheduler answers at no-such-host.invalid:8786"),
])
def test_an_unreachable_scheduler_is_one_line_within_seconds(address, fragment, run_cli, write_toml):
    qc = (CONFIGS / "quarter_car.toml").read_text().split("[tune]")[0]
    path = write_toml(qc + "[sweep]\n[sweep.variables]\ndamping = { values = [500.0, 1000.0] }\n")
    t0 = time.perf_counter()
    code, _, err = run_cli("sweep", path, "--scheduler", address)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "--scheduler" in err and fragment in err, err
    assert time.perf_counter() - t0 < 15  # not distributed's 20 s connect timeout


def test_a_silent_port_is_no_scheduler():
    from susopt.jobs.sweep.distributed import CONNECT_TIMEOUT, check_reachable
    held = []
    server = _silent_listener(held)
    try:
        t0 = time.perf_counter()
        with pytest.raises(ConfigError, match="no Dask scheduler answers .* within 2 s"):
            check_reachable(f"127.0.0.1:{server.getsockname()[1]}")
        assert time.perf_counter() - t0 < CONNECT_TIMEOUT + 1
    finally:
        server.close()
        for connection, _ in held:
            connection.close()


def test_a_port_that_closes_at_once_is_no_scheduler():
    from susopt.jobs.sweep.distributed import check_reachable
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    threading.Thread(target=lambda: server.accept()[0].close(), daemon=True).start()
    try:
        with pytest.raises(ConfigError, match="accepts connections but sends no Dask handshake"):
            check_reachable(f"tcp://127.0.0.1:{server.getsockname()[1]}")
    finally:
        server.close()


# -- 4. one safe line, the suggestion that fits the cause -------------------------------------------

HOSTILE_KEYS = ["damp\ning", "damp\x1b[31ming\x1b[0m", "\r\rdamping", "x" * 200_000, "da\u202emping", "\x00"]


def _one_safe_line(err: ConfigError) -> str:
    text = str(err)
    assert "\n" not in text and "\r" not in text and "\x1b" not in text and "\x00" not in text, repr(text)
    assert all(c.isprintable() for c in text), repr(text)
    assert len(text) < 1200, len(text)
    return text


@pytest.mark.parametrize("key", HOSTILE_KEYS, ids=["newline", "escape", "return", "long", "bidi", "nul"])
@pytest.mark.parametrize("where", ["params", "initial", "road", "top", "tune", "sweep", "scenario", "damper"])
def test_hostile_keys_are_escaped_and_cut(key, where):
    data = base("quarter_car")
    job = None
    if where == "params":
        data["model"]["params"][key] = 1.0
    elif where == "initial":
        data["model"]["initial"] = {key: 0.1}
    elif where == "road":
        data["road"][key] = 1.0
    elif where == "top":
        data[key] = 1.0
    elif where == "tune":
        data["tune"]["variables"][key] = [1.0, 2.0]
        job = tune_section
    elif where == "sweep":
        data = sweep_of(data, {key: {"min": 1.0, "max": 2.0, "points": 2}})
        job = sweep_section
    elif where == "scenario":
        data = sweep_of(data, {"damping": {"min": 500.0, "max": 900.0, "points": 2}},
                        scenarios=[{"name": "a", "params": {key: 1.0}}])
        job = sweep_section
    else:
        data["model"]["params"].pop("damping")
        data["model"]["damper"] = {**TABLE_DAMPER, key: 1.0}
    text = _one_safe_line(refused(data, job))
    assert "characters)" in text or len(key) < 100


@pytest.mark.parametrize("value", ["a\nb", "\x1b[2J\x1b[H", "y" * 200_000], ids=["newline", "escape", "long"])
def test_hostile_values_are_escaped_and_cut(value):
    for mutate in (lambda d: d["road"].update(kind=value), lambda d: d["model"]["params"].update(damping=value),
                   lambda d: d["simulation"].update(method=value), lambda d: d["model"].update(kind=value),
                   lambda d: d["tune"].update(objective=value), lambda d: d["tune"].update(aggregate=value)):
        data = base("quarter_car")
        mutate(data)
        _one_safe_line(refused(data, tune_section))


@pytest.mark.parametrize("kind, variables", [
    ("tune", {"damping": [300.0, 6000.0]}),
    ("sweep", {"damping": {"min": 300.0, "max": 6000.0, "points": 3}}),
    ("scenario", None),
])
def test_a_parameter_replaced_by_a_table_says_so(kind, variables):
    data = tabulated_qc()
    if kind == "tune":
        data["tune"]["variables"] = variables
        err = refused(data, tune_section)
    elif kind == "sweep":
        err = refused(sweep_of(data, variables), sweep_section)
    else:
        data = sweep_of(data, {"damper.rebound_scale": {"min": 0.5, "max": 2.0, "points": 2}},
                        scenarios=[{"name": "soft", "params": {"damping": 800.0}}])
        err = refused(data, sweep_section)
    assert err.key.endswith("damping") and "replaced by the table [model.damper]" in err.problem, str(err)
    assert "damper.rebound_scale" in err.problem and "tire_damping" not in err.problem


def test_a_front_axle_table_replaces_front_damping_and_spring():
    data = base("half_car")
    data["model"]["params"].pop("front_spring_stiffness")
    data["model"]["front_spring"] = {"kind": "table", "compression": [-0.2, 0.3], "force": [0.0, 20000.0]}
    data["tune"] = {"objective": "peak_displacement", "variables": {"front_spring_stiffness": [1e4, 4e4]}}
    err = refused(data, tune_section)
    assert err.key == "tune.variables.front_spring_stiffness", str(err)
    assert "replaced by the table [model.front_spring]" in err.problem and "change the table's points" in err.problem


@pytest.mark.parametrize("where", ["params", "tune", "sweep", "scenario"])
def test_derived_static_values_are_no_inputs(where):
    data = base("bmw_e90_front_corner")
    job = None
    if where == "params":
        data["model"]["params"]["static"] = {"spring_compression": 0.1}  # TOML's static.spring_compression
    elif where == "tune":
        data["tune"] = {"objective": "peak_displacement", "variables": {"static": {"spring_compression": [0.0, 0.1]}}}
        job = tune_section
    elif where == "sweep":
        data = sweep_of(data, {"static": {"spring_compression": {"min": 0.0, "max": 0.1, "points": 2}}})
        job = sweep_section
    else:
        data = sweep_of(data, {"damper.rebound_scale": {"min": 0.5, "max": 2.0, "points": 2}},
                        scenarios=[{"name": "a", "params": {"static.spring_compression": 0.1}}])
        job = sweep_section
    err = refused(data, job)
    assert err.key.endswith("static.spring_compression") and "derived, not an input" in err.problem, str(err)
    assert "did you mean" not in err.problem


def test_dotted_parameter_keys_of_model_params_are_read():
    data = base("bmw_e90_front_corner")
    data["model"]["params"]["damper"] = {"rebound_scale": 1.2}  # damper.rebound_scale = 1.2 unquoted
    assert susopt.load(data).params["damper.rebound_scale"] == 1.2


@pytest.mark.parametrize("where", ["sweep.metrics", "sweep.constraints", "tune.objective", "tune.constraints"])
def test_an_unavailable_stationary_metric_says_why(where):
    data = base("quarter_car")
    data["road"] = dict(ISO)
    data["model"]["params"]["tire_damping"] = 150.0
    metric = "stationary_rms_tire_load_ratio"
    if where.startswith("sweep"):
        table = {"metrics": [metric]} if where.endswith("metrics") else {"constraints": {metric: 0.5}}
        err = refused(sweep_of(data, {"damping": {"min": 500.0, "max": 900.0, "points": 2}}, **table),
                      sweep_section)
    else:
        data["tune"] = {"objective": metric if where.endswith("objective") else "stationary_rms_acceleration",
                        "variables": {"damping": [500.0, 3000.0]},
                        **({"constraints": {metric: 0.5}} if where.endswith("constraints") else {})}
        err = refused(data, tune_section)
    assert "tire_damping > 0" in err.problem and "did you mean" not in err.problem, str(err)


@pytest.mark.parametrize("job", ["tune", "sweep"])
def test_a_tire_damping_variable_with_the_stationary_tyre_ratio_is_named(job):
    data = base("quarter_car")
    data["road"] = dict(ISO)
    metric = "stationary_rms_tire_load_ratio"
    if job == "tune":
        data["tune"] = {"objective": metric, "variables": {"tire_damping": [0.0, 200.0]}}
        err = refused(data, tune_section)
    else:
        err = refused(sweep_of(data, {"tire_damping": {"min": 0.0, "max": 200.0, "points": 3}}, metrics=[metric]),
                      sweep_section)
    assert err.key == f"{job}.variables.tire_damping" and "infinite with tire_damping > 0" in err.problem


def test_a_stationary_metric_on_a_bump_says_it_needs_a_random_road():
    err = refused(sweep_of(base("quarter_car"), {"damping": {"min": 500.0, "max": 900.0, "points": 2}},
                           metrics=["stationary_rms_acceleration"]), sweep_section)
    assert "needs an iso8608 road, got 'bump'" in err.problem and "did you mean" not in err.problem
