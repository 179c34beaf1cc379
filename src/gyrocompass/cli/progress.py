"""Progress display on stderr (tqdm): only on a terminal, never with ``--quiet``, and only for
work that lasts more than two seconds (a log file or a pipe gets no carriage-return updates)."""

from __future__ import annotations

import sys
from contextlib import contextmanager

from gyrocompass.cli.context import CommandContext as CommandContext, command_context


def show_progress(quiet: bool | None = None) -> bool:
    """Whether progress is displayed: stderr is a terminal and ``--quiet`` was not given
    (``quiet``: as given, else the command's context)."""
    return not (command_context().quiet if quiet is None else quiet) and sys.stderr.isatty()


@contextmanager
def progress_bar(total: int, desc: str, *, unit: str = "sample", enabled: bool = True, per_unit: float = 1.0):
    """Yield a callable taking increments (``per_unit`` increments make one ``unit``); the bar
    appears after 2 s of work, on a terminal, without ``--quiet``."""
    if not (enabled and show_progress()):
        yield lambda k: None
        return
    from tqdm import tqdm  # only when a bar is shown: its import costs start-up

    bar = tqdm(total=total, desc=desc, unit=unit, unit_scale=True, delay=2.0, leave=False, dynamic_ncols=True)
    try:
        if per_unit == 1.0:
            yield bar.update
        else:
            yield lambda k: bar.update(k / per_unit)
    finally:
        bar.close()
