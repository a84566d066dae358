"""susopt identify on the shipped excerpt of a real MR damper record, the files
it writes, the bridge to susopt control, and bad data (exit 2, one line) /
no convergence (exit 3, files written).

Excerpt: S. Dyke, "Prototype MR Damper Characterization Tests Using White
Noise", NEES-2012-1158, Experiment 3, DesignSafe-CI, DOI 10.4231/D3V11VM6X
(see tests/data/README.md)."""

from __future__ import annotations

import json
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest

import susopt

EXCERPT = Path(__file__).parent / "data" / "mr_damper_ranran50_excerpt.csv"


def _bingham_toml(data=EXCERPT, window="[0.0, 1.0]", extra="", inputs=None, outputs=None):
    inputs = inputs or ('displacement = { column = "D", scale = 0.01 }\n'
                        'velocity = { column = "V", scale = 0.01 }\nvoltage = { column = "Y" }')
    outputs = outputs or 'force = { column = "F" }'
    return textwrap.dedent(f"""\
        [model]
        kind = "bingham"
        [identify]
        data = "{data}"
        window = {window}
        {extra}
        [identify.inputs]
        """) + inputs + "\n[identify.outputs]\n" + outputs + textwrap.dedent("""
        [identify.variables]
        c0_a = [10.0, 1.0e5]
        c0_b = [-1.0e5, 1.0e5]
        fc_a = [0.0, 1.0e4]
        fc_b = [-1.0e4, 1.0e4]
        f0 = [-1.0e3, 1.0e3]
        eta = [1.0, 1.0e4]
        [identify.validation]
        window = [1.6, 3.0]
        warmup = 0.1
        """)


def test_real_excerpt_spencer_fit_and_validation(tmp_path):
    """Spencer model, 11 parameters, fitted on 0.6 s of the real record, validated on 1.4 s unseen."""
    tables = tomllib.loads((Path(__file__).parents[1] / "configs" / "identify_mr_damper.toml").read_text())
    tables["identify"].update(data=str(EXCERPT), window=[0.0, 0.6])
    # start from the estimate on the full record (docs/identify.md): a few iterations
    tables["model"]["params"].update(c0a=1698.0, c0b=624.0, c1a=70900.0, c1b=1.0, x0=0.193, alpha_a=9230.0,
                                     alpha_b=18750.0, gamma=5.04e6, beta=-4.10e6, eta=119.7)
    result = susopt.identify(tables)
    assert result.converged
    assert result.validation["force"]["r2"] > 0.95
    assert result.validation["force"]["rmse"] < 170.0
    assert result.fit["force"]["whiteness"]["white"] is False  # model error: coloured residuals
    # the preload offset is found near the known -120 N region (accumulator)
    assert -200 < -result.values["k1"] * result.values["x0"] < -50
    out = result.save(tmp_path / "out")
    written = {p.name for p in out.iterdir() if not p.name.startswith(".")}
    assert written == {"identified.json", "fit.csv", "validation.csv", "fit.png", "params.toml", "report.html",
                       "run.json"}
    doc = json.loads((out / "identified.json").read_text())
    assert doc["status"] == "optimal" and set(doc["parameters"]) == set(tables["identify"]["variables"])
    assert doc["units"]["parameters.c0a"] == "N s/m"
    params = tomllib.loads((out / "params.toml").read_text())
    assert params["model"]["params"]["c0a"] == pytest.approx(result.values["c0a"])
    assert params["damper"]["c0_a"] >= 0 and params["damper"]["eta"] == pytest.approx(result.values["eta"])


def test_bingham_cli_files_and_control_bridge(write_toml, run_cli, tmp_path):
    config = write_toml(_bingham_toml(), "bingham")
    code, out, err = run_cli("identify", config)
    assert code == 0, err
    folder = tmp_path / "out"
    doc = json.loads((folder / "identified.json").read_text())
    assert doc["fit"]["force"]["r2"] > 0.85 and doc["validation"]["force"]["r2"] > 0.85
    frame = __import__("pandas").read_csv(folder / "fit.csv")
    assert {"t", "force.measured", "force.simulated", "force.residual"} <= set(frame.columns)
    assert np.allclose(frame["force.residual"], frame["force.simulated"] - frame["force.measured"])
    # susopt control takes the identified damper from params.toml
    control = write_toml(f"""
        [model]
        kind = "quarter_car"
        [road]
        kind = "bump"
        height = 0.05
        length = 2.0
        speed = 10.0
        [simulation]
        t_end = 1.0
        [controllers.mr]
        kind = "mr_damper"
        params = "{folder / 'params.toml'}"
        """, "control")
    from susopt.jobs.control.run import section
    damper = section(susopt.load(control))[0].actuator
    assert damper.c0_a == pytest.approx(doc["parameters"]["c0_a"]["value"])
    assert damper.fc_b == pytest.approx(doc["parameters"]["fc_b"]["value"])


