"""report.html and run.json: every command's report holds its sections and the numbers of
its files to full precision, renders in headless Chromium without errors or requests
with every figure shown, and ``susopt report`` rebuilds it from the folder alone."""

from __future__ import annotations

import hashlib
import json
import math
import re
import shutil
from html.parser import HTMLParser
from pathlib import Path

import pytest

from susopt.cli import main
from susopt.output import report

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"

CONTROL = """
name = "control_report"
[model]
kind = "quarter_car"
[road]
kind = "bump"
height = 0.05
start = 0.1
[simulation]
t_end = 1.0
dt = 0.001
[controllers.passive]
[controllers.skyhook]
kind = "skyhook"
[controllers.lqr]
force_limit = 1500.0
"""

LIFT_OFF = """
name = "lift_off"
[model]
kind = "quarter_car"
[road]
kind = "bump"
height = 0.15
length = 1.0
speed = 15.0
[simulation]
t_end = 1.5
dt = 0.001
"""

RUNS = {  # name -> command line (config paths relative to the repository or written here)
    "simulate": ["simulate", CONFIGS / "quarter_car.toml"],
    "tune": ["tune", CONFIGS / "quarter_car.toml"],
    "sweep": ["sweep", CONFIGS / "sweep_quarter_car.toml"],
    "control": ["control", "control.toml"],
    "identify": ["identify", CONFIGS / "identify_bingham.toml"],
    "validate": ["validate", CONFIGS / "sdof.toml"],
    "frequency": ["frequency", CONFIGS / "quarter_car.toml"],
    "export": ["export", CONFIGS / "control_quarter_car.toml", "--controller", "mpc"],
    "lift_off": ["simulate", "lift_off.toml"],
}

SECTIONS = {  # command -> section anchors its report must have (besides run, warnings, files)
    "simulate": {"metrics", "comfort", "modes", "params", "figures", "config"},
    "tune": {"design", "metrics", "limits", "starts", "figures", "config"},
    "sweep": {"size", "limits", "best", "sensitivity", "figures", "config"},
    "control": {"controllers", "limits", "figures", "config"},
    "identify": {"parameters", "fit", "correlation", "params-toml", "figures", "config"},
    "validate": {"orders", "errors", "figures", "config"},
    "frequency": {"modes", "peaks", "figures", "config"},
    "export": {"vectors", "readme", "config"},
}


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """name -> output folder of every command of :data:`RUNS`, run through the CLI."""
    base = tmp_path_factory.mktemp("reports")
    (base / "control.toml").write_text(CONTROL)
    (base / "lift_off.toml").write_text(LIFT_OFF)
    out = {}
    for name, argv in RUNS.items():  # the CLI prints the warnings (and records them in run.json)
        args = [str(a if isinstance(a, Path) else base / a if a.endswith(".toml") else a) for a in argv]
        out[name] = base / name
        assert main([*args, "--out", str(out[name])]) == 0, name
    return out


# -- reading a report ------------------------------------------------------------------------

class Numbers(HTMLParser):
    """Every element with ``data-key``: (key, data-value, title, shown text); section ids;
    the classes of the rows of each section."""

    def __init__(self):
        super().__init__()
        self.cells, self.sections, self.rows, self.images = [], [], {}, []
        self._open = None  # [tag, depth, attrs, text]

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "section":
            self.sections.append(attrs["id"])
        if tag == "tr":
            self.rows.setdefault(self.sections[-1] if self.sections else "", []).append(attrs.get("class", ""))
        if tag == "img":
            self.images.append(attrs)
        if self._open is not None:
            self._open[1] += tag == self._open[0]
            if tag == "sup":
                self._open[3] += "e"
        elif "data-key" in attrs:
            self._open = [tag, 1, attrs, ""]

    def handle_endtag(self, tag):
        if self._open is not None and tag == self._open[0]:
            self._open[1] -= 1
            if self._open[1] == 0:
                attrs, text = self._open[2], self._open[3]
                self.cells.append((json.loads(attrs["data-key"]), attrs.get("data-value"), attrs.get("title"), text))
                self._open = None

    def handle_data(self, data):
        if self._open is not None:
            self._open[3] += data


