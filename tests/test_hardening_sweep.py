"""Sweep checkpoints under hardship: a full disk removes the parts (the error
reported as what it is, exit 2), other write errors keep them for a resume,
and a part changed on disk (bytes flipped keeping its shape, truncated,
swapped with another part, its checksum lost) is recomputed with one notice
instead of being used. The checksums are those ``sha256sum -c`` verifies. A
compile cache on a full disk is named as such in its fallback notice."""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import warnings
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

import susopt
from susopt.config import load
from susopt.jobs.sweep import checkpoint, result as result_module, run as S
from susopt.output import folder

SWEEP = """
[model]
kind = "quarter_car"
[model.params]
tire_damping = 50.0
[road]
kind = "bump"
height = 0.05
start = 0.2
[simulation]
t_end = 1.0
dt = 0.001
[sweep]
method = "grid"
chunk = 8
metrics = ["peak_displacement", "rms_acceleration"]
[sweep.variables]
spring_stiffness = { min = 10000.0, max = 50000.0, points = 9 }
damping = { values = [400.0, 800.0, 1600.0, 3200.0, 6400.0] }
"""
CHUNKS = 6  # 45 designs in chunks of 8


@contextmanager
def _no_space(path, mode="w"):
    """folder.atomic on a disk that is full: the temporary file takes some bytes, then ENOSPC."""
    with _REAL_ATOMIC(path, mode) as fh:
        fh.write(b"\0" * 64 if "b" in mode else " " * 64)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


_REAL_ATOMIC = folder.atomic


def _fill_disk_after(monkeypatch, parts: int, error=None):
    """Let ``parts`` checkpoint parts be written, then fail every part write
    (``error``: ENOSPC by default, as a full disk does)."""
    written = []

    @contextmanager
    def atomic(path, mode="w"):
        if Path(path).suffix == ".npy":
            if len(written) >= parts:
                if error is not None:
                    raise error
                with _no_space(path, mode) as fh:
                    yield fh
                return
            written.append(path)
        with _REAL_ATOMIC(path, mode) as fh:
            yield fh

    monkeypatch.setattr(checkpoint.io, "atomic", atomic)
    return written


def test_a_full_disk_removes_the_parts_and_says_so(write_toml, run_cli, tmp_path, monkeypatch):
    path = write_toml(SWEEP)
    written = _fill_disk_after(monkeypatch, 2)
    code, out, err = run_cli("sweep", path, "--workers", "1")
    assert code == 2 and not out and err.count("\n") == 1, err
    assert err.startswith("susopt: error: OSError: ") and "No space left on device" in err and "(ENOSPC)" in err
    assert "the sweep removed its checkpoint (2 part(s)" in err, err
    assert len(written) == 2
    # a first run leaves nothing: no parts, no output folder, no lock file, no temporary file
    assert sorted(p.name for p in tmp_path.iterdir()) == ["case.toml"]


def test_a_full_disk_keeps_the_previous_set(write_toml, run_cli, tmp_path, monkeypatch):
    path = write_toml(SWEEP)
    assert run_cli("sweep", path, "--workers", "1")[0] == 0
    before = {p.name: p.read_bytes() for p in (tmp_path / "out").iterdir()}
    _fill_disk_after(monkeypatch, 3)
    code, _, err = run_cli("sweep", write_toml(SWEEP.replace("400.0, 800.0", "450.0, 800.0")), "--workers", "1")
    assert code == 2 and "(ENOSPC)" in err and "(3 part(s)" in err, err
    assert {p.name: p.read_bytes() for p in (tmp_path / "out").iterdir()} == before
    assert not (tmp_path / "out" / checkpoint.CHECKPOINT).exists()


def test_a_full_disk_while_the_outputs_are_written_removes_the_parts(write_toml, run_cli, tmp_path, monkeypatch):
    path = write_toml(SWEEP)

    def write_csv(path, *args, **kwargs):
        path.write_bytes(b"\0" * 64)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(result_module, "_write_csv", write_csv)
    code, _, err = run_cli("sweep", path, "--workers", "1")
    *progress, line = err.splitlines()  # the sweep had finished: its progress line, then the error
    assert code == 2 and len(progress) == 1 and line.startswith("susopt: error: OSError: "), err
    assert "sweep.csv: No space left on device" in line and f"({CHUNKS} part(s)" in line and "(ENOSPC)" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["case.toml"]


def test_the_library_frees_its_checkpoint_folder_only_of_its_own_files(write_toml, tmp_path, monkeypatch):
    """checkpoint= of susopt.sweep may name any folder: on a full disk only the
    checkpoint's files go (a file of the user's there stays, and so the folder)."""
    parts = tmp_path / "mine"
    parts.mkdir()
    (parts / "notes.txt").write_text("mine\n")
    _fill_disk_after(monkeypatch, 1)
    with pytest.raises(OSError) as caught:
        S.sweep(load(write_toml(SWEEP)), workers=1, checkpoint=parts)
    assert caught.value.errno == errno.ENOSPC and "(1 part(s)" in caught.value.strerror
    assert sorted(p.name for p in parts.iterdir()) == ["notes.txt"]


