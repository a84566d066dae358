"""The exported C harness (`susopt export`, main.c) checks test_vectors.csv before
the first step: every kind of malformed file gets exit 2, one line on stderr naming
the file and the first bad line, and nothing on stdout; valid variants (CRLF, no
final newline, the input columns only) give the forces of the recorded file."""

import re
import subprocess

import numpy as np
import pytest

CONFIG = """
[model]
kind = "quarter_car"
[road]
kind = "bump"
height = 0.05
start = 0.1
[simulation]
t_end = 0.3
dt = 0.001
[controllers.mpc]
horizon = 10
[controllers.mpc.constraints]
force = 2000.0
"""


@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    """(export folder, header, rows) of the MPC exported and built with the README's command."""
    import shutil

    from susopt.cli import main
    if shutil.which("gcc") is None:
        pytest.fail("this test builds the exported C controller with gcc; install gcc")
    root = tmp_path_factory.mktemp("harness")
    (root / "c.toml").write_text(CONFIG)
    assert main(["export", str(root / "c.toml"), "--controller", "mpc", "--out", str(root / "out")]) == 0
    folder = root / "out"
    command = re.search(r"^    (gcc .*)$", (folder / "README.md").read_text(), re.M).group(1)
    subprocess.run(command, shell=True, cwd=folder, check=True, capture_output=True)
    lines = (folder / "test_vectors.csv").read_text().splitlines()
    return folder, lines[0], lines[1:]


def run(folder, name: str, data: bytes):
    path = folder / name
    path.write_bytes(data)
    return subprocess.run(["./mpc", name], cwd=folder, capture_output=True)


def text(*lines: str) -> bytes:
    return ("\n".join(lines) + "\n").encode()


def bad_files(header: str, rows: list[str]) -> dict[str, tuple[bytes, int, str]]:
    """name -> (file contents, line reported, words of the message)."""
    first = rows[0].split(",")
    n = len(first)
    return {
        "empty": (b"", 1, "empty file"),
        "header-only": (text(header), 2, "no rows"),
        "no-header": (text(*rows), 1, "header"),
        "header-too-few": (text(",".join(header.split(",")[:5]), rows[0]), 1, "the header has 5 columns"),
        "short-row": (text(header, rows[0], ",".join(first[:-3])), 3, f"{n - 3} fields"),
        "long-row": (text(header, rows[0], ",".join(first + first)), 3, f"{2 * n} fields"),
        "letters": (text(header, ",".join(["abc", *first[1:]])), 2, "column 1: not a number"),
        "letters-after-number": (text(header, ",".join([first[0] + "x", *first[1:]])), 2, "column 1: not a number"),
        "empty-field": (text(header, rows[0], ",".join([*first[:4], "", *first[5:]])), 3, "column 5: not a number"),
        "space-after": (text(header, ",".join([first[0] + " ", *first[1:]])), 2, "column 1: not a number"),
        "nan": (text(header, ",".join(["nan", *first[1:]])), 2, "column 1: not a finite number"),
        "inf": (text(header, rows[0], rows[1], ",".join([*first[:6], "-inf", *first[7:]])), 4,
                "column 7: not a finite number"),
        "overflow": (text(header, ",".join(["1e999", *first[1:]])), 2, "column 1: not a finite number"),
        "force-nan": (text(header, ",".join([*first[:-1], "NaN"])), 2, f"column {n}: not a finite number"),
        "blank-line": (text(header, rows[0], "", rows[1]), 3, "an empty line"),
        "too-long-line": (text(header, ",".join([*first[:-1], first[-1] + "0" * 10_000])), 2, "longer than"),
        "nul-byte": (text(header, rows[0][:4] + "\0" + rows[0][4:]), 2, "NUL byte"),
        "binary-garbage": (np.random.default_rng(0).bytes(20_000), 1, ""),
        "garbage-after-rows": (text(header, *rows[:3]) + bytes(range(1, 200)), 5, ""),
    }


CASES = ["empty", "header-only", "no-header", "header-too-few", "short-row", "long-row", "letters",
         "letters-after-number", "empty-field", "space-after", "nan", "inf", "overflow", "force-nan", "blank-line",
         "too-long-line", "nul-byte", "binary-garbage", "garbage-after-rows"]


@pytest.mark.parametrize("case", CASES)
def test_a_malformed_file_is_refused_naming_its_first_bad_line(harness, case):
    folder, header, rows = harness
    data, line, words = bad_files(header, rows)[case]
    proc = run(folder, f"{case}.csv", data)
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == b""  # no force of a file that is not valid
    err = proc.stderr.decode("utf-8", "replace").strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"{case}.csv:{line}: "), err
    assert words in err, err


def test_every_kind_is_covered(harness):
    assert sorted(bad_files(harness[1], harness[2])) == sorted(CASES)


def test_valid_variants_give_the_recorded_forces(harness):
    folder, header, rows = harness
    reference = run(folder, "same.csv", text(header, *rows))
    assert reference.returncode == 0 and len(reference.stdout.split()) == len(rows)
    n_in = len(header.split(",")) - 1  # one actuator: the last column is the Python force
    inputs = text(",".join(header.split(",")[:n_in]), *(",".join(r.split(",")[:n_in]) for r in rows))
    for name, data in (("crlf.csv", text(header, *rows).replace(b"\n", b"\r\n")),
                       ("no-final-newline.csv", text(header, *rows)[:-1]),
                       ("inputs-only.csv", inputs)):
        proc = run(folder, name, data)
        assert proc.returncode == 0 and proc.stdout == reference.stdout, (name, proc.stderr)
    python = np.array([float(r.split(",")[-1]) for r in rows])
    c = np.array([float(v) for v in reference.stdout.split()])
    assert np.all(np.abs(c - python) <= 1e-6 * np.abs(python) + 1e-9)


def test_a_missing_file_and_bad_usage_exit_2(harness):
    folder = harness[0]
    proc = subprocess.run(["./mpc", "missing.csv"], cwd=folder, capture_output=True, text=True)
    assert proc.returncode == 2 and "missing.csv" in proc.stderr and proc.stdout == ""
    proc = subprocess.run(["./mpc"], cwd=folder, capture_output=True, text=True)
    assert proc.returncode == 2 and "usage" in proc.stderr

