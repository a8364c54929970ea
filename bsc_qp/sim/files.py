"""The one atomic file writer of the project (episode records, study tables and paths, plots' data).

A file is written to a unique temporary name in the target's folder and moved
into place with :func:`os.replace`, so a reader never sees half a file and a
crash leaves the old file intact. The temporary file is created with mode
``0o666`` filtered by the process umask, like ``open(path, "w")`` (so records
get the same permissions as PNG and CSV outputs, typically 0644).
Errors name the caller's path, never the temporary one.
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path

__all__ = ["write_bytes_atomic", "write_text_atomic", "check_output_path"]


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes, *, make_parents: bool = False) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same folder, ``fsync`` and :func:`os.replace`.

    Args:
        path: Target file.
        data: Its new content.
        make_parents: Create missing parent folders first.

    Raises:
        OSError: The folder is missing or not writable, or ``path`` is a directory; ``filename`` is ``path``.
    """
    target = Path(path)
    if make_parents:
        target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.parent / f".{target.name}.{secrets.token_hex(4)}.tmp"
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    except OSError as exc:
        raise type(exc)(exc.errno, exc.strerror, str(target)) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError):
            raise type(exc)(exc.errno, exc.strerror, str(target)) from None
        raise


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    """:func:`write_bytes_atomic` of UTF-8 text."""
    write_bytes_atomic(path, text.encode("utf-8"))


def check_output_path(path: str | os.PathLike[str]) -> str | None:
    """Why ``path`` cannot be written as a file (None when it can): checked before any work is done."""
    p = Path(path)
    if p.is_dir():
        return f"{p} is a directory; give a file name"
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        return f"{p}: folder {parent} does not exist"
    if p.exists() and not os.access(p, os.W_OK):
        return f"{p}: file is not writable"
    probe = parent / f".{p.name}.{secrets.token_hex(4)}.probe"
    try:  # the writer's own first step: a new file in that folder (catches read-only and pseudo file systems)
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
    except OSError as exc:
        return f"{p}: cannot write in folder {parent} ({exc.strerror})"
    try:
        os.unlink(probe)
    except OSError:
        pass
    return None
