"""Shared fixtures: temporary TOML configs and running the CLI on them."""

from __future__ import annotations

import os
import textwrap

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")  # tests draw figures without a screen, as the CLI does

from susopt.cli import main


@pytest.fixture
def write_toml(tmp_path):
    """``write_toml(text, name="case") -> Path`` of a TOML file in a temp folder."""

    def write(text: str, name: str = "case"):
        path = tmp_path / f"{name}.toml"
        path.write_text(textwrap.dedent(text))
        return path

    return write


@pytest.fixture
def run_cli(capsys, tmp_path):
    """``run_cli(*argv) -> (exit code, stdout, stderr)`` of ``susopt.cli.main``,
    with ``--out`` pointing into the temp folder."""

    def run(*argv):
        code = main([*map(str, argv), "--out", str(tmp_path / "out")])
        captured = capsys.readouterr()
        return code, captured.out, captured.err

    return run
