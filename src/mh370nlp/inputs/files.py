"""Input files are regular files: what is wrong with a path that should be one, and its bytes read safely.

A FIFO would block the reader forever and a device (``/dev/zero``) never ends, so neither is opened for reading
as if it were a file: :func:`file_fault` names what the path is from its ``stat`` (which does not block), and
:func:`read_input` opens without blocking and checks the opened file again, so that a path swapped for a FIFO
between the two is refused too.  Symbolic links are followed: a link to a regular file is a regular file.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path


def _kind_fault(mode: int) -> str | None:
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "is a directory, not a file"
    if stat.S_ISFIFO(mode):
        return "is a FIFO (a named pipe), not a regular file"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "is a device, not a regular file"
    if stat.S_ISSOCK(mode):
        return "is a socket, not a regular file"
    return "is not a regular file"


def file_fault(path: str | Path) -> str | None:
    """Why ``path`` cannot be an input file (missing, a directory, a FIFO, a device, empty), or None."""
    try:
        st = os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        return "no such file"
    except OSError as exc:
        return f"cannot read: {exc.strerror or exc}"
    except ValueError:  # an embedded NUL byte
        return "not a valid path"
    fault = _kind_fault(st.st_mode)
    if fault is None and st.st_size == 0:
        return "is empty"
    return fault


class InputFileFault(Exception):
    """(internal) What :func:`read_input` found wrong; the caller names the file and key in its own error."""

    def __init__(self, fault: str):
        super().__init__(fault)
        self.fault = fault


def read_input(path: str | Path) -> bytes:
    """The bytes of the regular file ``path``; anything else raises :class:`InputFileFault` with the fault text
    of :func:`file_fault`.  The file is opened without blocking (a FIFO put there after the check does not hang)
    and checked again once open."""
    fault = file_fault(path)
    if fault is not None:
        raise InputFileFault(fault)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except OSError as exc:
        raise InputFileFault(f"cannot read: {exc.strerror or exc}") from None
    try:
        fault = _kind_fault(os.fstat(fd).st_mode)
        if fault is not None:
            raise InputFileFault(fault)
        with os.fdopen(fd, "rb", closefd=False) as fh:
            return fh.read()
    except OSError as exc:
        raise InputFileFault(f"cannot read: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
