"""File plumbing: space reservation, locking, clean-up after a failed write, checks and repair.

Crash safety: a run is written into a temporary group ``/runs/.partial-...``, the file is
flushed, the group is renamed to its final name and only then marked ``status = "complete"``
(and flushed again). Readers skip anything else, so an interrupted write never leaves a group
that reads as complete. Before any write the space is claimed (``_reserve``): HDF5 does not
survive a write that fails half-way.
"""

from __future__ import annotations

import errno
import os
import re
import shutil
import tempfile
import time
from pathlib import Path

import h5py

from ._layout import PARTIAL_PREFIX, _check_format

#: Seconds to retry opening a file that another process holds locked.
LOCK_TIMEOUT_S = 30.0


class ArchiveError(OSError):
    """Writing or reading an archive failed at the operating-system level (disk full, I/O error,
    locked file); the message is one line that names the file."""


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def _reserve(path, nbytes: int) -> None:
    """Make sure ``nbytes`` more can be written next to ``path`` before touching the file.

    HDF5 does not survive a write that fails half-way (a full disk can leave a file whose
    superblock points past its end), so the space is claimed first: a scratch file of
    ``nbytes`` is allocated in the same directory (``posix_fallocate``, which honours quotas)
    and removed again; the per-process file-size limit is checked too. Raises
    ``ArchiveError`` (one line naming ``path``) when the space is not there.
    """
    p = Path(path)
    d = p.parent if str(p.parent) else Path(".")
    size = p.stat().st_size if p.exists() else 0
    need = f"{nbytes / 2**20:.1f} MiB"
    try:
        import resource

        soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
        if soft != resource.RLIM_INFINITY and size + nbytes > soft:
            raise ArchiveError(f"{p}: writing {need} more would exceed the file-size limit "
                               f"({soft} bytes); nothing written")
    except ImportError:  # pragma: no cover - not on POSIX
        pass
    fallocate = getattr(os, "posix_fallocate", None)
    try:
        fd, scratch = tempfile.mkstemp(dir=d, prefix=".escape-reserve-")
    except OSError as exc:
        raise ArchiveError(f"{p}: no room to write {need}: {_one_line(exc)}; nothing written") from exc
    try:
        if fallocate is not None:
            fallocate(fd, 0, nbytes)
        elif shutil.disk_usage(d).free < nbytes:  # pragma: no cover - platforms without fallocate
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    except OSError as exc:
        if exc.errno in (errno.EOPNOTSUPP, errno.EINVAL, getattr(errno, "ENOTSUP", errno.EOPNOTSUPP)):
            if shutil.disk_usage(d).free >= nbytes:
                return
        raise ArchiveError(f"{p}: no room to write {need}: {_one_line(exc)}; nothing written") from exc
    finally:
        os.close(fd)
        os.remove(scratch)


def _io_error(exc: BaseException) -> bool:
    """An operating-system level failure: OSError, or the RuntimeError h5py raises when the
    HDF5 library's own writes fail (e.g. "Unable to flush file's cached information")."""
    return isinstance(exc, (OSError, RuntimeError)) and not isinstance(exc, ArchiveError)


def _abandon(f: h5py.File | None, group: h5py.Group | None, tmp: str | None, exc: BaseException) -> None:
    """Clean up after a failed write: remove the partial group unless the failure was an I/O
    error (then HDF5 is not asked to write anything more; readers skip the partial group)."""
    if f is None:
        return
    try:
        if not _io_error(exc) and group is not None and tmp is not None and tmp in group:
            del group[tmp]
        f.close()
    except Exception:  # noqa: BLE001 - the original error is the one to report
        pass


def _open(path, mode: str) -> h5py.File:
    """Open with HDF5 file locking where the file system supports it; retry while another
    process holds the lock (up to ``LOCK_TIMEOUT_S``)."""
    deadline = time.monotonic() + LOCK_TIMEOUT_S
    delay = 0.05
    while True:
        try:
            return h5py.File(path, mode, locking="best-effort")
        except OSError as exc:
            # HDF5: "unable to lock file, errno = 11, ..." (not "sblock->..." of other errors)
            if "unable to lock file" not in str(exc).lower() or time.monotonic() > deadline:
                raise
            time.sleep(delay)
            delay = min(2 * delay, 1.0)


