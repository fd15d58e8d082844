"""A small on-disk cache of computed theory, in the user's cache directory.

Where it lives: ``$ESCAPE_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/escape``, else
``~/.cache/escape``: a place every install (editable or wheel) finds and may write. Each entry is
one JSON file named by the SHA-256 of its key, which must name everything the value depends on;
``code_digest()`` is the digest of the theory's source files, so a change of the solver or the
Hamiltonian makes every older entry a miss instead of a stale answer. A cache that cannot be
read or written is no error: ``load`` returns None and ``store`` does nothing (the value is
computed again next time). ``ESCAPE_CACHE_DIR=off`` turns the cache off.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import tempfile
from pathlib import Path

__all__ = ["cache_dir", "code_digest", "load", "store"]

#: Source files whose code decides a WKB action (the digest of ``code_digest``).
_THEORY_SOURCES = ("hamiltonian.py", "noise.py", "potential.py", "problem.py", "wkb")


def cache_dir() -> Path | None:
    """The cache directory (not created here), or None when ``ESCAPE_CACHE_DIR=off``."""
    env = os.environ.get("ESCAPE_CACHE_DIR")
    if env:
        return None if env.strip().lower() == "off" else Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "escape"


@functools.cache
def code_digest() -> str:
    """SHA-256 (32 hex digits) of the theory's source files (``_THEORY_SOURCES``)."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for name in _THEORY_SOURCES:
        p = root / name
        for f in sorted(p.rglob("*.py")) if p.is_dir() else [p]:
            h.update(f.relative_to(root).as_posix().encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:32]


def _path(kind: str, key: str) -> Path | None:
    d = cache_dir()
    if d is None:
        return None
    return d / kind / (hashlib.sha256(key.encode()).hexdigest()[:40] + ".json")


def load(kind: str, key: str):
    """The value stored under ``(kind, key)``, or None (a miss, or an unreadable entry)."""
    p = _path(kind, key)
    if p is None:
        return None
    try:
        d = json.loads(p.read_text())
    except (OSError, ValueError):
        return None
    return d.get("value") if isinstance(d, dict) and d.get("key") == key else None


def store(kind: str, key: str, value) -> None:
    """Store ``value`` (JSON-able; NaN allowed) under ``(kind, key)``, atomically."""
    p = _path(kind, key)
    if p is None:
        return
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=".tmp-", suffix=".json")
        try:
            with os.fdopen(fd, "w") as f:
                json.dump({"key": key, "value": value}, f, allow_nan=True)
            os.replace(tmp, p)
        except BaseException:
            os.unlink(tmp)
            raise
    except OSError:
        pass
