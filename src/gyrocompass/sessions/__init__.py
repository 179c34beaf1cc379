"""Sessions: crash-safe records of experiments (``store``) and the runner that opens, runs,
checkpoints, resumes and closes them (``runner``)."""

from __future__ import annotations

import os

#: A session's record of records, the file that makes a directory a session
MANIFEST = "manifest.jsonl"


def is_session_dir(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a directory holding a session's manifest (damaged or not: the session
    reader says which); light, for the commands that take a session among other inputs."""
    return os.path.isfile(os.path.join(path, MANIFEST))