def check_writable(path) -> None:
    """Raise ``ValueError`` (one line naming ``path``) unless a run can be appended to ``path``.

    Checks, without modifying anything: the directory exists and is writable; an existing
    file is writable, is HDF5, and is an empty file or an escape archive of ``FORMAT_VERSION``.

    Parameters
    ----------
    path : str or os.PathLike
        Archive file (created on the first append).
    """
    p = Path(path)
    d = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise ValueError(f"cannot write archive {p}: it is a directory")
    if not d.is_dir():
        raise ValueError(f"cannot write archive {p}: directory {d} does not exist")
    if not p.exists():
        if not os.access(d, os.W_OK | os.X_OK):
            raise ValueError(f"cannot write archive {p}: directory {d} is not writable")
        return
    if not os.access(p, os.W_OK):
        raise ValueError(f"cannot write archive {p}: the file is read-only")
    if p.stat().st_size == 0:
        raise ValueError(f"cannot write archive {p}: the file exists, is empty and is not HDF5")
    if not h5py.is_hdf5(p):
        raise ValueError(f"cannot write archive {p}: the file exists and is not HDF5")
    try:
        with _open(p, "r") as f:
            if len(f.attrs) == 0 and len(f) == 0:
                return
            _check_format(f, p)
    except OSError as exc:
        raise ValueError(f"cannot write archive {p}: {_one_line(exc)}") from None


def check_readable(path) -> None:
    """Raise ``ValueError`` (one line naming ``path``) unless ``path`` is a readable escape archive.

    Checks that it exists, is a file (not a directory), is readable, is HDF5 that opens (a
    truncated file does not) and carries this ``FORMAT_VERSION``.
    """
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"cannot read archive {p}: it is a directory, not an archive file")
    if not p.exists():
        raise ValueError(f"cannot read archive {p}: no such file")
    if not os.access(p, os.R_OK):
        raise ValueError(f"cannot read archive {p}: permission denied")
    if p.stat().st_size == 0 or not h5py.is_hdf5(p):
        raise ValueError(f"cannot read archive {p}: not an HDF5 file (an escape archive is written by "
                         "'escape sweep' or 'escape simulate --out')")
    try:
        with _open(p, "r") as f:
            _check_format(f, p)
    except OSError as exc:
        raise ValueError(f"cannot read archive {p}: {_one_line(exc)} (truncated or damaged?)") from None


_TRUNCATED = re.compile(r"truncated file: eof = (\d+).*?stored_eof = (\d+)")


def repair(path, *, drop_partial: bool = True) -> list[str]:
    """Make an archive usable again after a write that failed half-way; return what was done.

    - A write that failed for lack of space can leave the file shorter than its superblock
      says (HDF5 then refuses to open it: "truncated file"). The missing tail only ever held
      the unfinished run, so the file is extended with zeros to the recorded length; the runs
      written before are untouched.
    - With ``drop_partial``, the ``.partial-*`` groups of interrupted writes are deleted
      (their space is reclaimed only by ``h5repack``).

    Parameters
    ----------
    path : str or os.PathLike
        Archive file.
    drop_partial : bool
        Delete temporary groups left by interrupted writes.

    Returns
    -------
    list of str
        One line per action taken (empty if the file was fine).
    """
    done: list[str] = []
    try:
        _open(path, "r").close()
    except OSError as exc:
        m = _TRUNCATED.search(" ".join(str(exc).split()))
        if m is None:
            raise ValueError(f"{path}: cannot be repaired: {_one_line(exc)}") from None
        eof, stored = int(m.group(1)), int(m.group(2))
        if stored <= eof or eof != os.path.getsize(path):
            raise ValueError(f"{path}: cannot be repaired: {_one_line(exc)}") from None
        os.truncate(path, stored)
        done.append(f"extended {path} from {eof} to {stored} bytes (the length HDF5 recorded)")
    if drop_partial:
        with _open(path, "a") as f:
            for top in ("runs", "analysis"):
                if top in f:
                    for name in [n for n in f[top] if n.startswith(PARTIAL_PREFIX)]:
                        del f[top][name]
                        done.append(f"removed /{top}/{name}")
    return done

