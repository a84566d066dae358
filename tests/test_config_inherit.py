"""Config inheritance (``extends``): merge semantics, chains, cycles, errors naming
the file that wrote the key, the identify configs, run.json, and the shipped example
equal to its base with the override applied."""

from __future__ import annotations

import json
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest

import susopt
from susopt.config import inherit
from susopt.config.load import FILE_KEYS, load
from susopt.config.schema import SCHEMAS
from susopt.errors import ConfigError
from susopt.jobs.identify.spec import load as load_identify
from susopt.jobs.tune import spec as tune_spec

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"

BASE = """
name = "base"
[model]
kind = "quarter_car"
[model.params]
damping = 1500.0
sprung_mass = 300.0
[road]
kind = "bump"
height = 0.05
length = 2.0
[simulation]
t_end = 1.0
dt = 0.001
[tune]
objective = "peak_displacement"
[tune.variables]
damping = [500.0, 5000.0]
spring_stiffness = [10000.0, 40000.0]
"""


@pytest.fixture
def files(tmp_path):
    """``files(name=text, ...) -> {name: Path}``: TOML files in one temp folder (or sub-folders)."""
    def write(**texts):
        out = {}
        for name, text in texts.items():
            path = tmp_path / f"{name.replace('__', '/')}.toml"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(textwrap.dedent(text))
            out[name] = path
        return out
    return write


def error_of(path, loader=load) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        loader(path)
    return info.value


# -- merge semantics ---------------------------------------------------------------------

def test_tables_merge_key_by_key_the_child_winning(files):
    f = files(base=BASE, child="""
        extends = "base.toml"
        [model.params]
        damping = 2500.0
        [road]
        height = 0.03
        """)
    child, base = load(f["child"]), load(f["base"])
    assert child.params["damping"] == 2500.0 and child.params["sprung_mass"] == 300.0
    assert child.excitation.height == 0.03 and child.excitation.length == base.excitation.length
    assert child.t_end == 1.0 and child.tables["tune"] == base.tables["tune"]
    assert child.files == (f["child"], f["base"]) and base.files == (f["base"],)


def test_lists_are_replaced_whole_and_a_new_kind_replaces_the_table(files):
    f = files(base=BASE + '[model.spring]\nkind = "table"\ncompression = [-0.1, 0.0, 0.1]\n'
              'force = [0.0, 3000.0, 6000.0]\n', child="""
        extends = "base.toml"
        [model.spring]
        compression = [-0.1, 0.1]
        force = [-1000.0, 6000.0]
        [road]
        kind = "sine"
        height = 0.01
        frequency = 2.0
        [tune.variables]
        damping = [800.0, 900.0]
        """)
    source = inherit.read(f["child"])
    assert source.data["model"]["spring"] == {"kind": "table", "compression": [-0.1, 0.1], "force": [-1000.0, 6000.0]}
    assert source.data["road"] == {"kind": "sine", "height": 0.01, "frequency": 2.0}  # no bump keys left
    assert source.data["tune"]["variables"] == {"damping": [800.0, 900.0], "spring_stiffness": [10000.0, 40000.0]}
    assert load(f["child"]).excitation.kind == "sine"


def test_name_is_not_inherited_and_extends_is_not_kept(files):
    f = files(base=BASE, study='extends = "base.toml"\n')
    config = load(f["study"])
    assert config.name == "study"  # its own file stem, not the base's name
    assert "extends" not in inherit.read(f["study"]).data
    assert load(files(named='extends = "base.toml"\nname = "mine"\n')["named"]).name == "mine"


def test_a_chain_of_three_files_and_relative_paths_from_each_file(files):
    f = files(base=BASE, mid__mid="""
        extends = "../base.toml"
        [model.params]
        damping = 2000.0
        sprung_mass = 350.0
        """, studies__deep__leaf="""
        extends = "../../mid/mid.toml"
        [model.params]
        damping = 3000.0
        """)
    config = load(f["studies__deep__leaf"])
    assert (config.params["damping"], config.params["sprung_mass"]) == (3000.0, 350.0)
    assert config.excitation.height == 0.05
    assert [p.name for p in config.files] == ["leaf.toml", "mid.toml", "base.toml"]


