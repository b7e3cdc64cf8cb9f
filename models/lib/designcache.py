"""Slow designs (an LQR gain, say) cached by a hash of everything they are computed from.

The autopilot designs its gains with python-control, whose import alone (scipy.signal and more)
costs about a second here, paid at every run. The gain is a pure function of the design's
matrices, so it is looked up by the SHA-256 of their bytes:

1. in the file shipped inside the FMU beside the unit (``designs.json``, made at FMU build time
   for the default parameters by :func:`recording`);
2. in the per-user cache (``designs/`` in the kernel cache folder, see
   :func:`models.lib.ckernel.kernel_dir`), one JSON file per design, written atomically;
3. else computed (importing what the design needs) and stored in the per-user cache.

Values are stored as shortest round-trip decimals, so a cached gain is bit for bit the one that
was computed, and a run with a cached design never imports the design tool.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Callable

import numpy as np

from .ckernel import kernel_dir

FORMAT = "valvesim-design-1"
SHIPPED = "designs.json"
_SHIPPED_MEMO: dict = {}  # shipped file -> its entries, per process
_RECORDING: list | None = None


def key(kind: str, arrays) -> str:
    """SHA-256 of the design's kind and its input arrays (dtype float64, shape, bytes)."""
    h = hashlib.sha256(f"{FORMAT}\0{kind}\0".encode())
    for a in arrays:
        a = np.ascontiguousarray(a, dtype=np.float64)
        h.update(repr(a.shape).encode() + b"\0" + a.tobytes())
    return h.hexdigest()


def cache_dir() -> Path:
    return kernel_dir() / "designs"


def _entry(kind: str, value: np.ndarray) -> dict:
    return {"kind": kind, "shape": list(value.shape), "values": value.ravel().tolist()}


def _value(entry: dict) -> np.ndarray:
    return np.array(entry["values"], dtype=np.float64).reshape(entry["shape"])


def _shipped(shipped_dir: Path | None) -> dict:
    if shipped_dir is None:
        return {}
    f = Path(shipped_dir) / SHIPPED
    if f not in _SHIPPED_MEMO:
        try:
            _SHIPPED_MEMO[f] = json.loads(f.read_text())
        except (OSError, ValueError):
            _SHIPPED_MEMO[f] = {}
    return _SHIPPED_MEMO[f]


def cached(kind: str, arrays, compute: Callable[[], np.ndarray],
           shipped_dir: Path | None = None) -> np.ndarray:
    """The design of ``kind`` from ``arrays``: shipped, cached, or ``compute()``d and cached."""
    k = key(kind, arrays)
    entry = _shipped(shipped_dir).get(k)
    if entry is None:
        f = cache_dir() / f"{k}.json"
        try:
            entry = json.loads(f.read_text())
        except (OSError, ValueError):
            entry = None
    if entry is None:
        entry = _entry(kind, np.asarray(compute(), dtype=np.float64))
        _store(k, entry)
    if _RECORDING is not None:
        _RECORDING.append((k, entry))
    return _value(entry)


def _store(k: str, entry: dict) -> None:
    """Write one design into the per-user cache, atomically; a cache that cannot be written is
    skipped (the design is computed again next time)."""
    try:
        d = cache_dir()
        d.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{k[:12]}.", suffix=".json", dir=d)
        with os.fdopen(fd, "w") as f:
            json.dump(entry, f)
        os.chmod(tmp, 0o644)
        os.replace(tmp, d / f"{k}.json")
    except OSError:
        pass


@contextmanager
def recording():
    """Collect every design looked up inside the block; yields the list, whose
    :func:`shipped_file` is the ``designs.json`` an FMU ships."""
    global _RECORDING
    previous, _RECORDING = _RECORDING, []
    try:
        yield _RECORDING
    finally:
        _RECORDING = previous


def shipped_file(entries) -> bytes:
    """``designs.json`` for the recorded ``entries``."""
    return json.dumps(dict(entries), indent=0, sort_keys=True).encode()
