"""Compiled evaluation of CasADi Functions.

:func:`compiled` generates C code for a Function with CasADi's code
generator, compiles it with the machine's C compiler into a shared library
cached on disk (``$SUSOPT_CACHE``, default ``~/.cache/susopt``, keyed by a hash
of the generated source and the flags) and loads it with ``casadi.external``.
Where no compiler is found, or the cache cannot be written (an unwritable
home or ``$SUSOPT_CACHE``, no home at all), it gives one
:class:`~susopt.errors.PerformanceWarning` and returns the Function unchanged
(CasADi's virtual machine: same numbers, slower).

:class:`Evaluator` calls a Function through CasADi's buffer interface on
preallocated numpy arrays: no DM conversions per call, which dominate the cost
of a compiled rollout otherwise.
"""

from __future__ import annotations

import errno
import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

from ..errors import PerformanceWarning

CFLAGS = ("-O3", "-fPIC", "-shared", "-ffp-contract=off")
"""Compiler flags; ``-ffp-contract=off`` keeps results bit-identical to CasADi's VM."""

_notified = False


def cache_dir() -> Path:
    return Path(os.environ.get("SUSOPT_CACHE", Path.home() / ".cache" / "susopt"))


def compiler() -> str | None:
    """Path of the C compiler (``$CC``, else cc/gcc/clang), or None."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def _usable_compiler() -> str | None:
    """The compiler to use, or None (``SUSOPT_NO_COMPILE`` set, or none found:
    then a one-line notice, once)."""
    global _notified
    cc = compiler()
    if cc is None and not _notified:
        warnings.warn("no C compiler found; using CasADi's virtual machine (slower)", PerformanceWarning,
                      stacklevel=3)
        _notified = True
    return None if os.environ.get("SUSOPT_NO_COMPILE") else cc


def compiled(f: ca.Function, flags: tuple[str, ...] = ()) -> ca.Function:
    """``f`` compiled to native code (cached), or ``f`` itself without a
    compiler or a writable cache (:func:`shared_library`).

    ``flags`` are extra compiler flags (e.g. ``("-march=native",)``); with
    ``-march=native`` the cache key includes this machine's CPU model and flags.
    """
    if _usable_compiler() is None:
        return f
    try:
        with tempfile.TemporaryDirectory() as tmp:
            name = f"{f.name()}.c"
            gen = ca.CodeGenerator(name, {"with_header": False})
            gen.add(f)
            gen.generate(tmp + os.sep)
            source = Path(tmp, name).read_text()
    except OSError as exc:  # no writable temporary folder
        _no_cache(f"cannot write the generated C: {_reason(exc)}")
        return f
    library = shared_library(f.name(), source, flags)
    return f if library is None else ca.external(f.name(), str(library))


def _reason(exc: OSError) -> str:
    """An OSError as ``path: what`` (``[Errno 13] ...`` becomes ``Permission denied``)."""
    what = exc.strerror or str(exc)
    return f"{exc.filename}: {what}" if exc.filename else what


_cache_notified = False


def _no_cache(problem: str) -> None:
    """One PerformanceWarning per process: compiled code cannot be cached, so
    CasADi's virtual machine runs (same numbers, slower)."""
    global _cache_notified
    if not _cache_notified:
        warnings.warn(f"{problem}; using CasADi's virtual machine (same numbers, slower); set SUSOPT_CACHE to a "
                      "writable folder to compile", PerformanceWarning, stacklevel=3)
        _cache_notified = True


def shared_library(name: str, source: str, flags: tuple[str, ...] = ()) -> Path | None:
    """The shared library of C ``source`` (cached under :func:`cache_dir`
    by a hash of the source, flags and, with ``-march=native``, the CPU), or
    None without a compiler or a writable cache (after a one-line notice) or
    when it fails to compile (with the compiler's last line)."""
    cc = _usable_compiler()
    if cc is None:
        return None
    cflags = (*CFLAGS, *flags)
    machine = _cpu_signature() if "-march=native" in flags else ""
    key = hashlib.sha256(source.encode() + " ".join(cflags).encode() + machine.encode()).hexdigest()[:20]
    try:
        library = cache_dir() / f"{name}_{key}.so"
        if library.exists():
            return library
        library.parent.mkdir(parents=True, exist_ok=True)
        if not os.access(library.parent, os.W_OK | os.X_OK):
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(library.parent))
        return _build(cc, cflags, name, source, library)
    except RuntimeError as exc:  # Path.home(): no home folder known
        _no_cache(f"no compile cache folder: {exc}")
    except OSError as exc:  # an unwritable home or $SUSOPT_CACHE, no temporary folder
        _no_cache(f"cannot write the compile cache: {_reason(exc)}")
    return None


def _build(cc: str, cflags: tuple[str, ...], name: str, source: str, library: Path) -> Path | None:
    """Compile ``source`` into ``library`` (written whole, then renamed), or
    None after a one-line notice when the compiler fails."""
    partial = library.with_suffix(f".{os.getpid()}.tmp")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp, f"{name}.c")
        path.write_text(source)
        result = subprocess.run([cc, *cflags, str(path), "-o", str(partial), "-lm"], capture_output=True, text=True)
    if result.returncode != 0:
        text = result.stderr.strip().splitlines()
        full = [l for l in text if os.strerror(errno.ENOSPC) in l]  # a full disk: say so, not "ld returned 1"
        lines = full or [l for l in text if "error" in l] or text
        warnings.warn(f"compiling {name} failed; using CasADi's virtual machine: {lines[-1] if lines else ''}",
                      PerformanceWarning, stacklevel=3)
        partial.unlink(missing_ok=True)
        return None
    os.replace(partial, library)
    return library


def _cpu_signature() -> str:
    """CPU model and feature flags of this machine (for ``-march=native`` builds)."""
    import platform
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
        return platform.machine() + "".join(sorted({l for l in lines if l.startswith(("model name", "flags"))}))
    except OSError:
        return platform.machine() + platform.processor()


class Evaluator:
    """Fast repeated numeric calls of a Function with dense inputs and outputs.

    ``evaluator(*args)`` returns a list of numpy arrays (copies), one per
    output, shaped like the Function's outputs; with ``copy=False`` the
    evaluator's own output buffers (Fortran order, overwritten by the next call).
    """

    def __init__(self, f: ca.Function, copy: bool = True):
        dense = [f.sparsity_in(i).is_dense() for i in range(f.n_in())]
        dense += [f.sparsity_out(i).is_dense() for i in range(f.n_out())]
        if not all(dense):
            raise ValueError(f"Evaluator needs dense inputs and outputs; {f.name()} has sparse ones")
        self.function, self.copy = f, copy
        self._buffer, self._trigger = f.buffer()
        self._in = [np.zeros(f.size_in(i), order="F") for i in range(f.n_in())]
        self._out = [np.zeros(f.size_out(i), order="F") for i in range(f.n_out())]
        for i, a in enumerate(self._in):
            self._buffer.set_arg(i, memoryview(a.reshape(-1, order="F")))
        for i, a in enumerate(self._out):
            self._buffer.set_res(i, memoryview(a.reshape(-1, order="F")))

    def __call__(self, *args) -> list[np.ndarray]:
        for slot, value in zip(self._in, args):
            value = np.asarray(value, dtype=float)
            slot[...] = value.reshape(slot.shape, order="F") if value.size == slot.size else value
        self._trigger()
        return [a.copy() for a in self._out] if self.copy else list(self._out)
