"""Sweeps on a Dask distributed cluster: each worker thread builds its own compiled evaluator."""

from __future__ import annotations

import tempfile
import threading
from pathlib import Path

import numpy as np

from ...config import load
from ...errors import SusoptError
from .checkpoint import config_hash
from .evaluate import Sweep
from .spec import section

_WORKER = threading.local()  # per worker thread: config hash -> Sweep
_BUILD_LOCK = threading.Lock()  # CasADi graph construction is not thread-safe


def _dask_chunk(text: str, name: str, digest: str, case: int, start: int, stop: int) -> np.ndarray:
    """Dask task: metric values of plan rows [start, stop) of the config ``text``
    in its scenario number ``case``.
    Each worker thread builds (once, under a lock) and keeps its own compiled
    Sweep with one kernel thread."""
    cache = _WORKER.__dict__.setdefault("sweeps", {})
    sweep = cache.get((digest, case))
    if sweep is None:
        with _BUILD_LOCK:
            with tempfile.TemporaryDirectory() as tmp:
                path = Path(tmp, name)
                path.write_text(text)
                config = load(path)
            got = config_hash(config, section(config))
            if got != digest:
                raise SusoptError(f"worker's susopt computes config hash {got}, client {digest}: "
                                   "install the same susopt version on the workers")
            spec = section(config)
            sweep = cache[digest, case] = Sweep(spec.cases(config)[case][1], threads=1, spec=spec)
    return sweep.evaluate(sweep.spec.plan.rows(start, stop))


def run_dask(config, scheduler, digest, case, todo, bounds, write):
    """Chunks ``todo`` of scenario ``case`` on the Dask cluster at ``scheduler``; ``write`` each
    result as it arrives (at most two tasks in flight per worker thread)."""
    from distributed import Client, as_completed

    merged = config.source is not None and config.source.bases  # the workers have no base files
    text, name = config.source.text() if merged else config.path.read_text(), config.path.name
    with Client(scheduler, timeout="20s") as client:
        slots = max(2, 2 * sum(client.nthreads().values()))
        queue = list(todo)
        running = as_completed()

        def submit(i):
            running.add(client.submit(_dask_chunk, text, name, digest, case, *bounds[i],
                                      key=f"sweep-{digest}-{case}-{i}", pure=False))

        for _ in range(min(slots, len(queue))):
            submit(queue.pop(0))
        for future in running:
            write(int(future.key.rsplit("-", 1)[1]), future.result())
            if queue:
                submit(queue.pop(0))


CONNECT_TIMEOUT = 2.0
"""Seconds a scheduler address is given to accept a TCP connection before any work."""


def check_reachable(address: str) -> None:
    """Refuse, in one line (exit 2), a ``tcp://`` (or bare ``HOST:PORT``)
    scheduler address that accepts no connection within :data:`CONNECT_TIMEOUT`
    s, or whose peer sends no Dask handshake (a scheduler sends one at once: a
    frame length of 8 bytes, little endian, then the frames) in that time;
    ``tls://`` is checked for the connection only, other schemes are left to dask."""
    import socket
    from urllib.parse import urlsplit

    from ...errors import ConfigError
    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    if parts.scheme not in ("tcp", "tls"):
        return
    try:
        host, port = parts.hostname, parts.port or 8786
    except ValueError:
        host = port = None
    if not host:
        raise ConfigError("--scheduler", "", f"{address!r} is not a scheduler address: expected tcp://HOST:PORT")
    try:
        with socket.create_connection((host, port), timeout=CONNECT_TIMEOUT) as sock:
            head = sock.recv(8) if parts.scheme == "tcp" else None
    except OSError as exc:
        raise ConfigError("--scheduler", "", f"no Dask scheduler answers at {host}:{port} within "
                          f"{CONNECT_TIMEOUT:g} s ({exc.strerror or type(exc).__name__}); start one "
                          "(`dask scheduler`) or leave --scheduler out") from None
    if head is not None and not (len(head) == 8 and 0 < int.from_bytes(head, "little") < 2**20):
        raise ConfigError("--scheduler", "", f"{host}:{port} accepts connections but sends no Dask handshake; "
                          "is it a Dask scheduler's address (default port 8786)?")


def dask_available() -> bool:
    """Whether the optional dependency dask.distributed is installed."""
    import importlib.util
    return importlib.util.find_spec("distributed") is not None
