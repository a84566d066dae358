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
import pandas as pd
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
    with pytest.warns(susopt.AccuracyWarning, match="the residuals are not white"):
        result = susopt.identify(tables)
    assert result.converged
    assert result.validation["force"]["r2"] > 0.95
    # coloured residuals: the robust standard errors are larger than the white-noise ones
    assert all(p["std_error_robust"] > 1.5 * p["std_error"] for p in result.parameters.values())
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
    # the command names the damper model it puts on the car, on the command line and in control.json
    code, _, err = run_cli("control", control)
    assert code == 0, err
    assert "controllers.mr: the damper is the identified Bingham model" in err
    notes = json.loads((folder / "control.json").read_text())["notes"]
    assert notes[0].startswith("mr: the damper is the identified Bingham model") and "params.toml" in notes[0]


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
@pytest.mark.parametrize("chunk_rows", [100_000, 3])  # the record is streamed: errors found across chunks too
def test_bad_data_exits_2_with_one_line(case, expected, chunk_rows, write_toml, run_cli, tmp_path, monkeypatch):
    monkeypatch.setattr("susopt.jobs.identify.data.CHUNK_ROWS", chunk_rows)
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


def _good_config(write_toml, tmp_path, text=GOOD, name="rig.csv", window="[0.0, 0.007]", validation="[0, 0.007]"):
    data = _write_csv(tmp_path, text, name)
    config = _bingham_toml(data, window).replace("window = [1.6, 3.0]", f"window = {validation}")
    return write_toml(config.replace(f'data = "{data}"', f"data = {json.dumps(str(data))}"), "case"), data


@pytest.mark.parametrize("magnitude", ["1e308", "1e200", "-1.7e308"])
def test_forces_whose_squares_overflow_exit_3_naming_the_cause(magnitude, write_toml, run_cli, tmp_path):
    """Finite forces whose squares overflow float64: exit 3 with the reason, no output (never "converged")."""
    rows = [f"{0.001 * i},{0.01 * i},1.0,0.0,{magnitude if i % 2 else 10.0}" for i in range(8)]
    config, _ = _good_config(write_toml, tmp_path, "t,D,V,Y,F\n" + "\n".join(rows) + "\n")
    code, out, err = run_cli("identify", config)
    assert code == 3, (out, err)
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "the sum of squared residuals is inf: the squares overflow (the measured force reaches" in err
    assert "nothing is written" in err and not (tmp_path / "out" / "identified.json").exists()


def test_a_validation_window_that_overflows_exits_3(write_toml, run_cli, tmp_path):
    """A meaningful fit but a validation window whose forces overflow: exit 3 naming the validation."""
    rows = [f"{0.001 * i},{0.01 * i},{1.0 + 0.3 * np.sin(i)},{0.5 * (i % 3)},{10.0 + i}" for i in range(40)]
    rows[30:] = [r.rsplit(",", 1)[0] + ",1e300" for r in rows[30:]]
    config, _ = _good_config(write_toml, tmp_path, "t,D,V,Y,F\n" + "\n".join(rows) + "\n", window="[0, 0.025]",
                             validation="[0.03, 0.039]")
    code, out, err = run_cli("identify", config)
    assert code == 3 and err.count("\n") == 1, (out, err)
    assert "validation force: rmse = inf" in err


def test_a_directory_as_data_is_named_a_directory(write_toml, run_cli, tmp_path):
    (tmp_path / "records.csv").mkdir()
    config = write_toml(_bingham_toml(tmp_path / "records.csv"), "dir")
    code, _, err = run_cli("identify", config)
    assert code == 2 and err.count("\n") == 1
    assert "identify.data: " in err and "records.csv' is a directory, not a data file" in err


def test_a_data_file_name_with_a_newline_and_a_table_keeps_params_toml_valid(write_toml, run_cli, tmp_path):
    """The data file's name goes into a params.toml comment escaped: a newline and
    `[model]` in it cannot add lines to the file; printed messages escape it too."""
    name = 'rig\n[model]\nkind = "evil"\n\x1b[31m.csv'
    rows = [f"{0.001 * i},{0.01 * i},{1.0 + 0.3 * np.sin(i)},{0.5 * (i % 3)},{10.0 + 5 * np.sin(i)}" for i in range(40)]
    config, data = _good_config(write_toml, tmp_path, "t,D,V,Y,F\n" + "\n".join(rows) + "\n", name=name,
                                window="[0, 0.039]", validation="[0, 0.039]")
    run_cli("identify", config)
    text = (tmp_path / "out" / "params.toml").read_text()
    params = tomllib.loads(text)
    assert params["model"]["kind"] == "bingham" and set(params) == {"model", "damper"}
    assert "\x1b" not in text and "\\n[model]\\n" in text.splitlines()[0]
    assert json.loads((tmp_path / "out" / "identified.json").read_text())["data"]["file"] == str(data)
    absent = tmp_path / name.replace("rig", "none")
    missing = write_toml(_bingham_toml(absent).replace(f'data = "{absent}"', f"data = {json.dumps(str(absent))}"),
                         "missing")
    code, _, err = run_cli("identify", missing)
    assert code == 2 and err.count("\n") == 1 and "\x1b" not in err and "\\n[model]" in err


def test_a_record_beyond_the_memory_budget_is_refused_before_it_is_read(write_toml, run_cli, tmp_path, monkeypatch):
    """The kept samples times the bytes an identification needs per sample are checked
    against susopt.config.budget.MEMORY from the file size and the first chunk, before
    the rest of the file is parsed (exit 2 naming identify.data)."""
    from susopt.jobs.identify import data
    n = 30_000
    t = np.arange(n) * 1e-3
    frame = pd.DataFrame({"t": t, "D": np.sin(t), "V": np.cos(t), "Y": 0.0, "F": 10 * np.cos(t)})
    path = tmp_path / "long.csv"
    frame.to_csv(path, index=False)
    chunks = []
    real = data._increasing
    monkeypatch.setattr(data, "_increasing", lambda t, *a: (chunks.append(t.size), real(t, *a)))
    monkeypatch.setattr(data, "CHUNK_ROWS", 1000)
    monkeypatch.setattr("susopt.config.budget.MEMORY", 50 * 2**20)  # 50 MiB: about 2,800 Bingham samples
    config = write_toml(_bingham_toml(path, "[0.0, 29.0]"), "long")
    code, _, err = run_cli("identify", config)
    assert code == 2 and err.count("\n") == 1
    assert "identify.data: about 29,00" in err and "beyond the memory budget of 0.0488 GiB" in err, err
    assert chunks == []  # refused on the first chunk, before any was checked
    chunks.clear()
    short = write_toml(_bingham_toml(path, "[0.0, 1.0]").replace("window = [1.6, 3.0]", "window = [1.0, 2.0]"))
    code, _, err = run_cli("identify", short)
    assert code == 0, err
    assert sum(chunks) == 2 * n  # streamed whole (every cell checked) for the fit and the validation window


def test_only_the_used_columns_are_parsed(write_toml, run_cli, tmp_path):
    """An unused column of text (or a ragged one) does not matter: only the used columns are read."""
    rows = [f"{0.001 * i},{0.01 * i},{1.0 + 0.3 * np.sin(i)},{0.5 * (i % 3)},{10.0 + 5 * np.sin(i)},note {i}"
            for i in range(40)]
    config, _ = _good_config(write_toml, tmp_path, "t,D,V,Y,F,comment\n" + "\n".join(rows) + "\n",
                             window="[0, 0.039]", validation="[0, 0.039]")
    code, _, err = run_cli("identify", config)
    assert code == 0, err
