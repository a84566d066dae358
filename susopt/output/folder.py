"""Output files: one folder per command run, written as a complete set.

:class:`OutputFolder` (used by every ``Result.save``) writes the files into a
staging folder beside the output folder and then swaps the two folders in
one step (Linux ``renameat2(RENAME_EXCHANGE)``; elsewhere two renames), so a
run killed at any moment leaves either the previous complete set or the new
one, never a mix, and no half-written or empty files under their names.

:func:`claim` checks ``--out`` before any work (not a file, writable, not a
foreign folder) and takes a lock on it for the whole run: a second writer
stops at once with :class:`OutputBusy` naming the process that holds it.
``--out`` is resolved first (:func:`resolve`: symlinks followed, ``..``
applied), so every alias of a folder takes the same lock, and a symlinked
``--out`` is written through: the folder it points to receives the files,
the link stays; a dangling symlink is refused with one line. A refused run
creates no folder: the parents a claim created for its lock file are removed
again when no output folder came of it.
The folder is marked as susopt's by a ``.susopt`` file; a non-empty folder
without that mark is never replaced (nothing is lost).

The lock is a POSIX ``fcntl.flock``: susopt writes output folders on POSIX systems
only (on Linux the swap is one ``renameat2``; other POSIX systems use the two
renames); elsewhere (Windows) :func:`claim` raises :class:`OutputError` saying so.

Files are created with the permissions the umask allows (0644 under 022).
Floats keep full precision: CSV through pandas (shortest round-trip repr),
JSON through ``json`` (repr), NaN and infinities as ``null``.
"""

from __future__ import annotations

import ctypes
import errno
import json
import math
import os
import shutil
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..errors import OutputBusy, OutputError
from .names import check_file_name

try:
    import fcntl
except ModuleNotFoundError:  # not a POSIX system (Windows): claim() says so
    fcntl = None

MARK = ".susopt"
"""File that marks a folder as written by susopt (JSON: command, files)."""


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _readable(path: Path, directory: bool = False):
    os.chmod(path, (0o777 if directory else 0o666) & ~_umask())


# -- claiming and locking ------------------------------------------------------------

_HELD: dict[str, int] = {}  # resolved output folder -> lock file descriptor held by this process


def _lock_path(out: Path) -> Path:
    return out.parent / f".{out.name}.lock"


def resolve(out) -> Path:
    """The folder ``out`` names, as the lock and the swap use it: symlinks
    followed and ``..`` applied (``os.path.realpath``), so every alias of a
    folder takes the same lock and a symlinked ``--out`` is written through
    (its target is replaced, the link stays). Raises :class:`OutputError`
    for a symlink that leads to nothing (dangling, or a loop)."""
    out = Path(out)
    if out.is_symlink() and not out.exists():
        raise OutputError(f"--out {out}: a symlink to {os.readlink(out)}, which leads to no folder (dangling or "
                          "a loop); create the folder or remove the link")
    return Path(os.path.realpath(out))


