"""Atomic file and folder writes: readers never see a half-written result.

Everything is first written under a hidden temporary name in the destination's own
folder (``.name.tmp-<pid>-<random>``, so the final rename stays on one filesystem), then
renamed into place on success and removed on error (and on SIGINT / SIGTERM in the CLIs,
:mod:`legosm.signals`). The temporary names of a process that died without cleaning up (SIGKILL,
power loss) are removed by the next write to the same destination (:func:`remove_stale`).
"""
from __future__ import annotations

import contextlib
import os
import secrets
import shutil
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_write_text", "atomic_write_bytes", "atomic_path", "atomic_dir", "remove_stale"]


def _temp_name(path: Path, kind: str = "tmp") -> Path:
    return path.parent / f".{path.name}.{kind}-{os.getpid()}-{secrets.token_hex(4)}"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def remove_stale(path) -> list[Path]:
    """Remove the temporary siblings of ``path`` (``.name.tmp-<pid>-*``, ``.name.old-<pid>-*``) whose process is
    gone; returns them. Another live process's temporaries are left alone."""
    path = Path(path)
    gone = []
    try:
        siblings = list(path.parent.glob(f".{glob_escape(path.name)}.*-*-*"))
    except OSError:
        return gone
    for p in siblings:
        kind, _, rest = p.name[len(path.name) + 2:].partition("-")
        pid = rest.split("-", 1)[0]
        if kind in ("tmp", "old") and pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            _remove(p)
            gone.append(p)
    return gone


def glob_escape(name: str) -> str:
    """``name`` with glob metacharacters escaped."""
    import glob

    return glob.escape(name)


def _remove(path: Path) -> None:
    """Delete a file, symlink or folder if it exists; never raises for a missing path."""
    if path.is_symlink() or path.is_file():
        path.unlink(missing_ok=True)
    elif path.is_dir():
        shutil.rmtree(path, ignore_errors=True)


def _commit(tmp: Path, path: Path, overwrite: bool) -> None:
    """Rename ``tmp`` to ``path``; replace an existing ``path`` only when ``overwrite``."""
    if not os.path.lexists(path):
        os.rename(tmp, path)
        return
    if not overwrite:
        raise FileExistsError(f"{path}: already exists (pass overwrite=True to replace it)")
    if not tmp.is_dir() and not (path.is_dir() and not path.is_symlink()):
        os.replace(tmp, path)  # file over file: atomic on POSIX
        return
    # A folder is involved: move the old one aside, move the new one in, then delete the old.
    old = _temp_name(path, "old")
    os.rename(path, old)
    try:
        os.rename(tmp, path)
    except BaseException:
        os.rename(old, path)
        raise
    _remove(old)


@contextlib.contextmanager
def atomic_path(path, *, overwrite: bool = True, nested: bool = False) -> Iterator[Path]:
    """Yield a not-yet-existing temporary path; rename it over ``path`` on success.

    The caller creates a file or a folder at the yielded path. On an exception it is
    deleted and ``path`` is left untouched. With ``nested=True`` the temporary path is
    ``.name.tmp-<random>/name`` so that writers which derive file names from the last
    path component (ROS 2 bags) see the final name.
    """
    path = Path(path)
    if not overwrite and os.path.lexists(path):
        raise FileExistsError(f"{path}: already exists (pass overwrite=True to replace it)")
    remove_stale(path)
    stage = _temp_name(path)
    if nested:
        stage.mkdir()
        tmp = stage / path.name
    else:
        tmp = stage
    try:
        yield tmp
        if not os.path.lexists(tmp):
            raise FileNotFoundError(f"{tmp}: nothing was written to the temporary path")
        _commit(tmp, path, overwrite)
    finally:
        _remove(stage)


def atomic_write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (replacing an existing file)."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())


def atomic_write_text(path, text: str, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` atomically (replacing an existing file)."""
    atomic_write_bytes(path, text.encode(encoding))


@contextlib.contextmanager
def atomic_dir(path, overwrite: bool = False) -> Iterator[Path]:
    """Yield a new empty temporary folder next to ``path``; rename it to ``path`` on success.

    If ``path`` exists: ``FileExistsError`` unless ``overwrite``, in which case the old
    folder is replaced. On an exception the temporary folder is removed.
    """
    path = Path(path)
    if not overwrite and os.path.lexists(path):
        raise FileExistsError(f"{path}: already exists (pass overwrite=True to replace it)")
    remove_stale(path)
    tmp = _temp_name(path)
    tmp.mkdir()
    try:
        yield tmp
        _commit(tmp, path, overwrite)
    finally:
        _remove(tmp)