def parse(folder: Path) -> Numbers:
    numbers = Numbers()
    numbers.feed((folder / report.REPORT).read_text(encoding="utf-8"))
    return numbers


def lookup(folder: Path, key: list):
    """The value at ``key`` (file name, then JSON keys, or CSV row and column) in ``folder``."""
    name, *path = key
    if name.endswith(".csv"):
        import pandas as pd
        frame = pd.read_csv(folder / name)
        value = frame[path[1]].iloc[path[0]]
        return None if isinstance(value, float) and math.isnan(value) else value.item()
    value = json.loads((folder / name).read_text())
    for k in path:
        value = value[k]
    return value


def shown_value(text: str) -> tuple[float, float]:
    """A number as :func:`susopt.output.report.number` shows it, back to a float, and half a unit of
    its last digit shown (the rounding it went through)."""
    text = text.strip().replace(",", "").replace("\u2212", "-").replace("\u00d710e", "e")
    mantissa, _, power = text.partition("e")
    decimals = len(mantissa.partition(".")[2])
    return float(text), 0.5 * 10.0 ** (int(power or 0) - decimals)


# -- the numbers ------------------------------------------------------------------------------

@pytest.mark.parametrize("name", list(SECTIONS))
def test_every_number_of_the_report_is_the_files_number(folders, name):
    """Each number carries its source; its full-precision value equals the file's to the
    last bit and the shown text is that value (in mm or ms where so scaled) to 4 digits."""
    folder, numbers = folders[name], parse(folders[name])
    assert numbers.cells, name
    for key, value, title, text in numbers.cells:
        expected = lookup(folder, key)
        if value is None:  # None/NaN in the file: shown as a dash
            assert expected is None and text.strip() == "–", (key, text)
            continue
        assert float(value) == expected and title == value, (key, value, expected)
        shown, rounding = shown_value(text)
        assert any(abs(shown - expected * f) <= rounding * (1 + 1e-9) for f in (1.0, 1e3)), (key, text, expected)


@pytest.mark.parametrize("name", list(SECTIONS))
def test_the_report_of_each_command_has_its_sections(folders, name):
    numbers = parse(folders[name])
    assert {"run", "warnings", "files"} | SECTIONS[name] <= set(numbers.sections), numbers.sections
    pngs = sorted(p.name for p in folders[name].glob("*.png"))
    assert sorted(i["alt"] for i in numbers.images) == pngs
    assert all(i["src"].startswith("data:image/png;base64,") for i in numbers.images)
    html = (folders[name] / report.REPORT).read_text()
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:|//|file:)""", html), "an external reference"


def test_the_tuned_quarter_car_limits_are_marked_active_or_met(folders):
    """configs/quarter_car.toml: the tuned design sits on the tyre-load limit (a lower limit)
    and within the travel limit; the report marks each row so."""
    folder = folders["tune"]
    limits = json.loads((folder / "result.json").read_text())["constraints"]
    tyre = limits["min_tire_load_ratio"]
    assert abs(tyre["value"] - tyre["lower_limit"]) <= report.ACTIVE * tyre["lower_limit"]
    travel = limits["max_compression_travel"]
    assert travel["value"] < travel["limit"] * (1 - report.ACTIVE)
    expected = ["active" if abs(c["value"] - c.get("limit", c.get("lower_limit"))) <= report.ACTIVE
                * abs(c.get("limit", c.get("lower_limit"))) else "" for c in limits.values()]
    assert parse(folder).rows["limits"] == ["", *expected]  # header row, then one per limit