def test_a_dict_extends_relative_to_the_working_directory(files, monkeypatch):
    f = files(base=BASE)
    monkeypatch.chdir(f["base"].parent)
    config = load({"extends": "base.toml", "model": {"params": {"damping": 999.0}}})
    assert config.params["damping"] == 999.0 and config.params["sprung_mass"] == 300.0


# -- refused chains ------------------------------------------------------------------------

def test_a_cycle_is_refused_naming_both_files(files):
    f = files(a='extends = "b.toml"\n' + BASE, b='extends = "a.toml"\n')
    error = error_of(f["a"])
    assert error.key == "extends" and "a cycle" in error.problem
    assert "a.toml" in str(error) and "b.toml" in str(error)
    longer = files(c='extends = "d.toml"\n', d='extends = "e.toml"\n', e='extends = "d.toml"\n')
    error = error_of(longer["c"])
    assert error.file == str(longer["e"]) and "d.toml" in error.problem and "e.toml" in str(error)
    assert "cannot extend itself" in error_of(files(me='extends = "me.toml"\n')["me"]).problem


def test_a_missing_or_bad_base_names_the_file_that_extends_it(files):
    error = error_of(files(child='extends = "nowhere.toml"\n')["child"])
    assert (Path(error.file).name, error.key) == ("child.toml", "extends") and "no such file" in error.problem
    assert "nowhere.toml" in error.problem
    error = error_of(files(child2="extends = 3\n")["child2"])
    assert error.key == "extends" and "must be the file name of a config" in error.problem
    f = files(broken="[model\n", child3='extends = "broken.toml"\n')
    error = error_of(f["child3"])
    assert error.file == str(f["broken"]) and "TOML syntax error" in error.problem


# -- errors name the file where the key was written ------------------------------------------

@pytest.mark.parametrize("base, child, where, key", [
    # a misspelt key in the base: the base, at its key path
    (BASE.replace("sprung_mass = 300.0", "dampng = 1.0"), "", "base", "model.params.dampng"),
    # a wrong value inherited from the base
    (BASE.replace("t_end = 1.0", "t_end = -1.0"), "", "base", "simulation.t_end"),
    # the same kind of mistakes written in the child
    (BASE, "[model.params]\ndampng = 1.0\n", "child", "model.params.dampng"),
    (BASE, "[road]\nlength = -1.0\n", "child", "road.length"),
    # a job table, parsed when the job asks for it: still named in the base
    (BASE + "[tune.constraints]\nmax_suspension_travl = 0.04\n", "", "base", "tune.constraints.max_suspension_travl"),
    (BASE.replace('damping = [500.0, 5000.0]', 'damping = [5000.0, 500.0]'), "[tune]\nstarts = 2\n", "base",
     "tune.variables.damping"),
], ids=["base-unknown-key", "base-bad-value", "child-unknown-key", "child-bad-value", "base-job-table",
        "base-job-bounds"])
def test_errors_name_the_file_that_wrote_the_key(files, base, child, where, key):
    f = files(base=base, child='extends = "base.toml"\n' + child)
    with pytest.raises(ConfigError) as info:
        tune_spec.section(susopt.load(f["child"]))
    assert info.value.file == str(f[where]) and info.value.key == key, str(info.value)
    assert str(info.value).startswith(f"{f[where]}: {key}: ")


def test_a_missing_key_is_named_in_the_file_whose_table_lacks_it(files):
    f = files(base='[model]\nkind = "quarter_car"\n[road]\nkind = "bump"\nheight = 0.05\n',
              child='extends = "base.toml"\n[road]\nkind = "step"\n')
    # the child replaced [road] (a new kind) without its required keys: the child is named
    source = inherit.read(f["child"])
    assert source.origin("road.height") == f["child"] and source.origin("model.kind") == f["base"]
    assert source.origin("model.params.damping") == f["base"]  # a key nobody wrote: the table's file


# -- file names written in a base stay pointing at the same file ------------------------------

