"""The files a command reads whole to learn what to do (a sensor or rig TOML, a plan, the JSON of
an Allan analysis): checked to be regular files of a sane size before they are read, so that a
device, a named pipe or a huge file given by mistake is one line at once, never an endless read
(``/dev/zero`` filled memory until the kernel killed the process) or a wait on a pipe for ever.
"""

from __future__ import annotations

import os
from pathlib import Path

from gyrocompass.core.errors import InputError

#: The largest such file read: the real ones are a few kilobytes; a thousand times more is still
#: read at once, and anything larger is not one of them.
MAX_SMALL_FILE_BYTES = 16 << 20


def check_small_file(path: str | os.PathLike[str], label: str) -> Path:
    """``path`` as a Path, if it is a regular file of at most :data:`MAX_SMALL_FILE_BYTES`;
    else :class:`InputError` whose message starts with ``label``.  (Whether it exists at all is
    the caller's to say first, in its own words.)"""
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{label}: is a directory, not a file")
    if not p.is_file():
        raise InputError(f"{label}: is not a regular file (a device, a pipe or a socket)")
    size = p.stat().st_size
    if size > MAX_SMALL_FILE_BYTES:
        raise InputError(f"{label}: {size / 2**20:.0f} MiB, far larger than any file of this kind "
                         f"(at most {MAX_SMALL_FILE_BYTES >> 20} MiB is read); is it the right file?")
    return p
