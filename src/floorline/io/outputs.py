"""Output paths checked before a run and written safely (issue 12 items 2 and 4, issue 10 item 10).

Three rules every command follows:

* **Check first.** :func:`check_out_folder` and :func:`check_out_file` fail before any work when the
  output cannot be written (an existing file where a folder is wanted, a folder below a regular file,
  a read-only or full file system), so a finished run is never lost at the end.
* **One line for a failed write.** :func:`writing` turns an ``OSError`` (read-only file system, no
  space left, permission) into an :class:`~floorline.errors.InputError` naming the path.
* **Nothing half-written that looks whole.** Files go through a temporary name in the same folder
  and ``os.replace`` (:func:`atomic_write_bytes`); a folder of many files is built under a hidden
  temporary name and renamed into place at the end (:func:`staged_folder`), so after a kill the output
  is either absent or complete.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from floorline.errors import InputError


def _nearest_existing(path: Path) -> Path:
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _probe_writable(folder: Path, shown: Path, field: str) -> None:
    """Create and remove a temporary file in ``folder`` (works as root, where ``os.access`` lies)."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=".floorline-probe-", dir=folder)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise InputError(f"cannot write in {folder} ({exc.strerror})", path=shown, field=field) from exc


def check_out_folder(path: str | Path, field: str = "--out") -> Path:
    """Refuse an output folder that cannot be written, before any work is done.

    Creates nothing: the nearest existing ancestor must be a folder in which a file can be created.
    """
    path = Path(path)
    if path.exists():
        if not path.is_dir():
            raise InputError("exists and is not a folder", path=path, field=field)
        _probe_writable(path, path, field)
        return path
    anc = _nearest_existing(path)
    if not anc.is_dir():
        raise InputError(f"cannot create: {anc} is a file, not a folder", path=path, field=field)
    _probe_writable(anc, path, field)
    return path


def check_out_file(path: str | Path, field: str = "--out", *, force: bool = False) -> Path:
    """Refuse an output file that exists (unless ``force``), is a folder, or cannot be created."""
    path = Path(path)
    if path.is_dir():
        raise InputError("is a folder, not a file", path=path, field=field)
    if path.exists() and not force:
        raise InputError("exists (use --force to overwrite it)", path=path, field=field)
    anc = _nearest_existing(path.parent) if not path.parent.exists() else path.parent
    if not anc.is_dir():
        raise InputError(f"cannot create: {anc} is a file, not a folder", path=path, field=field)
    _probe_writable(anc, path, field)
    return path


@contextlib.contextmanager
def writing(path: str | Path) -> Iterator[None]:
    """Turn an ``OSError`` raised inside into one ``InputError`` line naming the file written."""
    try:
        yield
    except OSError as exc:
        where = exc.filename if exc.filename else path
        why = exc.strerror or str(exc) or type(exc).__name__
        raise InputError(f"cannot write ({why})", path=where) from exc


def atomic_write_bytes(path: str | Path, data: bytes, *, fsync: bool = True) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and ``os.replace``.

    A failure (including ``KeyboardInterrupt``) leaves no temporary file; an ``OSError`` becomes an
    ``InputError`` naming ``path``.
    """
    path = Path(path)
    tmp: str | None = None
    with writing(path):
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            with os.fdopen(fd, "wb") as f:
                f.write(data)
                f.flush()
                if fsync:
                    os.fsync(f.fileno())
            os.replace(tmp, path)
            tmp = None
        finally:
            if tmp is not None and os.path.exists(tmp):
                os.unlink(tmp)


def atomic_write_text(path: str | Path, text: str, *, fsync: bool = True) -> None:
    atomic_write_bytes(path, text.encode("utf-8"), fsync=fsync)


def partial_name(out: Path) -> str:
    """Prefix of the hidden folders :func:`staged_folder` builds ``out`` in."""
    return f".{out.name}.partial-"


def stale_partials(out: str | Path) -> list[Path]:
    """Hidden partial folders of ``out`` left by killed runs (their process no longer exists)."""
    out = Path(out)
    if not out.parent.is_dir():
        return []
    found = []
    for p in out.parent.glob(partial_name(out) + "*"):
        pid = p.name.rsplit("-", 1)[-1]
        alive = False
        if pid.isdigit() and int(pid) != os.getpid():
            try:
                os.kill(int(pid), 0)
                alive = True
            except ProcessLookupError:
                alive = False
            except PermissionError:
                alive = True
        if not alive:
            found.append(p)
    return found


@contextlib.contextmanager
def staged_folder(out: str | Path, *, create: bool = True) -> Iterator[Path]:
    """Build the folder ``out`` under a hidden temporary name beside it; rename it into place on success.

    ``out`` must be absent or an empty folder. On an exception the temporary folder is removed; after
    a kill it stays hidden (``.NAME.partial-PID/``) and the next run removes it. Either way ``out`` is
    absent or complete. With ``create=False`` the temporary folder is not made (for writers that
    insist on creating their folder themselves, as rosbags' ``Writer`` does).
    """
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InputError("exists and is not empty", path=out)
    with writing(out):
        out.parent.mkdir(parents=True, exist_ok=True)
        for p in stale_partials(out):
            shutil.rmtree(p, ignore_errors=True)
        # The folder is built as ``.NAME.partial-PID/NAME``: files whose names follow the folder's
        # (rosbags names the MCAP file after it) are right once it is moved into place.
        root = out.parent / f"{partial_name(out)}{os.getpid()}"
        if root.exists():
            shutil.rmtree(root)
        root.mkdir()
        tmp = root / out.name
        if create:
            tmp.mkdir()
    try:
        yield tmp
        with writing(out):
            if out.is_dir():
                out.rmdir()  # empty (checked above); os.rename onto a non-empty folder would fail
            os.rename(tmp, out)
    finally:
        if root.exists():
            shutil.rmtree(root, ignore_errors=True)
