"""Resumable sweeps: finished chunks kept in a folder beside a hash of the config.

Every part carries a SHA-256 checksum of its bytes in a sidecar
(``part_NNNNNN.sha256``, in ``sha256sum`` format, written before the part), so
a part changed on disk (a bit flip, a truncated copy, an edited file of the
right shape) is recomputed, with one notice for all such parts, instead of
being used. A sweep that runs out of disk space removes its parts
(:func:`freed_when_full`) instead of leaving them filling the disk.
"""

from __future__ import annotations

import errno
import hashlib
import json
import warnings
from contextlib import contextmanager
from dataclasses import asdict
from io import BytesIO
from pathlib import Path

import numpy as np

from ...errors import ResumeWarning
from ...output import folder as io
from ...version import __version__

NO_SPACE = (errno.ENOSPC, errno.EDQUOT)
"""The errors of a full disk (no space left, disk quota exceeded)."""


def config_hash(config, spec) -> str:
    """Hash of everything that determines the computed values."""
    exc = config.excitation
    payload = {"version": __version__, "model": config.model.kind, "params": config.params,
               "states": list(config.model.states), "x0": config.model.initial_state.tolist(),
               "excitation": {"type": type(exc).__name__, **asdict(exc)}, "t_end": config.t_end,
               "dt": config.dt, "method": config.method, "band": config.band, "sweep": spec.fingerprint()}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=repr).encode()).hexdigest()[:16]


class Checkpoint:
    """A folder of finished chunks (``part_NNNNNN.npy``: the metric values of
    chunk N, exact float64; ``part_NNNNNN.sha256``: the SHA-256 of its bytes)
    and ``manifest.json`` (config hash, counts). Parts of another config are
    discarded with a notice. The CLI's folder is ``OUT/.sweep-parts`` under
    the lock of ``--out`` (``susopt.output.folder.claim``)."""

    def __init__(self, folder, digest: str, n_chunks: int, points: int):
        self.folder = Path(folder)
        self.bad: list[str] = []  # parts found but not used (checksum, shape): recomputed
        self.folder.mkdir(parents=True, exist_ok=True)
        manifest = self.folder / "manifest.json"
        try:
            old = json.loads(manifest.read_text())
        except FileNotFoundError:
            old = {}
        except (OSError, ValueError):
            old = None
        old = old if isinstance(old, dict) else None  # None: a manifest that cannot be read
        stale = sorted(self.folder.glob("part_*.npy"))
        if old is None or old.get("config_hash") != digest:
            if stale:
                why = (f"its {manifest.name} is unreadable" if old is None else
                       f"the config changed since (hash {old.get('config_hash')} -> {digest})")
                warnings.warn(f"sweep: the unfinished sweep in {self.folder} cannot be resumed: {why}; "
                              f"discarding its {len(stale)} chunk(s) and starting over", ResumeWarning, stacklevel=3)
            for part in [*stale, *self.folder.glob("part_*.sha256")]:
                part.unlink()
            io.write_json({"config_hash": digest, "points": points, "chunks": n_chunks}, manifest)

    def part(self, i: int) -> Path:
        return self.folder / f"part_{i:06d}.npy"

    def checksum(self, i: int) -> Path:
        return self.folder / f"part_{i:06d}.sha256"

    def done(self, i: int, rows: int, metrics: int):
        """Values of finished chunk i, or None: absent, or found but unusable
        (no or another checksum, unreadable, another shape; noted in
        :attr:`bad` for :meth:`warn_bad`)."""
        try:
            data = self.part(i).read_bytes()
        except FileNotFoundError:
            return None
        except OSError:
            data = None
        try:
            expected = self.checksum(i).read_text().split()[0]
        except (OSError, IndexError, UnicodeDecodeError):
            expected = None
        values = None
        if data is not None and hashlib.sha256(data).hexdigest() == expected:
            try:
                values = np.load(BytesIO(data), allow_pickle=False)
            except ValueError:
                values = None
        if values is None or values.shape != (rows, metrics) or values.dtype != np.float64:
            self.bad.append(self.part(i).name)
            return None
        return values

    def warn_bad(self) -> None:
        """One notice for all the parts :meth:`done` found but could not use."""
        if self.bad:
            shown = ", ".join(self.bad[:5]) + (f" and {len(self.bad) - 5} more" if len(self.bad) > 5 else "")
            warnings.warn(f"sweep: {len(self.bad)} checkpoint part(s) in {self.folder} do not match their "
                          f"SHA-256 checksum or shape ({shown}): recomputing them", ResumeWarning, stacklevel=3)

    def save(self, i: int, values: np.ndarray):
        """Write chunk i's values and, first, their checksum (a part is never
        on disk without it: a kill between the two leaves a checksum, no part)."""
        buffer = BytesIO()
        np.save(buffer, values, allow_pickle=False)
        data = buffer.getvalue()
        with io.atomic(self.checksum(i), "w") as fh:
            fh.write(f"{hashlib.sha256(data).hexdigest()}  {self.part(i).name}\n")
        with io.atomic(self.part(i), "wb") as fh:
            fh.write(data)


OWN = ("part_*.npy", "part_*.sha256", "manifest.json", ".part_*.tmp", ".manifest.json.*.tmp")
"""The files of a checkpoint folder (parts, checksums, manifest, unfinished writes)."""


def remove(folder) -> int:
    """Remove the checkpoint in ``folder``: its own files (:data:`OWN`), then
    the folder if nothing else is left in it (``susopt.output.folder.remove_work_folder``).
    Returns the number of parts removed."""
    folder = Path(folder)
    parts = 0
    for pattern in OWN:
        for path in folder.glob(pattern):
            path.unlink(missing_ok=True)
            parts += pattern == "part_*.npy"
    io.remove_work_folder(folder)
    return parts


def remove_unused(folder) -> None:
    """Remove the checkpoint in ``folder`` if it holds no part (a sweep refused
    or stopped before its first chunk: nothing to resume), so that it leaves no
    folder behind."""
    if Path(folder).is_dir() and not any(Path(folder).glob("part_*.npy")):
        remove(folder)


@contextmanager
def freed_when_full(folder):
    """Run the block; if it fails for want of disk space (:data:`NO_SPACE`),
    remove the checkpoint in ``folder`` (:func:`remove`: its parts would keep the
    disk full; a ``--out`` holding nothing else goes too)
    and re-raise the error, as the same ``OSError``, saying how many parts went."""
    try:
        yield
    except OSError as exc:
        if folder is None or exc.errno not in NO_SPACE or not Path(folder).is_dir():
            raise
        parts = remove(folder)
        where = "" if exc.filename is None else f" in {folder}"
        raise OSError(exc.errno, f"{exc.strerror or 'no space left'}; the sweep removed its checkpoint "
                      f"({parts} part(s){where}) to free the disk",
                      str(folder) if exc.filename is None else exc.filename) from exc


CHECKPOINT = ".sweep-parts"
"""The CLI's checkpoint folder inside --out (removed once the outputs are written)."""
