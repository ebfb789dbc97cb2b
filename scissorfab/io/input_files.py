"""Reading what a user names as input: regular files only, and never more than a cap.

A FIFO would block for ever and a device such as ``/dev/zero`` would be read until memory
runs out, so anything but a regular file is refused before it is opened; a file larger
than :data:`MAX_INPUT_BYTES` is refused before it is read.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from ..errors import Code, Problem

__all__ = ["MAX_INPUT_BYTES", "read_input_bytes", "describe_size"]

#: Design, SVG and structure files: far above any real one (a 5,000-unit structure file
#: is about 2 MB), far below what would take long to parse.
MAX_INPUT_BYTES = 10 * 2**20


def describe_size(n: int) -> str:
    return f"{n / 2**20:.1f} MB" if n >= 2**20 else f"{n / 2**10:.0f} KB"


def _kind(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "FIFO"
    if stat.S_ISSOCK(mode):
        return "socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "device"
    return "special file"


def read_input_bytes(path, *, what: str, error, limit: int = MAX_INPUT_BYTES,
                     missing: str | None = None) -> bytes:
    """The bytes of the regular file ``path``, or ``error`` raised with one line.

    Parameters
    ----------
    path : path
    what : str
        What the file should be, for messages ("design file", "structure file").
    error : type
        The exception class to raise (a :class:`~scissorfab.errors.ScissorfabError`).
    limit : int
        Largest size read (bytes).
    missing : str, optional
        The message for a file that does not exist (default ``"<path>: file not found"``).
    """
    path = Path(path)

    def refused(rule: str):
        return error(Problem("", rule, Code.FILE, where=str(path)))

    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise (error(missing) if missing else refused("file not found")) from None
    except (OSError, ValueError) as exc:
        raise refused(f"cannot be read ({getattr(exc, 'strerror', None) or exc})") from None
    if stat.S_ISDIR(st.st_mode):
        raise refused(f"is a folder, not a {what}")
    if not stat.S_ISREG(st.st_mode):
        raise refused(f"is a {_kind(st.st_mode)}, not a {what}: give a regular file")
    if st.st_size > limit:
        raise refused(f"{describe_size(st.st_size)}, larger than the {describe_size(limit)} "
                      f"a {what} may be")
    try:
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise refused(f"cannot be read ({exc.strerror or exc})") from None
    if len(data) > limit:                      # it grew while we looked
        raise refused(f"larger than the {describe_size(limit)} a {what} may be")
    return data
