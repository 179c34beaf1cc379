"""What the whole command line says beyond a command's own options: the argv a session records
and ``--quiet``, carried in click's context object (no module globals)."""

from __future__ import annotations

import sys
from dataclasses import dataclass, field


@dataclass
class CommandContext:
    """What the whole command line says beyond a command's own options (click's ``ctx.obj``).

    Attributes
    ----------
    argv : list of str
        The command line as the user gave it (a session records it).
    quiet : bool
        ``gyrocompass --quiet``: no progress display.
    """

    argv: list[str] = field(default_factory=list)
    quiet: bool = False


def command_context() -> CommandContext:
    """The running command's context (a default one outside a command)."""
    import click

    ctx = click.get_current_context(silent=True)
    found = ctx.find_object(CommandContext) if ctx is not None else None
    return found if found is not None else CommandContext(["gyrocompass", *sys.argv[1:]])