def test_a_disk_quota_counts_as_a_full_disk(write_toml, tmp_path, monkeypatch):
    parts = tmp_path / "parts"
    _fill_disk_after(monkeypatch, 2, OSError(errno.EDQUOT, os.strerror(errno.EDQUOT)))
    with pytest.raises(OSError, match="removed its checkpoint") as caught:
        S.sweep(load(write_toml(SWEEP)), workers=1, checkpoint=parts)
    assert caught.value.errno == errno.EDQUOT and not parts.exists()


def test_another_write_error_keeps_the_parts_for_a_resume(write_toml, tmp_path, monkeypatch):
    """Only a lack of space removes the parts: after a permission error the
    finished chunks stay and the rerun computes only the others."""
    path, parts = write_toml(SWEEP), tmp_path / "parts"
    _fill_disk_after(monkeypatch, 2, PermissionError(errno.EACCES, os.strerror(errno.EACCES), "part"))
    with pytest.raises(PermissionError):
        S.sweep(load(path), workers=1, checkpoint=parts)
    assert len(list(parts.glob("part_*.npy"))) == 2
    monkeypatch.setattr(checkpoint.io, "atomic", _REAL_ATOMIC)
    result = S.sweep(load(path), workers=1, checkpoint=parts)
    assert result.resumed_chunks == 2 and result.computed == 45 - 16
    np.testing.assert_array_equal(result.table, S.sweep(load(path), workers=1).table)


# -- checksums --------------------------------------------------------------------------------

@pytest.fixture
def finished(write_toml, tmp_path):
    """A finished checkpoint of SWEEP and the table of a fresh run."""
    path, parts = write_toml(SWEEP), tmp_path / "parts"
    result = S.sweep(load(path), workers=1, checkpoint=parts)
    return path, parts, result.table


def test_every_part_has_a_sha256sum_checksum(finished):
    _, parts, _ = finished
    sums = sorted(parts.glob("part_*.sha256"))
    assert [p.stem for p in sums] == [p.stem for p in sorted(parts.glob("part_*.npy"))] and len(sums) == CHUNKS
    if shutil.which("sha256sum"):
        check = subprocess.run(["sha256sum", "-c", *[p.name for p in sums]], cwd=parts, capture_output=True,
                               text=True, check=False)
        assert check.returncode == 0 and check.stdout.count(": OK") == CHUNKS, check.stdout


def _flip_values(part: Path) -> None:
    """Change one float of the part in place: same size, same header, same shape."""
    data = bytearray(part.read_bytes())
    data[-3] ^= 0x10
    part.write_bytes(bytes(data))


def _truncate(part: Path) -> None:
    part.write_bytes(part.read_bytes()[:-8])


def _rewrite_same_shape(part: Path) -> None:
    """A valid .npy file of the right shape and dtype with other values."""
    np.save(part, np.zeros_like(np.load(part)))


def _swap_with_the_next(part: Path) -> None:
    other = part.with_name("part_000002.npy")
    a, b = part.read_bytes(), other.read_bytes()
    part.write_bytes(b)
    other.write_bytes(a)


def _drop_checksum(part: Path) -> None:
    part.with_suffix(".sha256").unlink()


def _garble_checksum(part: Path) -> None:
    part.with_suffix(".sha256").write_bytes(b"\xff\xfe garbage")


@pytest.mark.parametrize("damage, bad", [(_flip_values, 1), (_truncate, 1), (_rewrite_same_shape, 1),
                                         (_swap_with_the_next, 2), (_drop_checksum, 1), (_garble_checksum, 1)])
def test_a_damaged_part_is_recomputed_with_one_notice(finished, damage, bad):
    path, parts, table = finished
    damage(parts / "part_000001.npy")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = S.sweep(load(path), workers=1, checkpoint=parts)
    notices = [w for w in caught if issubclass(w.category, susopt.SusoptWarning)]
    assert len(notices) == 1 and notices[0].category is susopt.ResumeWarning, [str(w.message) for w in caught]
    assert f"{bad} checkpoint part(s)" in str(notices[0].message) and "part_000001.npy" in str(notices[0].message)
    assert "SHA-256" in str(notices[0].message) and "recomputing" in str(notices[0].message)
    assert result.resumed_chunks == CHUNKS - bad and result.computed == 8 * bad
    np.testing.assert_array_equal(result.table, table)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # repaired: the next run resumes every part without a word
        again = S.sweep(load(path), workers=1, checkpoint=parts)
    assert again.resumed_chunks == CHUNKS and again.computed == 0


