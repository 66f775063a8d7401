"""The numba options every compiled function of the package uses, and the care of their cache.

numba's on-disk cache checks only the stamp of the file a function is written in, but a
compiled function embeds every compiled function it calls, from other modules too: after an
edit of a callee in a checkout (``network_step`` in ``controllers/proposed.py``), the cache of
a caller in an unchanged file (``nftsm_torque``) would still load and give the old numbers.
So, on import, the caches beside the package's sources are dropped whenever any source that
compiles code has changed since they were written (:func:`drop_stale_caches`). An install is
new files and compiles afresh anyway; with ``NUMBA_CACHE_DIR`` set numba keeps its cache
elsewhere, which this does not reach.
"""

from __future__ import annotations

import hashlib
import os
from importlib.resources import files
from pathlib import Path

JIT = {"cache": True, "nogil": True, "error_model": "numpy"}
"""On-disk cache (compiled once per install), no GIL (the live loop's thread runs beside
Zenoh's), numpy's error model (x / 0 gives inf, as the numpy reference does)."""

ROOT = Path(str(files("teleop_live")))
"""The package's folder."""
STAMP = "jit-sources.sha256"
"""The file, in the package's ``__pycache__``, holding the digest of the compiled sources the
caches were written from."""
CACHE_SUFFIXES = (".nbi", ".nbc")
"""numba's index and data files."""


def sources_digest(root: Path = ROOT) -> str:
    """SHA-256 over the path and text of every module under ``root`` that compiles code (this
    one among them: its options are compiled in)."""
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        text = path.read_bytes()
        if b"njit" in text:
            h.update(path.relative_to(root).as_posix().encode() + b"\0" + text + b"\0")
    return h.hexdigest()


def drop_stale_caches(root: Path = ROOT) -> int:
    """Delete numba's cache files under ``root`` if the compiled sources changed since the
    stamp was written, then write the stamp; returns how many files went. Does nothing where
    the package's folder cannot be written (a read-only install)."""
    cache = root / "__pycache__"
    if not os.access(root, os.W_OK):
        return 0
    digest = sources_digest(root)
    stamp = cache / STAMP
    try:
        if stamp.read_text(encoding="ascii").strip() == digest:
            return 0
    except OSError:
        pass
    dropped = 0
    for folder in root.rglob("__pycache__"):
        for path in folder.iterdir():
            if path.suffix in CACHE_SUFFIXES:
                try:
                    path.unlink()
                    dropped += 1
                except OSError:
                    pass  # another process dropped it first
    try:
        cache.mkdir(exist_ok=True)
        tmp = cache / f"{STAMP}.{os.getpid()}"
        tmp.write_text(digest + "\n", encoding="ascii")
        tmp.replace(stamp)
    except OSError:
        pass
    return dropped


drop_stale_caches()
