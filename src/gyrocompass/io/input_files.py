"""Checks of the files a command is given, before it reads them: a device, a named pipe or a
socket is refused at once (``/dev/zero`` was read until the kernel killed the process, a pipe
waited on for ever), and so is a huge file where a command reads its input whole to learn what
to do (a sensor or rig TOML, a plan, the JSON of an Allan analysis, a campaign's definition).
"""

from __future__ import annotations

import os
from pathlib import Path

from gyrocompass.core.errors import InputError

#: The largest file read whole to learn what to do: the real ones are a few kilobytes; a thousand
#: times more is still read at once, and anything larger is not one of them.
MAX_SMALL_FILE_BYTES = 16 << 20


def check_regular_file(path: str | os.PathLike[str], label: str, *, hint: str = "") -> Path:
    """``path`` as a Path, if it is a regular file (following links); else :class:`InputError`
    whose message starts with ``label`` (and ends with ``hint``).  Whether it exists at all is the
    caller's to say first, in its own words."""
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{label}: is a directory, not a file{hint}")
    if not p.is_file():
        raise InputError(f"{label}: is not a regular file (a device, a pipe or a socket){hint}")
    return p


def check_small_file(path: str | os.PathLike[str], label: str) -> Path:
    """:func:`check_regular_file`, and at most :data:`MAX_SMALL_FILE_BYTES` long."""
    p = check_regular_file(path, label)
    size = p.stat().st_size
    if size > MAX_SMALL_FILE_BYTES:
        raise InputError(f"{label}: {size / 2**20:.0f} MiB, far larger than any file of this kind "
                         f"(at most {MAX_SMALL_FILE_BYTES >> 20} MiB is read); is it the right file?")
    return p
