"""Resource-exhausting and contradictory input is refused before any work
(exit 2, one line, no work started), and output folders are never left mixed."""

from __future__ import annotations

import os
import re
import signal
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from susopt.output import folder as io

ROOT = Path(__file__).resolve().parents[1]
QC = (ROOT / "configs" / "quarter_car.toml").read_text()

BAD = {
    "t_end-huge": ("[simulation]\nt_end = 1e7\n", "simulation.dt", "steps"),
    "dt-tiny": ("[simulation]\ndt = 1e-9\nt_end = 5.0\n", "simulation.dt", "steps"),
    "name-huge": ('name = "' + "x" * 200_000 + '"\n', "name", "characters"),
    "param-implausible": ("[model]\nkind = 'quarter_car'\n[model.params]\nsprung_mass = 1e300\n",
                          "model.params.sprung_mass", "plausible"),
    "iso-distance": ("[model]\nkind = 'quarter_car'\n[road]\nkind = 'iso8608'\ndistance = 1e12\n",
                     "road.distance", "between"),
    "iso-frequency": ("[model]\nkind = 'quarter_car'\n[road]\nkind = 'iso8608'\nmax_frequency = 1e6\n",
                      "road.max_frequency", "between"),
    "speed-huge": ("[model]\nkind = 'quarter_car'\n[road]\nkind = 'bump'\nspeed = 1e9\n", "road.speed", "between"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_resource_exhausting_configs_exit_2_in_one_line(case, tmp_path):
    text, key, fragment = BAD[case]
    path = tmp_path / "case.toml"
    body = text if text.startswith("[model]") else _merge(QC, text)
    path.write_text(body)
    proc = subprocess.run([sys.executable, "-m", "susopt.cli", "simulate", str(path), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and len(lines[0]) < 600, proc.stderr[:500]
    assert f": {key}: " in lines[0] and fragment in lines[0], lines[0]
    assert not (tmp_path / "o").exists()  # refused before any output


def _merge(base: str, extra: str) -> str:
    """``base`` with the tables/keys of ``extra`` replacing its own."""
    import tomllib

    data = tomllib.loads(base)
    for key, value in tomllib.loads(extra).items():
        if isinstance(value, dict):
            data.setdefault(key, {}).update(value)
        else:
            data[key] = value
    return _dump(data)


def _dump(data: dict, prefix: str = "") -> str:
    scalars = [f"{k} = {_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    tables = [_dump(v, f"{prefix}{k}.") for k, v in data.items() if isinstance(v, dict)]
    head = f"[{prefix[:-1]}]\n" if prefix else ""
    return head + "\n".join(scalars) + "\n" + "".join(tables)


def _value(v):
    if isinstance(v, str):
        return '"' + v + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return repr(v)


def test_out_that_is_a_file_fails_before_any_work(tmp_path, monkeypatch):
    from susopt import cli
    target = tmp_path / "taken"
    target.write_text("mine")

    def no_work(*args):
        raise AssertionError("the command started")

    monkeypatch.setitem(cli.COMMANDS, "tune", (no_work, "tune"))
    assert cli.main(["tune", str(ROOT / "configs" / "quarter_car.toml"), "--out", str(target)]) == 2
    assert target.read_text() == "mine"


def test_foreign_folder_is_never_replaced(tmp_path, capsys):
    from susopt.cli import main
    out = tmp_path / "notes"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    assert main(["simulate", str(ROOT / "configs" / "sdof.toml"), "--out", str(out)]) == 2
    assert "did not write" in capsys.readouterr().err
    assert (out / "thesis.tex").read_text() == "precious"


def test_files_follow_the_umask(tmp_path):
    import susopt
    old = os.umask(0o022)
    try:
        out = susopt.simulate(ROOT / "configs" / "sdof.toml").save(tmp_path / "o")
    finally:
        os.umask(old)
    for path in out.iterdir():
        assert stat.S_IMODE(path.stat().st_mode) == 0o644, path
    assert stat.S_IMODE(out.stat().st_mode) == 0o755


def test_a_second_writer_stops_at_once_naming_the_first(tmp_path):
    out = tmp_path / "o"
    with io.claim(out, "susopt sweep first.toml"):
        proc = subprocess.run([sys.executable, "-m", "susopt.cli", "simulate", str(ROOT / "configs" / "sdof.toml"),
                               "--out", str(out)], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert proc.returncode == 4
    line, = proc.stderr.strip().splitlines()
    assert f"pid {os.getpid()}" in line and "first.toml" in line


def test_a_new_set_replaces_the_old_one_whole(tmp_path):
    out = tmp_path / "o"
    with io.OutputFolder(out, "first") as folder:
        folder.text("a.txt", "old")
        folder.text("b.txt", "old")
    with io.OutputFolder(out, "second") as folder:
        folder.text("a.txt", "new")
    assert sorted(p.name for p in out.iterdir()) == [".susopt", "a.txt"]
    assert (out / "a.txt").read_text() == "new"
    assert not list(tmp_path.glob(".o.staging-*"))


def test_a_failed_run_leaves_the_previous_set(tmp_path):
    out = tmp_path / "o"
    with io.OutputFolder(out) as folder:
        folder.text("a.txt", "old")
    with pytest.raises(RuntimeError), io.OutputFolder(out) as folder:
        folder.text("a.txt", "half")
        raise RuntimeError("killed while writing")
    assert (out / "a.txt").read_text() == "old"
    assert not list(tmp_path.glob(".o.staging-*"))


KILLED = """
import sys, time
from susopt.output import folder as io
with io.OutputFolder(sys.argv[1]) as folder:
    folder.text("a.txt", "new")
    print("writing", flush=True)
    time.sleep(60)
    folder.text("b.txt", "new")
"""


def test_a_killed_run_leaves_the_previous_complete_set(tmp_path):
    out = tmp_path / "o"
    with io.OutputFolder(out) as folder:
        folder.text("a.txt", "old")
        folder.text("b.txt", "old")
    proc = subprocess.Popen([sys.executable, "-c", KILLED, str(out)], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    assert proc.stdout.readline().strip() == "writing"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert {p.name: p.read_text() for p in out.iterdir() if not p.name.startswith(".")} == {"a.txt": "old",
                                                                                          "b.txt": "old"}
    with io.OutputFolder(out) as folder:  # the next run clears the killed run's staging folder
        folder.text("c.txt", "next")
    assert not list(tmp_path.glob(".o.staging-*"))
    assert not [p for p in tmp_path.rglob("*") if p.is_file() and p.stat().st_size == 0]


# -- folders and caches ----------------------------------------------------------------------

def test_an_alias_of_out_takes_the_same_lock(tmp_path):
    """A symlink to the folder, or to one of its parents, is the same folder: a second writer stops."""
    (tmp_path / "real" / "o").mkdir(parents=True)
    (tmp_path / "alias").symlink_to(tmp_path / "real")
    (tmp_path / "parent").symlink_to(tmp_path, target_is_directory=True)
    (tmp_path / "latest").symlink_to(tmp_path / "real" / "o")
    second = ("import sys\nfrom susopt.errors import OutputBusy\nfrom susopt.output import folder\n"
              "try:\n    folder.claim(sys.argv[1]).__enter__()\nexcept OutputBusy as exc:\n    print(exc)\n")
    with io.claim(tmp_path / "real" / "o", "susopt sweep first.toml"):
        for alias in (tmp_path / "latest", tmp_path / "alias" / "o", tmp_path / "parent" / "real" / "o",
                      tmp_path / "x" / ".." / "real" / "o"):
            proc = subprocess.run([sys.executable, "-c", second, str(alias)], capture_output=True, text=True,
                                  cwd=ROOT, timeout=60)
            assert "in use by" in proc.stdout and "first.toml" in proc.stdout, (alias, proc.stdout, proc.stderr)
    assert not (tmp_path / "x").exists()


def test_a_symlinked_out_is_written_through(tmp_path):
    """The folder the link points to receives the files; the link stays a link, nothing is left beside it."""
    import susopt
    (tmp_path / "results").mkdir()
    link = tmp_path / "latest"
    link.symlink_to(tmp_path / "results" / "run1")
    (tmp_path / "results" / "run1").mkdir()
    for _ in range(2):  # a new folder, then a replaced one
        susopt.simulate(ROOT / "configs" / "sdof.toml").save(link)
        assert link.is_symlink() and (tmp_path / "results" / "run1" / "metrics.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["latest", "results"]
    assert sorted(p.name for p in (tmp_path / "results").iterdir()) == [".run1.lock", "run1"]


def test_a_dangling_symlink_out_is_refused_in_one_line(tmp_path, capsys):
    from susopt.cli import main
    link = tmp_path / "out"
    link.symlink_to(tmp_path / "gone")
    assert main(["simulate", str(ROOT / "configs" / "sdof.toml"), "--out", str(link)]) == 2
    line, = capsys.readouterr().err.strip().splitlines()
    assert "symlink" in line and "gone" in line and "leads to no folder" in line
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    assert main(["simulate", str(ROOT / "configs" / "sdof.toml"), "--out", str(loop)]) == 2
    assert "leads to no folder" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["loop", "out"]


def test_a_refused_run_creates_no_folder(tmp_path, capsys, monkeypatch):
    """Refused after the claim (export without --controller) or before it: no folder, no lock file."""
    from susopt.cli import main
    monkeypatch.chdir(tmp_path)
    for out in ("x/../new/deep/o", "o", str(tmp_path / "a" / "b")):
        assert main(["export", str(ROOT / "configs" / "quarter_car.toml"), "--out", out]) == 2
        assert "--controller" in capsys.readouterr().err
        assert list(tmp_path.iterdir()) == [], out
    assert main(["simulate", str(ROOT / "configs" / "sdof.toml"), "--out", "x/../o"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [".o.lock", "o"]  # `x` is never created


@pytest.mark.parametrize("env", ["home", "cache"])
def test_an_unwritable_cache_falls_back_with_one_notice(env, tmp_path):
    """No cache folder (HOME is a file, or SUSOPT_CACHE under a file): the command runs on
    CasADi's VM with one PerformanceWarning, and its numbers are those of the compiled run."""
    (tmp_path / "file").write_text("")
    config = tmp_path / "full_car.toml"  # a model susopt compiles, on a short horizon
    config.write_text(re.sub(r"t_end = [0-9.]+", "t_end = 1.0", (ROOT / "configs" / "full_car.toml").read_text()))
    environ = {k: v for k, v in os.environ.items() if k != "SUSOPT_CACHE"}
    environ.update({"HOME": str(tmp_path / "file")} if env == "home" else
                   {"SUSOPT_CACHE": str(tmp_path / "file" / "cache")})
    proc = subprocess.run([sys.executable, "-m", "susopt.cli", "simulate", str(config),
                           "--out", str(tmp_path / "o")], capture_output=True, text=True, cwd=ROOT, env=environ,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    notices = [l for l in proc.stderr.splitlines() if "compile cache" in l]
    assert len(notices) == 1 and notices[0].startswith("susopt: warning: cannot write the compile cache: ")
    assert "Not a directory" in notices[0] and "virtual machine" in notices[0]
    import json as _json

    import susopt
    compiled = susopt.simulate(config)  # this process: compiled, through the usual cache
    written = _json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert {key: written[key] for key in compiled.metrics} == compiled.metrics


def test_shared_library_without_a_cache_returns_none_once(tmp_path, monkeypatch, c_compiler):
    import warnings

    from susopt.errors import PerformanceWarning
    from susopt.sim import compile as native
    (tmp_path / "file").write_text("")
    monkeypatch.setenv("SUSOPT_CACHE", str(tmp_path / "file" / "cache"))
    monkeypatch.setattr(native, "_cache_notified", False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PerformanceWarning)
        assert native.shared_library("f", "double f(double x) { return x; }") is None
        assert native.shared_library("g", "double g(double x) { return x; }") is None
    assert len([w for w in caught if issubclass(w.category, PerformanceWarning)]) == 1


# -- messages --------------------------------------------------------------------------------

@pytest.mark.parametrize("argv", [
    ["sweep", "x.toml", "--workers", "x\x1b[31m\nboom"],
    ["frob\x1b]0;title\x07"],
    ["simulate"],
    ["simulate", "a.toml", "--bogus\nline", "--out"],
])
def test_a_bad_argument_is_one_safe_line(argv, capsys):
    from susopt.cli import main
    assert main(argv) == 2
    captured = capsys.readouterr()
    line, = captured.err.strip().splitlines()
    assert line.startswith("susopt: error: ") and "--help" in line and captured.out == ""
    assert all(c.isprintable() for c in line), line


def test_paths_with_control_characters_print_as_escapes(tmp_path, capsys):
    from susopt.cli import main
    out = tmp_path / "o\x1b[31m\nx"
    assert main(["simulate", str(ROOT / "configs" / "sdof.toml"), "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "\x1b" not in captured.out + captured.err
    wrote = [l for l in captured.err.splitlines() if l.startswith("wrote")]
    assert len(wrote) == 1 and "o\\x1b[31m\\nx" in wrote[0]


def test_tables_print_text_cells_safely(capsys):
    import pandas as pd

    from susopt import cli
    cli._table(pd.DataFrame({"controller": ["a\x1b[2Jb", "c\nd"], "peak\x07": [1.0, 2.0]}))
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\x07" not in out and len(out.strip().splitlines()) == 3
    assert "a\\x1b[2Jb" in out and "c\\nd" in out


@pytest.mark.parametrize("exc, words", [
    (OSError(28, "No space left on device", "/x/y.csv"), "OSError: /x/y.csv: No space left on device (ENOSPC)"),
    (PermissionError(13, "Permission denied", "/x", None, "/y"), "PermissionError: /x -> /y: Permission denied (EACCES)"),
    (ConnectionRefusedError(111, "Connection refused"), "ConnectionRefusedError: Connection refused (ECONNREFUSED)"),
    (TimeoutError("Timed out trying to connect to tcp://10.0.0.1:8786 after 30 s"),
     "TimeoutError: Timed out trying to connect to tcp://10.0.0.1:8786 after 30 s"),
    (OSError("line one\nline two"), "OSError: line one\\nline two"),
])
def test_an_os_error_is_reported_for_what_it_is(exc, words, tmp_path, monkeypatch, capsys):
    from susopt import cli

    def fails(*args):
        raise exc

    monkeypatch.setitem(cli.COMMANDS, "simulate", (fails, "simulate"))
    assert cli.main(["simulate", str(ROOT / "configs" / "sdof.toml"), "--out", str(tmp_path / "o")]) == 2
    line, = capsys.readouterr().err.strip().splitlines()
    assert line == f"susopt: error: {words}"
    assert not (tmp_path / "o").exists()


# -- no success without meaning ---------------------------------------------------------------

def test_validate_refuses_a_horizon_shorter_than_its_ladder(tmp_path, capsys):
    from susopt.cli import main
    cfg = tmp_path / "short.toml"
    cfg.write_text('[model]\nkind = "sdof"\n[model.initial]\ndisplacement = 0.1\n'
                   "[simulation]\nt_end = 0.01\ndt = 0.001\n")
    assert main(["validate", str(cfg), "--out", str(tmp_path / "o")]) == 2
    line, = capsys.readouterr().err.strip().splitlines()
    assert ": simulation.t_end: " in line and "20 steps" in line
    assert not (tmp_path / "o").exists()


def test_validate_ladder_keeps_20_steps_over_the_horizon(tmp_path):
    from susopt.config import load
    from susopt.jobs.validate.run import MIN_STEPS, ladder
    for t_end in (0.02, 0.05, 0.1, 0.3):
        cfg = tmp_path / "c.toml"
        cfg.write_text(f'[model]\nkind = "sdof"\n[simulation]\nt_end = {t_end}\ndt = 0.001\n')
        dts = ladder(load(cfg))
        assert dts[0] <= t_end / MIN_STEPS + 1e-15 and dts[0] >= 0.001


@pytest.mark.parametrize("t_end", [0.02, 0.05])
def test_validate_on_a_short_horizon_never_reports_a_wrong_order(t_end, tmp_path, capsys):
    """Near the round-off floor the RK4 errors give no order: said plainly, not 1.99."""
    import json as _json

    from susopt.cli import main
    cfg = tmp_path / "c.toml"
    cfg.write_text(f'[model]\nkind = "sdof"\n[model.initial]\ndisplacement = 0.1\n'
                   f"[simulation]\nt_end = {t_end}\ndt = 0.001\n")
    assert main(["validate", str(cfg), "--out", str(tmp_path / "o")]) == 0
    rk4 = _json.loads((tmp_path / "o" / "validation.json").read_text())["methods"]["rk4"]
    out = capsys.readouterr().out
    if rk4["asymptotic"]:
        assert abs(rk4["observed_order"] - 4) <= 0.3
    else:
        assert rk4["observed_order"] is None and "round-off floor" in rk4["order_note"]
        assert "rk4: no observed order (expected 4): the ladder is not in the asymptotic range" in out


def test_observed_order_needs_an_asymptotic_range():
    """The least-squares slope over agreeing halvings; NaN when the ladder is not in the range."""
    import numpy as np

    from susopt.jobs.validate.run import observed_order, order_note
    dts = 0.004 / 2.0 ** np.arange(8)
    clean = 1e3 * dts ** 4 + 1e-15 * (1 + 0.01 * np.arange(8))  # dt^4 down to a flat round-off plateau
    order, used = observed_order(dts, clean, 1e-16)
    assert abs(order - 4) < 0.05 and used[0] == 0 and len(used) >= 4  # the plateau tilts the finest points
    # the corner: two coarse steps of order 4, then the error grows when dt halves
    grows = np.array([5.3e-6, 3.3e-7, 4.2e-7, 2.1e-7, 1.5e-7, 3.0e-8, 2.2e-8, 6.0e-9])
    assert np.isnan(observed_order(dts, grows, 1e-13)[0])
    assert "does not fall as one power of dt" in order_note(dts, grows, 1e-13)
    # three agreeing steps, then a larger error at a finer step (over REGROWTH times): not asymptotic
    regrow = np.array([1.6e-5, 1e-6, 6.25e-8, 3e-7, 1e-7, 8e-8, 1e-8, 7e-9])
    assert np.isnan(observed_order(dts, regrow, 1e-13)[0])
    # scattered local orders (a model with kinks): no two agree
    bmw = np.array([3.855e-05, 5.316e-06, 3.546e-06, 1.508e-06, 3.125e-07, 1.829e-07, 5.826e-09, 2.800e-09])
    assert np.isnan(observed_order(dts, bmw, 7.5e-13)[0])
    # everything at the round-off floor
    assert np.isnan(observed_order(dts, np.full(8, 1e-16), 1e-15)[0])
    assert "round-off floor" in order_note(dts, np.full(8, 1e-16), 1e-15)


def test_too_few_sobol_samples_are_refused(write_toml, tmp_path, capsys):
    import numpy as np

    from susopt.analysis.sampling import SOBOL_MIN_SAMPLES, sobol_indices
    from susopt.cli import main
    text = ('[model]\nkind = "sdof"\n[forcing]\nkind = "step"\n[simulation]\nt_end = 2.0\ndt = 0.01\n'
            '[sweep]\nmethod = "sobol"\nsamples = {n}\n[sweep.variables]\ndamping = {{ min = 1.0, max = 2.0 }}\n'
            'stiffness = {{ min = 10.0, max = 20.0 }}\n')
    for n in (2, 4, 8):
        assert main(["sweep", str(write_toml(text.format(n=n))), "--out", str(tmp_path / "o")]) == 2
        line, = capsys.readouterr().err.strip().splitlines()
        assert ": sweep.samples: " in line and f"at least {SOBOL_MIN_SAMPLES} base rows, got {n}" in line
        assert not (tmp_path / "o").exists()
    with pytest.raises(ValueError, match="at least 16 base rows, got 2"):
        sobol_indices(np.arange(2 * 4, dtype=float), 2)


def test_uncertain_sobol_indices_carry_a_warning():
    """x0 + 2 x1: S1 = ST = 0.2, 0.8; from 16 base rows the intervals reach ± 0.3 (warned),
    from 2048 they stay under ± 0.1 (no warning)."""
    import warnings

    from susopt.analysis.sampling import SampledVariable, SobolPlan, sobol_indices
    from susopt.errors import AccuracyWarning
    for n, warned in ((16, True), (2048, False)):
        plan = SobolPlan([SampledVariable("a", 0, 1), SampledVariable("b", 0, 1)], n, seed=0)
        x = plan.rows(0, plan.size)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", AccuracyWarning)
            idx = sobol_indices(x[:, 0] + 2 * x[:, 1], 2, resamples=300)
        hits = [w for w in caught if issubclass(w.category, AccuracyWarning)]
        assert bool(hits) == warned and (idx["S1_conf"].max() > 0.1) == warned
        if warned:
            assert f"from {n} base rows" in str(hits[0].message) and "sweep.samples" in str(hits[0].message)
