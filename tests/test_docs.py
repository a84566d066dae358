"""The docs tell the truth about the shipped configs and the commands.

Every config in ``configs/`` is named in the README and in the CLI reference
(docs/cli.md), whose table of shipped configs lists for each the commands
derived from its tables (simulate for a simulation config, plus tune, sweep and
control for its [tune], [sweep] and [controllers] tables; identify for an
identify config), and every one of them runs through the Python API with that
command as the CLI would accept it (a feasible tune, no failed QP solve, a
converged identification). The quick start and the README list every command of
the CLI.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import susopt
from susopt.cli import parser
from susopt.config import inherit

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "configs").glob("*.toml"))
README = (ROOT / "README.md").read_text()
CLI_DOC = (ROOT / "docs" / "cli.md").read_text()
JOB_TABLES = (("tune", "tune"), ("sweep", "sweep"), ("control", "controllers"))
"""Command run on a config with that top-level table."""

SLOW = {("tune_mpc", "tune")}
"""Runs over a minute on 2 cores (derivative-free MPC weight tuning: 129 closed loops with a QP per sample)."""


def commands(path: Path) -> list[str]:
    """The commands a shipped config runs with, from its (merged) tables."""
    data = inherit.read(path).data
    if "identify" in data:
        return ["identify"]
    return ["simulate"] + [command for command, table in JOB_TABLES if table in data]


def documented() -> dict[str, list[str]]:
    """Config stem -> the commands of its row in docs/cli.md's table of shipped configs."""
    rows = re.findall(r"^\| `configs/([\w-]+)\.toml` \|.*\| ([a-z, ]+) \|$", CLI_DOC, re.MULTILINE)
    return {stem: [c.strip() for c in cmds.split(",")] for stem, cmds in rows}


def test_every_config_is_named_in_the_readme_and_the_cli_reference():
    for path in CONFIGS:
        assert path.name in README, f"README.md does not name {path.name}"
        assert f"configs/{path.name}" in CLI_DOC, f"docs/cli.md does not name {path.name}"


def test_the_cli_reference_lists_each_config_with_its_commands():
    table = documented()
    assert sorted(table) == [p.stem for p in CONFIGS]
    for path in CONFIGS:
        assert table[path.stem] == commands(path), path.name


def test_the_quick_start_and_the_readme_list_every_command():
    sub = next(a for a in parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    quick = (ROOT / "docs" / "quickstart.md").read_text()
    for name in sub.choices:
        for text, page in ((quick, "docs/quickstart.md"), (README, "README.md")):
            assert re.search(rf"^susopt {name}\b", text, re.MULTILINE), f"{page} does not list `susopt {name}`"


CASES = [pytest.param(path, command, id=f"{path.stem}-{command}",
                      marks=[pytest.mark.slow] if (path.stem, command) in SLOW else [])
         for path in CONFIGS for command in commands(path)]


def succeeded(command: str, result) -> bool:
    """What the CLI takes for success (else exit 3), read from the result."""
    if command == "simulate":
        frame = result.to_frame()
        return len(frame) == round(result.config.t_end / result.config.dt) + 1 and \
            bool(np.isfinite(frame.to_numpy(dtype=float)).all())
    if command == "tune":
        return result.feasible
    if command == "sweep":
        return result.points == result.spec.size and result.best is not None
    if command == "control":
        return not result.failed and len(result.metrics) == len(result.runs)
    return result.converged  # identify


@pytest.mark.filterwarnings("ignore::susopt.SusoptWarning")
@pytest.mark.parametrize("path, command", CASES)
def test_every_shipped_config_runs_with_its_commands(path, command):
    result = getattr(susopt, command)(path)
    assert succeeded(command, result), f"susopt {command} {path.name}"