def test_sweep_report_lists_the_best_design_first(folders):
    """The first of the best designs is sweep.json's best; the list is sorted and within the limits."""
    folder = folders["sweep"]
    summary = json.loads((folder / "sweep.json").read_text())
    cells = [c for c in parse(folder).cells if c[0][0] == "sweep.csv"]
    metric = [float(v) for k, v, _, _ in cells if k[2] == summary["best_metric"]]
    assert metric[0] == summary["best"][summary["best_metric"]] and metric == sorted(metric)
    assert len(metric) == report.TOP_DESIGNS


def test_frequency_peaks_are_the_grid_maxima():
    """peaks(): local maxima of |H| of a mass-spring-damper, the largest (the resonance
    at f_n sqrt(1 - 2 zeta^2) within a grid step) first."""
    import numpy as np
    f = np.linspace(0.1, 10.0, 2001)
    fn, zeta = 2.0, 0.1
    r = f / fn
    mag = 1 / np.sqrt((1 - r**2) ** 2 + (2 * zeta * r) ** 2)
    found = report.peaks(f.tolist(), mag.tolist())
    assert found == [int(np.argmax(mag))]
    assert abs(f[found[0]] - fn * math.sqrt(1 - 2 * zeta**2)) <= f[1] - f[0]
    assert report.peaks([0.0, 1.0, 2.0], [3.0, 2.0, 1.0]) == []  # a maximum at the grid's end is no peak


@pytest.mark.parametrize("value, text", [
    (0.02849824017182578, "0.02850"), (16976.17143052073, "16,976"), (2361.655, "2,362"),
    (1.0378767907603947e-08, "1.038\u00d710<sup>-8</sup>".replace("-", "\u2212")),
    (2906532.871372401, "2.907\u00d710<sup>6</sup>"), (-0.0725, "\u22120.07250"), (0.99999999, "1.000"),
    (0.0, "0"), (None, "–"), (float("nan"), "–"), (10000, "10,000"), (True, "yes")])
def test_numbers_are_shown_to_four_significant_digits(value, text):
    assert report.number(value) == text


def test_lengths_and_times_are_shown_in_mm_and_ms_only_when_all_fit():
    assert report.scale("m", [0.0285, 0.04]) == ("mm", 1e3)
    assert report.scale("m", [0.0285, 1.2]) == ("m", 1.0)
    assert report.scale("m", [1e-13]) == ("m", 1.0)  # an integration error stays in m
    assert report.scale("s", [0.0005, 0.002]) == ("ms", 1e3)
    assert report.scale("s", [2.5]) == ("s", 1.0)
    assert report.scale("", [1.0]) == ("\u2013", 1.0)


# -- run.json ---------------------------------------------------------------------------------

def test_run_json_records_the_config_as_given_versions_and_the_run(folders):
    import casadi
    import numpy
    import scipy
    run = json.loads((folders["tune"] / report.RUN).read_text())
    config = CONFIGS / "quarter_car.toml"
    assert run["command"] == "tune" and run["command_line"][:3] == ["susopt", "tune", str(config)]
    assert run["config_text"] == config.read_text()
    assert run["config_sha256"] == hashlib.sha256(config.read_bytes()).hexdigest()
    assert run["versions"]["casadi"] == casadi.__version__ and run["versions"]["numpy"] == numpy.__version__
    assert run["versions"]["scipy"] == scipy.__version__
    assert re.fullmatch(r"\d+\.\d+\.\d+", run["versions"]["ipopt"])
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\+00:00", run["date_utc"])
    solver_time = json.loads((folders["tune"] / "result.json").read_text())["solver"]["wall_time"]
    assert run["wall_time_s"] > solver_time  # the whole command: load, compile, tune, re-simulate
    assert run["warnings"] == []


def test_warnings_of_the_run_reach_run_json_and_the_report(folders):
    """The CLI records the warnings raised during the command (they are still printed)."""
    run = json.loads((folders["lift_off"] / report.RUN).read_text())
    assert any("lift off" in w["message"] and w["category"] == "PhysicsWarning" for w in run["warnings"])
    html = (folders["lift_off"] / report.REPORT).read_text()
    warnings_section = html.split('id="warnings"')[1].split("</section>")[0]
    assert "PhysicsWarning: min_tire_load_ratio" in warnings_section
    sweep = (folders["sweep"] / report.REPORT).read_text().split('id="warnings"')[1].split("</section>")[0]
    assert "settling_time is NaN for 67 of 1,053 designs" in sweep  # read from sweep.json