def check(out) -> Path:
    """Raise :class:`OutputError` unless ``out`` can receive a command's
    files; returns its :func:`resolve`d path. Creates nothing."""
    given, out = out, resolve(out)
    if out.exists() and not out.is_dir():
        raise OutputError(f"--out {given}: is a file, not a folder")
    probe = out.parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise OutputError(f"--out {given}: {probe} is a file, not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OutputError(f"--out {given}: {probe} is not writable")
    if out.is_dir() and not os.access(out, os.W_OK | os.X_OK):
        raise OutputError(f"--out {given}: not writable")
    if out.is_dir() and any(out.iterdir()) and not (out / MARK).exists():
        raise OutputError(f"--out {given}: the folder holds files susopt did not write; choose an empty "
                          "or new folder (nothing there is replaced)")
    return out


@contextmanager
def claim(out, command: str = "susopt"):
    """Check ``out`` and hold its lock while the block runs (re-entrant in one
    process); yields the :func:`resolve`d folder. The lock file
    ``.NAME.lock`` lies beside the resolved folder. A run that leaves no
    folder ``out`` (refused, or failed before writing) leaves nothing: its lock
    file and the parent folders it created are removed."""
    if fcntl is None:
        raise OutputError(f"--out {out}: susopt locks its output folders with POSIX fcntl, which this "
                          f"platform ({sys.platform}) lacks: susopt needs a POSIX system (it is tested on Linux)")
    given, out = out, check(out)
    key = str(out)
    if key in _HELD:
        yield out
        return
    created = _missing(out.parent)
    out.parent.mkdir(parents=True, exist_ok=True)
    lock = _lock_path(out)
    try:
        fd = _take(lock, given)
    except BaseException:
        _remove(created)
        raise
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"pid {os.getpid()} ({command})\n".encode(), 0)
    _HELD[key] = fd
    try:
        _recover(out)
        yield out
    finally:
        del _HELD[key]
        if out.exists():
            os.pwrite(fd, b" finished\n", len(f"pid {os.getpid()} ({command})"))
        else:  # nothing written: no trace (removed while held; a waiting writer sees the new file)
            lock.unlink(missing_ok=True)
        os.close(fd)  # a lock file beside a folder stays: deleting it would let two writers lock different files
        if not out.exists():
            _remove(created)


def _missing(folder: Path) -> list[Path]:
    """``folder`` and its ancestors that do not exist, deepest first."""
    missing = []
    while not folder.exists():
        missing.append(folder)
        folder = folder.parent
    return missing


def _remove(folders: list[Path]) -> None:
    """Remove the ``folders`` (deepest first) that are still empty."""
    for folder in folders:
        try:
            folder.rmdir()
        except OSError:
            return


def _take(lock: Path, given) -> int:
    """A descriptor of the lock file ``lock`` holding its exclusive lock, or
    :class:`OutputBusy` naming the holder. Retried when the file was removed
    by its holder between the open and the lock (:func:`claim`)."""
    for _ in range(10):
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666 & ~_umask())
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = os.pread(fd, 400, 0).decode("utf-8", "replace").strip() or "another process"
            os.close(fd)
            if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise OutputBusy(f"--out {given}: in use by {holder}; wait for it to finish or choose "
                                 "another folder") from None
            raise
        try:
            if os.path.samestat(os.fstat(fd), os.stat(lock)):
                return fd
        except FileNotFoundError:
            pass
        os.close(fd)
    raise OutputBusy(f"--out {given}: its lock file {lock} keeps being replaced; another process is using it")


def _recover(out: Path):
    """Remove staging folders of runs that were killed (their files never became the output)."""
    for stale in out.parent.glob(f".{out.name}.staging-*"):
        shutil.rmtree(stale, ignore_errors=True)
    old = out.parent / f".{out.name}.previous"
    if old.exists():
        if not out.exists():  # killed between the two renames of the fallback swap
            os.rename(old, out)
        else:
            shutil.rmtree(old, ignore_errors=True)


# -- the folder swap -------------------------------------------------------------------

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two folders (Linux renameat2); False where unsupported."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    if ctypes.get_errno() in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(ctypes.get_errno(), os.strerror(ctypes.get_errno()), str(b))