def test_identify_configs_extend_and_data_files_stay_relative_to_their_file(files):
    base = CONFIGS / "identify_mr_damper.toml"
    f = files(studies__refit=f"""
        extends = "{base}"
        [identify]
        window = [0.0, 1.0]
        """)
    child, parent = load_identify(f["studies__refit"]), load_identify(base)
    assert child.record.path.resolve() == parent.record.path.resolve()  # ../tests/data from configs/, not studies/
    assert child.record.window == (0.0, 1.0) and parent.record.window == (0.0, 1.5)
    assert [p.name for p in child.files] == ["refit.toml", "identify_mr_damper.toml"]
    assert [v.name for v in child.variables] == [v.name for v in parent.variables]
    error = error_of(files(bad=f'extends = "{base}"\n[identify.variables]\nc0a = [1.0, 2.0]\n')["bad"],
                     load_identify)
    assert Path(error.file).name == "bad.toml" and error.key == "identify.variables.c0a"


def test_an_inherited_identify_error_names_the_base(files):
    f = files(base=(CONFIGS / "identify_mr_damper.toml").read_text().replace(
        'time = "t"', 'time = "tt"').replace("../tests", str(ROOT / "tests")), child='extends = "base.toml"\n')
    error = error_of(f["child"], load_identify)
    assert error.file == str(f["base"]) and error.key == "identify.time" and "no column 'tt'" in error.problem


def test_rebase_of_the_controllers_params_file(files):
    f = files(kit__base=BASE + '[controllers.mr]\nkind = "mr_damper"\nparams = "fit/params.toml"\n',
              study='extends = "kit/base.toml"\n')
    source = inherit.read(f["study"])
    source.rebase(FILE_KEYS)
    assert source.data["controllers"]["mr"]["params"] == "kit/fit/params.toml"
    assert inherit.read(f["kit__base"]).data["controllers"]["mr"]["params"] == "fit/params.toml"


# -- the schema, the TOML writer, run.json ------------------------------------------------------

def test_extends_is_declared_for_both_config_families():
    assert "extends" in SCHEMAS[""].names and "extends" in SCHEMAS["identify:"].names


@pytest.mark.parametrize("path", sorted(CONFIGS.glob("*.toml")), ids=lambda p: p.stem)
def test_the_toml_writer_round_trips_every_shipped_config(path):
    data = tomllib.loads(path.read_text())
    assert tomllib.loads(inherit.dumps(data)) == data


def test_the_toml_writer_keeps_every_kind_of_value():
    data = {"a": 0.1 + 0.2, "b": -0.0, "c": 1e-300, "d": float("inf"), "e": 7, "f": True,
            "g": 'quote " and \\ and \n', "h": [[1, 2], [3.5]], "i": [{"x": 1}, {"x": 2, "y": {"z": [1.0]}}],
            "j": {"k.l": {"m": "n"}, "empty": {}}, "list of tables inside": [[{"p": 1}]]}
    assert tomllib.loads(inherit.dumps(data)) == data


def test_run_json_carries_the_chain_and_the_merged_config(tmp_path):
    result = susopt.simulate(CONFIGS / "bmw_e90_laden.toml")
    result.save(tmp_path / "out")
    run = json.loads((tmp_path / "out" / "run.json").read_text())
    assert [Path(p).name for p in run["config_files"]] == ["bmw_e90_laden.toml", "bmw_e90_front_corner.toml"]
    assert run["config_text"] == (CONFIGS / "bmw_e90_laden.toml").read_text()
    assert tomllib.loads(run["config_merged"]) == inherit.read(CONFIGS / "bmw_e90_laden.toml").data
    page = (tmp_path / "out" / "report.html").read_text()
    assert "Config merged over the files it extends" in page and "bmw_e90_front_corner.toml" in page


# -- the shipped example ---------------------------------------------------------------------------

def test_the_laden_example_is_its_base_with_the_override_applied():
    laden, base = load(CONFIGS / "bmw_e90_laden.toml"), load(CONFIGS / "bmw_e90_front_corner.toml")
    override = tomllib.loads((CONFIGS / "bmw_e90_laden.toml").read_text())["model"]["params"]
    assert laden.params == base.simulation(compile=False).param_dict(override) and laden.name == "bmw_e90_laden"
    assert (laden.t_end, laden.dt, laden.method, laden.excitation) == (base.t_end, base.dt, base.method,
                                                                      base.excitation)
    ours = laden.simulation(compile=False).run()
    reference = base.simulation(compile=False).run(override)
    assert np.allclose(ours.X, reference.X, rtol=1e-12, atol=1e-12 * np.abs(reference.X).max())
    assert np.allclose(ours.Y, reference.Y, rtol=1e-12, atol=1e-12 * np.abs(reference.Y).max())
