"""Names that become file names, C identifiers or words of generated commands follow
one rule (susopt.output.names.IDENTIFIER) or are refused in one line before any work;
every generated command quotes its arguments; generated files escape what they embed
(C string literals, TOML comments, the HTML report)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path
from types import SimpleNamespace

import pytest

from susopt.output import names

ROOT = Path(__file__).resolve().parents[1]

EXPORT = """
[model]
kind = "quarter_car"
[road]
kind = "bump"
height = 0.05
start = 0.1
[simulation]
t_end = 0.3
dt = 0.001
[controllers.{name}]
kind = "mpc"
horizon = 10
[controllers.{name}.constraints]
force = 2000.0
"""

HOSTILE = {
    "shell": "a;touch PWNED;b",
    "substitution": "$(touch PWNED)",
    "backquote": "`touch PWNED`",
    "parent": "../evil",
    "absolute": "/tmp/evil",
    "space": "has space",
    "non-ascii": "dämpfer",
    "newline": "a\nb",
    "escape": "a\x1b[31mred",
    "option": "-rf",
    "leading-digit": "2mpc",
    "quote": "a'b\"c",
    "too-long": "x" * 65,
    "dot": "mpc.v2",
}


def toml_key(name: str) -> str:
    return json.dumps(name)  # a TOML basic string: any name as a table key


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_a_hostile_controller_name_is_refused_before_any_work(case, tmp_path, capsys, monkeypatch):
    from susopt.cli import main
    name = HOSTILE[case]
    config = tmp_path / "c.toml"
    config.write_text(EXPORT.format(name=toml_key(name)))
    monkeypatch.chdir(tmp_path)
    assert main(["export", str(config), f"--controller={name}", "--out", str(tmp_path / "new" / "out")]) == 2
    line, = capsys.readouterr().err.strip().splitlines()
    assert ": controllers." in line and "cannot name an exported controller" in line and "\x1b" not in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml"]  # no output folder, no lock, no PWNED


@pytest.mark.parametrize("case", ["shell", "parent", "space", "non-ascii", "newline", "option"])
def test_a_hostile_fmu_name_is_refused(case, write_toml, run_cli, tmp_path):
    name = HOSTILE[case]
    code, _, err = run_cli("export", write_toml(f"name = {toml_key(name)}\n[model]\nkind = \"sdof\"\n"), "--fmu")
    assert code == 2 and ": name: " in err and "cannot name an FMU" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_the_identifier_rule():
    for good in ("a", "_", "mpc", "MPC_2", "x" * 64, "_0"):
        assert names.check_identifier(good, "it") is None, good
    for bad in (*HOSTILE.values(), "", "x" * 65, "1", None, 3):
        assert "cannot name it" in names.check_identifier(bad, "it"), bad


def test_generated_commands_quote_every_word(tmp_path):
    """Each word comes back from the shell as it went in, whatever it holds; the
    one glob of susopt's own expands."""
    words = [*HOSTILE.values(), "", "*", "~", "a b\tc", "'", "\\"]
    (tmp_path / "x1.c").write_text("")
    (tmp_path / "x2.c").write_text("")
    command = names.shell_command("printf", "%s\\0", *words, names.Glob("x*.c"))
    out = subprocess.run(command, shell=True, cwd=tmp_path, capture_output=True, check=True).stdout
    assert out.decode().split("\0")[:-1] == [*words, "x1.c", "x2.c"]
    assert not (tmp_path / "PWNED").exists()


def test_the_printed_build_command_runs_in_a_hostile_out_folder(tmp_path, gcc):
    """The `build:` line of `susopt export` quotes the folder: copied into a shell,
    it builds the controller there and runs nothing else."""
    config = tmp_path / "c.toml"
    config.write_text(EXPORT.format(name="mpc"))
    out = tmp_path / "out dir;touch PWNED;'$(touch PWNED2)'"
    proc = subprocess.run([sys.executable, "-m", "susopt.cli", "export", str(config), "--controller", "mpc",
                           "--out", str(out)], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode == 0, proc.stderr
    command = re.search(r"^build: (.*)$", proc.stdout, re.M).group(1)
    subprocess.run(command, shell=True, cwd=tmp_path, check=True, capture_output=True)
    assert (out / "mpc").is_file()
    assert not list(tmp_path.glob("PWNED*")) and not list(out.glob("PWNED*"))


def test_an_output_folder_writes_only_plain_file_names(tmp_path):
    from susopt.output.folder import OutputFolder
    with OutputFolder(tmp_path / "o") as folder:
        for bad in ("../evil.txt", "/tmp/evil.txt", "a/b.txt", "..", ".hidden", "-rf", "a b.txt", "é.txt", ""):
            with pytest.raises(ValueError):
                folder.path(bad)
        folder.text("fine-name_1.txt", "ok")
    assert (tmp_path / "o" / "fine-name_1.txt").read_text() == "ok"
    assert not (tmp_path / "evil.txt").exists()


def test_c_string_literals_hold_any_text(tmp_path, c_compiler):
    from susopt.jobs.export.fmu.build import c_string
    text = 'a"b\\c\nd\x1b[31m ??= é\t\x00z'
    (tmp_path / "s.c").write_text('#include <stdio.h>\nint main(void) { static const char s[] = '
                                  f'{c_string(text)}; fwrite(s, 1, sizeof(s) - 1, stdout); return 0; }}\n')
    subprocess.run([c_compiler, "-std=c99", "-o", str(tmp_path / "s"), str(tmp_path / "s.c")], check=True)
    assert subprocess.run([str(tmp_path / "s")], capture_output=True, check=True).stdout == text.encode()


def test_a_data_file_name_cannot_break_params_toml():
    """A name holding a newline and `[model]` stays inside the comment of params.toml."""
    from susopt.jobs.identify.params import toml_text
    hostile = "rig\n[model]\nkind = 'evil'\n\x1b[31m.csv"
    param = SimpleNamespace(name="damping", unit="N s/m")
    system = SimpleNamespace(kind="quarter_car", params=[param])
    record = SimpleNamespace(path=Path("/data") / hostile, window=(0.0, 1.0))
    result = SimpleNamespace(config=SimpleNamespace(system=system, record=record), status="converged",
                             values={"damping": 1500.0}, parameters={"damping": {"std_error": 3.0, "std_error_robust": 4.0}}, damper=None)
    text = toml_text(result)
    data = tomllib.loads(text)
    assert data == {"model": {"kind": "quarter_car", "params": {"damping": 1500.0}}}
    assert text.splitlines()[0].startswith("# susopt identify: quarter_car identified from rig\\n[model]")


def test_the_report_escapes_what_the_files_hold(tmp_path):
    """report.html shows a tampered run.json's text escaped, never as markup."""
    from susopt.cli import main
    out = tmp_path / "o"
    assert main(["simulate", str(ROOT / "configs" / "sdof.toml"), "--out", str(out)]) == 0
    run = json.loads((out / "run.json").read_text())
    run["command_line"] = ["susopt", "<script>alert(1)</script>"]
    run["config_text"] = "</pre><script>alert(2)</script>"
    (out / "run.json").write_text(json.dumps(run))
    assert main(["report", str(out)]) == 0
    page = (out / "report.html").read_text()
    assert "<script>alert" not in page and "&lt;script&gt;alert(1)" in page and "&lt;script&gt;alert(2)" in page