class OutputFolder:
    """Collects a command's files in a staging folder; on leaving the ``with``
    block without an error they replace the contents of ``out`` in one step.
    Files of ``out`` named in ``keep`` (work folders such as a sweep's
    resumable parts) are carried over; every other old file goes."""

    def __init__(self, out, command: str = "susopt", keep: tuple[str, ...] = ()):
        self.out, self.command, self.keep = Path(out), command, keep
        self.files: list[str] = []

    def __enter__(self) -> "OutputFolder":
        self._claim = claim(self.out, self.command)
        self.out = self._claim.__enter__()  # the resolved folder: a symlinked one is written through
        self.stage = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.staging-", dir=self.out.parent))
        return self

    def __exit__(self, kind, value, tb):
        try:
            if kind is None:
                self._commit()
        finally:
            shutil.rmtree(self.stage, ignore_errors=True)
            self._claim.__exit__(kind, value, tb)
        return False

    def path(self, name: str) -> Path:
        """Where to write the file ``name`` (in the staging folder; a
        :data:`susopt.output.names.FILE_NAME`, never a path)."""
        check_file_name(name)
        self.files.append(name)
        return self.stage / name

    def _commit(self):
        (self.stage / MARK).write_text(json.dumps({"command": self.command, "files": self.files}) + "\n")
        for name in self.keep:
            if (self.out / name).exists():
                os.rename(self.out / name, self.stage / name)
        for item in self.stage.rglob("*"):
            _readable(item, item.is_dir())
        _readable(self.stage, True)
        if not self.out.exists():
            os.rename(self.stage, self.out)
            return
        if not _exchange(self.stage, self.out):
            old = self.out.parent / f".{self.out.name}.previous"
            os.rename(self.out, old)
            os.rename(self.stage, self.out)
            shutil.rmtree(old, ignore_errors=True)

    # -- writers -----------------------------------------------------------------------
    def json(self, name: str, obj) -> Path:
        path = self.path(name)
        with open(path, "w", encoding="utf-8") as fh:
            json.dump(_plain(obj), fh, indent=2, allow_nan=False)
            fh.write("\n")
        return path

    def csv(self, name: str, frame) -> Path:
        """pandas DataFrame to CSV without the index, floats at full precision."""
        path = self.path(name)
        frame.to_csv(path, index=False, lineterminator="\n")
        return path

    def figure(self, name: str, fig, dpi: int = 130) -> Path:
        """Matplotlib figure to PNG, then closed."""
        import matplotlib.pyplot as plt
        path = self.path(name)
        fig.savefig(path, format="png", dpi=dpi, bbox_inches="tight")
        plt.close(fig)
        return path

    def text(self, name: str, text: str) -> Path:
        path = self.path(name)
        path.write_text(text, encoding="utf-8")
        return path


def work_folder(out, name: str) -> Path:
    """A hidden work folder ``out/name`` that survives between runs (e.g. a
    sweep's resumable parts); creates and marks ``out``. Call inside :func:`claim`."""
    out = resolve(out)
    out.mkdir(parents=True, exist_ok=True)
    mark = out / MARK
    if not mark.exists():
        mark.write_text(json.dumps({"command": "work", "files": []}) + "\n")
        _readable(mark)
    folder = out / name
    folder.mkdir(exist_ok=True)
    return folder


def remove_work_folder(folder) -> None:
    """Remove the work folder ``folder`` of :func:`work_folder` if empty (its
    owner removes its own files first); its output folder too when that holds
    nothing else (no previous set: only the mark :func:`work_folder` wrote), so
    a failed first run leaves no folder."""
    folder = Path(folder)
    try:
        folder.rmdir()
    except OSError:
        return
    out, mark = folder.parent, folder.parent / MARK
    try:
        alone = [p.name for p in out.iterdir()] == [MARK] and json.loads(mark.read_text()).get("command") == "work"
    except (OSError, ValueError):
        return
    if alone:
        mark.unlink()
        out.rmdir()


# -- single files written atomically (work files, caches) --------------------------------

@contextmanager
def atomic(path, mode: str = "w"):
    """Open a temporary file beside ``path``; rename it onto ``path`` on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode, **({} if "b" in mode else {"newline": "", "encoding": "utf-8"})) as fh:
            yield fh
        _readable(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _plain(obj):
    """JSON-ready copy: numpy scalars/arrays to Python, non-finite floats to None."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_json(obj, path) -> Path:
    with atomic(path) as fh:
        json.dump(_plain(obj), fh, indent=2, allow_nan=False)
        fh.write("\n")
    return Path(path)


def write_csv(frame, path) -> Path:
    """pandas DataFrame to CSV without the index, floats at full precision."""
    with atomic(path) as fh:
        frame.to_csv(fh, index=False, lineterminator="\n")
    return Path(path)


def save_figure(fig, path, dpi: int = 130) -> Path:
    """Matplotlib figure to PNG (atomically), then closed."""
    import matplotlib.pyplot as plt
    with atomic(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return Path(path)
