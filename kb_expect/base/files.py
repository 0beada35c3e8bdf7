"""Paths from users, checked: every OS error becomes one clear :class:`InputError`.

A path on a command line, in a world file or in a request can be missing, a folder, too
long, hold a NUL character, loop through symlinks or lie under a read-only folder. Python
answers each with a different exception (``FileNotFoundError``, ``IsADirectoryError``,
``OSError(ENAMETOOLONG)``, ``ValueError`` for a NUL, ``RuntimeError`` for a symlink loop in
``Path.resolve``), and their messages repeat the whole path, which may be thousands of
characters long. These helpers turn all of them into one short line naming the field.

>>> import tempfile, pathlib
>>> folder = pathlib.Path(tempfile.mkdtemp())
>>> read_bytes(folder / "nosuch.yaml", limit=10, field="world")  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
kb_expect.errors.InputError: world: ... no such file
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from kb_expect.base.limits import change_hint
from kb_expect.errors import InputError

__all__ = ["os_problem", "show_path", "check_path_text", "read_bytes", "check_folder",
           "output_folder", "output_file", "remove_new_database", "write_all"]

_SHOWN = 120
"""At most this many characters of a path are repeated in a message."""


def show_path(path: str | os.PathLike[str]) -> str:
    """``path`` quoted for a message, shortened in the middle when it is very long."""
    text = os.fspath(path)
    if len(text) > _SHOWN:
        text = f"{text[:60]}...{text[-50:]} ({len(text)} characters)"
    return repr(text)


def os_problem(exc: BaseException) -> str:
    """What went wrong, in a few words, without repeating the path."""
    if isinstance(exc, FileNotFoundError):
        return "no such file"
    if isinstance(exc, IsADirectoryError):
        return "is a folder, not a file"
    if isinstance(exc, NotADirectoryError):
        return "a part of the path is not a folder"
    if isinstance(exc, PermissionError):
        return "permission denied"
    if isinstance(exc, OSError):
        if exc.errno == errno.ENAMETOOLONG:
            return "the path is too long"
        if exc.errno == errno.ELOOP:
            return "the path loops through symbolic links"
        if exc.errno == errno.EROFS:
            return "the file system is read-only"
        if exc.errno == errno.ENOSPC:
            return "no space left on the device"
        return exc.strerror or type(exc).__name__
    if isinstance(exc, RuntimeError) and "loop" in str(exc).lower():
        return "the path loops through symbolic links"
    if isinstance(exc, ValueError) and "null" in str(exc).lower():
        return "the path contains a NUL character"
    return str(exc)


def check_path_text(path: str | os.PathLike[str], field: str) -> Path:
    """``path`` as a :class:`Path`, refusing text no operating system accepts (empty, or
    with a NUL character) before it reaches a system call."""
    text = os.fspath(path)
    if not text:
        raise InputError("the path is empty", field=field)
    if "\0" in text:
        raise InputError(f"{show_path(text)}: the path contains a NUL character", field=field)
    return Path(text)


def read_bytes(path: str | os.PathLike[str], *, limit: int, field: str,
               what: str = "file", limit_name: str = "", quote: bool = True) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them, or InputError.

    ``limit_name`` names the bound of :class:`kb_expect.base.limits.Limits` for the message;
    ``quote=False`` leaves the path out of it (when the caller names the file already).
    """
    p = check_path_text(path, field)
    where = f"{show_path(p)}: " if quote else ""
    how = f" {change_hint(limit_name)}" if limit_name else ""
    try:
        # O_NONBLOCK: opening a named pipe must not wait for a writer; it is refused below
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as f:
            info = os.fstat(fd)
            if not stat.S_ISREG(info.st_mode):
                raise InputError(f"{where}not a regular file (a pipe, a socket or a device)",
                                 field=field)
            size = info.st_size
            if size > limit:
                raise InputError(f"{where}the {what} has {size} bytes, more than the limit "
                                 f"of {limit}{how}", field=field)
            data = f.read(limit + 1)
    except InputError:
        raise
    except FileNotFoundError:
        raise InputError(f"{where}no such {what}", field=field) from None
    except (OSError, ValueError, RuntimeError) as exc:
        raise InputError(f"{where}{os_problem(exc)}", field=field) from None
    if len(data) > limit:  # a file that grew meanwhile
        raise InputError(f"{where}the {what} is larger than the limit of {limit} "
                         f"bytes{how}", field=field)
    return data


def check_folder(path: str | os.PathLike[str], field: str) -> Path:
    """``path`` if it is an existing folder (to read from), else InputError."""
    p = check_path_text(path, field)
    try:
        if not p.is_dir():
            problem = "is not a folder" if p.exists() else "no such folder"
            raise InputError(f"{show_path(p)}: {problem}", field=field)
    except InputError:
        raise
    except (OSError, ValueError, RuntimeError) as exc:
        raise InputError(f"{show_path(p)}: {os_problem(exc)}", field=field) from None
    return p


def output_folder(path: str | os.PathLike[str], field: str) -> Path:
    """Create the folder ``path`` (and its parents) if needed; InputError if it cannot be
    made or written to."""
    p = check_path_text(path, field)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise InputError(f"{show_path(p)}: exists and is not a folder", field=field) from None
    except (OSError, ValueError, RuntimeError) as exc:
        raise InputError(f"{show_path(p)}: cannot be created: {os_problem(exc)}",
                         field=field) from None
    if not os.access(p, os.W_OK | os.X_OK):
        raise InputError(f"{show_path(p)}: the folder is not writable", field=field)
    return p


def output_file(path: str | os.PathLike[str], field: str) -> Path:
    """Check that ``path`` can be written (created, or opened for writing if it exists);
    InputError naming the problem. Nothing is created."""
    p = check_path_text(path, field)
    try:
        if p.is_dir():
            raise InputError(f"{show_path(p)}: is a folder, not a file", field=field)
        parent = p.parent if str(p.parent) else Path(".")
        if not parent.is_dir():
            raise InputError(f"{show_path(p)}: its folder does not exist", field=field)
        if p.exists() and not os.access(p, os.W_OK):
            raise InputError(f"{show_path(p)}: the file is read-only", field=field)
        if not p.exists() and not os.access(parent, os.W_OK | os.X_OK):
            raise InputError(f"{show_path(p)}: its folder is not writable", field=field)
    except InputError:
        raise
    except (OSError, ValueError, RuntimeError) as exc:
        raise InputError(f"{show_path(p)}: {os_problem(exc)}", field=field) from None
    return p


def remove_new_database(path: str | os.PathLike[str]) -> None:
    """Remove an empty SQLite database file (and its ``-wal``, ``-shm`` and ``-journal``)
    that a failed opening created, so a refused path is left as it was; a file that holds
    anything is never touched, and a failure to remove is ignored (the opening's own error
    is the one that matters)."""
    p = Path(path)
    try:
        if p.stat().st_size != 0:
            return
        for extra in ("-wal", "-shm", "-journal"):
            Path(str(p) + extra).unlink(missing_ok=True)
        p.unlink()
    except OSError:
        pass


def write_all(fd: int, data: bytes) -> None:
    """Write all of ``data`` to the file descriptor ``fd``: :func:`os.write` may write less
    than it is given (a pipe, a signal), so it is called until nothing is left.

    >>> import tempfile
    >>> with tempfile.TemporaryFile() as f:
    ...     write_all(f.fileno(), b"one line\\n")
    ...     _ = f.seek(0)
    ...     f.read()
    b'one line\\n'
    """
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]