def test_a_save_from_python_records_what_it_knows(tmp_path):
    """Outside the CLI: the config file of the result, no command line; inside
    report.recording the warnings and the wall time of the block too."""
    import warnings

    import susopt
    out = susopt.simulate(CONFIGS / "sdof.toml").save(tmp_path / "api")
    run = json.loads((out / report.RUN).read_text())
    assert run["config_file"] == str(CONFIGS / "sdof.toml") and run["command_line"] is None
    with pytest.warns(UserWarning, match="a notice of the study"), report.recording(CONFIGS / "sdof.toml") as record:
        warnings.warn("a notice of the study", UserWarning)  # recorded, and still shown (here: to pytest)
        susopt.simulate(CONFIGS / "sdof.toml").save(tmp_path / "recorded")
    run = json.loads((tmp_path / "recorded" / report.RUN).read_text())
    assert run["warnings"] == [{"category": "UserWarning", "message": "a notice of the study"}] == record.warnings
    assert run["wall_time_s"] > 0


# -- susopt report ----------------------------------------------------------------------------

def test_susopt_report_rebuilds_the_same_page_from_the_folder_alone(folders, tmp_path, capsys):
    """Copied elsewhere (nothing else to read), the folder's report rebuilds byte for byte."""
    for name in ("tune", "sweep"):
        copy = tmp_path / name
        shutil.copytree(folders[name], copy)
        (copy / report.REPORT).unlink()
        assert main(["report", str(copy)]) == 0
        assert (copy / report.REPORT).read_bytes() == (folders[name] / report.REPORT).read_bytes()
    assert "report.html" in capsys.readouterr().err


def test_susopt_report_refuses_a_folder_that_is_not_an_output_folder(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("mine")
    (tmp_path / "killed").mkdir()
    (tmp_path / "killed" / ".susopt").write_text('{"command": "work", "files": []}\n')
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / ".susopt").write_text('{"command": "simulate", "files": ["run.json"]}\n')
    (tmp_path / "broken" / report.RUN).write_text("{not json")
    for name, message in (("missing", "no such folder"), ("empty", "not a susopt output folder"),
                          ("mine", "susopt did not write"), ("killed", "no finished run"),
                          ("broken", "run.json: not a JSON file susopt wrote")):
        assert main(["report", str(tmp_path / name)]) == 2, name
        err = capsys.readouterr().err
        assert err.startswith("susopt: error: ") and message in err and err.count("\n") == 1, err
    assert not (tmp_path / "missing").exists() and (tmp_path / "mine" / "notes.txt").read_text() == "mine"


# -- in a browser -----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def browser():
    from browser import Browser
    with Browser() as b:
        yield b


@pytest.mark.parametrize("name", list(SECTIONS))
def test_report_renders_in_chromium_without_errors_and_shows_every_figure(folders, browser, name):
    page = browser.render(folders[name] / report.REPORT)
    assert page["errors"] == [] and page["requests"] == []
    pngs = sorted(p.name for p in folders[name].glob("*.png"))
    assert sorted(i["alt"] for i in page["images"]) == pngs
    for image in page["images"]:
        assert image["decoded"] and image["natural"] > 0 and image["shown"] > 0, image


def test_the_browser_check_sees_a_broken_page(browser, tmp_path):
    """The check itself: an image that does not decode and a script error are caught."""
    page = tmp_path / "broken.html"
    page.write_text('<!DOCTYPE html><html><body><img alt="x" src="data:image/png;base64,AAAA">'
                    "<script>undefined_function()</script></body></html>")
    seen = browser.render(page)
    assert seen["errors"] and not seen["images"][0]["decoded"] and seen["images"][0]["natural"] == 0