def test_no_convergence_exits_3_with_files(write_toml, run_cli, tmp_path):
    config = write_toml(_bingham_toml(extra="max_iterations = 1"), "short")
    code, _, err = run_cli("identify", config)
    assert code == 3 and "did not converge" in err
    doc = json.loads((tmp_path / "out" / "identified.json").read_text())
    assert doc["status"] == "not_converged" and doc["parameters"]["c0_a"]["value"] > 0


def _write_csv(tmp_path, text, name="bad.csv"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


GOOD = """\
t,D,V,Y,F
0.0,0.0,1.0,0.0,10.0
0.001,0.01,1.0,0.0,12.0
0.002,0.02,1.0,0.0,13.0
0.003,0.03,1.0,0.0,14.0
0.004,0.04,1.0,0.0,15.0
0.005,0.05,1.0,0.0,16.0
0.006,0.06,1.0,0.0,17.0
0.007,0.07,1.0,0.0,18.0
"""


@pytest.mark.parametrize("case, expected", [
    ("missing_file", "identify.data: no such data file"),
    ("missing_column", "identify.outputs.force.column: bad.csv has no column 'Fx'"),
    ("nan", "identify.outputs.force.column: column 'F' of bad.csv, line 3: is not a finite number ('nan')"),
    ("text", "identify.inputs.voltage.column: column 'Y' of bad.csv, line 4: is not a finite number ('abc')"),
    ("empty_cell", "column 'V' of bad.csv, line 2: is empty"),
    ("time", "identify.time: column 't' of bad.csv is not strictly increasing at line 4"),
    ("empty_window", "identify.window: [0.0031, 0.0035] s holds no samples"),
    ("outside", "identify.window: [5, 6] s is outside the record"),
    ("few_samples", "identify.window: [0, 0.002] s holds 3 samples for 6 estimated parameters"),
    ("zero_scale", "identify.inputs.displacement.scale: must be nonzero"),
])
def test_bad_data_exits_2_with_one_line(case, expected, write_toml, run_cli, tmp_path):
    text, window, inputs, outputs = GOOD, "[0.0, 0.007]", None, None
    data = _write_csv(tmp_path, text)
    if case == "missing_file":
        data = tmp_path / "nothere.csv"
    elif case == "missing_column":
        outputs = 'force = { column = "Fx" }'
    elif case == "nan":
        data = _write_csv(tmp_path, GOOD.replace("0.001,0.01,1.0,0.0,12.0", "0.001,0.01,1.0,0.0,nan"))
    elif case == "text":
        data = _write_csv(tmp_path, GOOD.replace("0.002,0.02,1.0,0.0", "0.002,0.02,1.0,abc"))
    elif case == "empty_cell":
        data = _write_csv(tmp_path, GOOD.replace("0.0,0.0,1.0,0.0,10.0", "0.0,0.0,,0.0,10.0"))
    elif case == "time":
        data = _write_csv(tmp_path, GOOD.replace("0.002,", "0.0005,"))
    elif case == "empty_window":
        window = "[0.0031, 0.0035]"
    elif case == "outside":
        window = "[5, 6]"
    elif case == "few_samples":
        window = "[0, 0.002]"
    elif case == "zero_scale":
        inputs = ('displacement = { column = "D", scale = 0.0 }\nvelocity = { column = "V" }\n'
                  'voltage = { column = "Y" }')
    text = _bingham_toml(data, window, inputs=inputs, outputs=outputs)
    text = text.replace("window = [1.6, 3.0]", "window = [0, 0.007]")
    config = write_toml(text, "bad")
    code, out, err = run_cli("identify", config)
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert expected in err, err
