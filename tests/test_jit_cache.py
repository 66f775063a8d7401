"""The compiled code's cache follows every compiled source (teleop_live.core.jit): a caller's cache
is dropped when a callee in another file changes, and kept while nothing changes."""

from __future__ import annotations

from pathlib import Path

from teleop_live.core import jit


def _package(root: Path) -> tuple[Path, Path]:
    (root / "__pycache__").mkdir(parents=True)
    (root / "sub" / "__pycache__").mkdir(parents=True)
    callee = root / "callee.py"
    callee.write_text("from numba import njit\n\n@njit\ndef f(x):\n    return x + 1\n")
    (root / "caller.py").write_text("from numba import njit\nfrom .callee import f\n")
    (root / "gui.py").write_text("x = 1\n")  # compiles nothing: not in the digest
    cached = root / "sub" / "__pycache__" / "caller.g-3.py311.1.nbc"
    return callee, cached


def _cache(cached: Path) -> None:
    cached.write_bytes(b"compiled")
    cached.with_suffix(".nbi").write_bytes(b"index")


def test_a_callee_edited_drops_every_cache_and_nothing_else_does(tmp_path: Path) -> None:
    callee, cached = _package(tmp_path)
    _cache(cached)
    assert jit.drop_stale_caches(tmp_path) == 2  # no stamp yet: caches of unknown sources
    _cache(cached)
    assert jit.drop_stale_caches(tmp_path) == 0 and cached.exists()  # nothing changed
    (tmp_path / "gui.py").write_text("x = 2\n")
    assert jit.drop_stale_caches(tmp_path) == 0 and cached.exists()  # not compiled code
    callee.write_text(callee.read_text().replace("x + 1", "x + 2"))
    assert jit.drop_stale_caches(tmp_path) == 2 and not cached.exists()
    assert (tmp_path / "sub" / "__pycache__").is_dir()  # the folders stay, with their .pyc


def test_the_import_stamps_the_package_with_its_compiled_sources() -> None:
    """Importing teleop_live.core.jit ran the check on the package itself: the stamp beside its
    caches is the digest of its compiled sources, so a second check drops nothing."""
    stamp = jit.ROOT / "__pycache__" / jit.STAMP
    assert stamp.read_text(encoding="ascii").strip() == jit.sources_digest()
    assert jit.drop_stale_caches() == 0