def test_many_damaged_parts_give_one_notice(finished):
    path, parts, table = finished
    for part in parts.glob("part_*.npy"):
        _flip_values(part)
    with pytest.warns(susopt.ResumeWarning) as caught:
        result = S.sweep(load(path), workers=1, checkpoint=parts)
    assert len(caught) == 1 and f"{CHUNKS} checkpoint part(s)" in str(caught[0].message)
    assert "and 1 more" in str(caught[0].message)
    assert result.resumed_chunks == 0
    np.testing.assert_array_equal(result.table, table)


def test_a_checksum_without_its_part_is_a_chunk_to_compute_silently(finished):
    """A kill between the checksum and the part (written in that order) leaves
    a checksum alone: the chunk is simply computed."""
    path, parts, table = finished
    (parts / "part_000003.npy").unlink()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = S.sweep(load(path), workers=1, checkpoint=parts)
    assert result.resumed_chunks == CHUNKS - 1
    np.testing.assert_array_equal(result.table, table)


def test_a_changed_config_discards_the_checksums_too(finished, write_toml):
    _, parts, _ = finished
    with pytest.warns(susopt.ResumeWarning, match="config changed"):
        S.sweep(load(write_toml(SWEEP.replace("400.0, 800.0", "450.0, 800.0"), "other")), workers=1,
                checkpoint=parts)
    manifest = json.loads((parts / "manifest.json").read_text())
    assert manifest["chunks"] == CHUNKS and len(list(parts.glob("part_*.sha256"))) == CHUNKS
    assert len(list(parts.glob("part_*.npy"))) == CHUNKS


@pytest.mark.parametrize("manifest", [b"\xff{not json", b"[1, 2]", b""])
def test_a_damaged_manifest_discards_the_parts_saying_why(finished, manifest):
    path, parts, table = finished
    (parts / "manifest.json").write_bytes(manifest)
    with pytest.warns(susopt.ResumeWarning, match="cannot be resumed: its manifest.json is unreadable") as caught:
        result = S.sweep(load(path), workers=1, checkpoint=parts)
    assert len(caught) == 1 and result.resumed_chunks == 0
    np.testing.assert_array_equal(result.table, table)


def test_a_refused_sweep_leaves_no_folder(write_toml, run_cli, tmp_path):
    """Refused after the checkpoint folder was made (no scheduler answers): the
    empty checkpoint and the --out it made go again, and the lock file."""
    code, _, err = run_cli("sweep", write_toml(SWEEP), "--scheduler", "tcp://127.0.0.1:9")
    assert code == 2 and "--scheduler" in err and err.count("\n") == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["case.toml"]


def test_a_refused_sweep_keeps_the_parts_it_can_resume(write_toml, run_cli, tmp_path, monkeypatch):
    path = write_toml(SWEEP)
    _fill_disk_after(monkeypatch, 2, PermissionError(errno.EACCES, os.strerror(errno.EACCES), "part"))
    assert run_cli("sweep", path, "--workers", "1")[0] == 2
    parts = tmp_path / "out" / checkpoint.CHECKPOINT
    assert len(list(parts.glob("part_*.npy"))) == 2
    assert run_cli("sweep", path, "--scheduler", "tcp://127.0.0.1:9")[0] == 2
    # the third chunk's checksum was written before its part failed: it stays, harmless
    assert len(list(parts.glob("part_*.npy"))) == 2 and len(list(parts.glob("part_*.sha256"))) == 3
    monkeypatch.setattr(checkpoint.io, "atomic", _REAL_ATOMIC)
    code, _, err = run_cli("sweep", path, "--workers", "1")
    assert code == 0 and "(29 computed, 2 chunk(s) resumed)" in err, err


def test_a_compile_cache_on_a_full_disk_says_so(tmp_path, monkeypatch, c_compiler):
    """The linker on a full disk: the notice names the lack of space, not the
    linker's closing 'ld returned 1 exit status'; the run falls back to the VM."""
    from susopt.errors import PerformanceWarning
    from susopt.sim import compile as native
    monkeypatch.setenv("SUSOPT_CACHE", str(tmp_path / "cache"))
    stderr = ("/usr/bin/ld: final link failed: No space left on device\n"
              "collect2: error: ld returned 1 exit status\n")
    monkeypatch.setattr(native.subprocess, "run", lambda *a, **k: subprocess.CompletedProcess(a, 1, "", stderr))
    with pytest.warns(PerformanceWarning, match="final link failed: No space left on device$"):
        assert native.shared_library("f", "double f(double x) { return x; }") is None
    assert not list((tmp_path / "cache").rglob("*.tmp"))
