"""Entry point of the ``gyrocompass`` command.

Every error a user can cause ends as one line on stderr and exit code 2; an interrupted command
exits 130 (Ctrl-C) or 128 + the signal's number (SIGTERM, SIGHUP, SIGQUIT).  ``GYROCOMPASS_DEBUG=1`` shows the traceback of an unexpected failure.
"""

from __future__ import annotations

import gc
import os
import sys

import click

from gyrocompass import __version__
from gyrocompass.cli.context import CommandContext
from gyrocompass.core.errors import GyrocompassError


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="gyrocompass")
@click.option("-q", "--quiet", is_flag=True, help="No progress display (there is none when stderr is not a terminal).")
@click.pass_context
def cli(ctx: click.Context, quiet: bool) -> None:
    """Find true north with one MEMS gyroscope on a one-axis rotary stage."""
    ctx.ensure_object(CommandContext).quiet = quiet


def _register() -> None:
    from gyrocompass.cli import (allan_cmd, emulate_cmd, montecarlo_cmd, plan_cmd, predict_cmd, rig_cmd, run_cmd, sim_cmd,
                                 stage_cmd, view_cmd)

    cli.add_command(allan_cmd.allan)
    cli.add_command(sim_cmd.simulate)
    cli.add_command(sim_cmd.sensors)
    cli.add_command(predict_cmd.predict)
    cli.add_command(plan_cmd.plan)
    cli.add_command(montecarlo_cmd.montecarlo)
    cli.add_command(stage_cmd.stage)
    cli.add_command(rig_cmd.rig)
    cli.add_command(emulate_cmd.emulate)
    cli.add_command(view_cmd.view)
    for cmd in (run_cmd.run, run_cmd.resume, run_cmd.replay, run_cmd.report):
        cli.add_command(cmd)
    _refuse_empty_values(cli)


def _refuse_empty_values(group: click.Group) -> None:
    """An empty value (``--csv ''``, ``--sensor ''``, a path ``''``) is refused in every command:
    none has a meaning for it, and taken as given it was ignored (no CSV written, the default
    sensor run) or read as the working directory."""
    import functools

    for cmd in group.commands.values():
        if isinstance(cmd, click.Group):
            _refuse_empty_values(cmd)
            continue
        callback = cmd.callback
        if callback is None or getattr(callback, "_refuses_empty", False):
            continue

        @functools.wraps(callback)
        def checked(*args, _callback=callback, _cmd=cmd, **kwargs):
            for param in _cmd.params:
                value = kwargs.get(param.name or "")
                if value == "" or (isinstance(value, tuple) and "" in value):
                    raise click.BadParameter("is empty", ctx=click.get_current_context(), param=param)
            return _callback(*args, **kwargs)

        checked._refuses_empty = True  # type: ignore[attr-defined]
        cmd.callback = checked


_register()


_SHOWN: set[str] = set()


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    # said once a command, whether raised from one place or two (a "once" filter would not hold:
    # a library adding a filter on import clears Python's record of what was shown)
    text = str(message)
    if text in _SHOWN:
        return
    _SHOWN.add(text)
    click.echo(f"gyrocompass: warning: {text}", err=True)


def _interrupted(exc: BaseException | None) -> int:
    """The exit code of an interrupt, said in one line: 130 for Ctrl-C, 128 + N for signal N
    (SIGTERM, SIGHUP, SIGQUIT: the run stopped the stage and recorded it)."""
    signum = getattr(exc, "signum", None)
    if signum is not None:
        click.echo(f"gyrocompass: stopped by signal {signum}", err=True)
        return 128 + int(signum)
    click.echo("gyrocompass: interrupted", err=True)
    return 130


def console_main() -> int:
    """The ``gyrocompass`` program (its console script and ``python -m gyrocompass``): :func:`main`
    on the process' arguments, then the process ends.

    Before it ends, every object left is moved out of the cyclic garbage collector's reach
    (``gc.freeze``).  An interpreter that has loaded numba and scipy holds over 10^5 objects, and
    its shutdown walks them in several full collections: measured from :func:`main`'s return to
    the process' end, 0.18 s for a short ``run seek`` (0.04 s without them) and 0.4-0.6 s for
    ``allan`` at 1e8 samples (0.04-0.08 s).  Nothing is lost by skipping them: every file and session is
    closed by the time :func:`main` returns, buffered output is flushed as usual, and objects that
    are not in reference cycles are still freed (and finalized) one by one.  Only the process does
    this, never a caller of :func:`main` that goes on running.
    """
    code = main()
    gc.freeze()
    return code


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    import warnings

    context = CommandContext(["gyrocompass", *(sys.argv[1:] if argv is None else argv)])
    warnings.showwarning = _one_line_warning
    _SHOWN.clear()
    try:
        rv = cli.main(args=argv, prog_name="gyrocompass", standalone_mode=False, obj=context)
        return int(rv) if isinstance(rv, int) else 0
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except click.ClickException as exc:
        no_args = getattr(click.exceptions, "NoArgsIsHelpError", None)
        if no_args is not None and isinstance(exc, no_args):
            click.echo(exc.format_message(), err=True)  # a bare command: its help
            return 2
        # one line, like every other error (click would add the usage and a blank line)
        ctx = getattr(exc, "ctx", None)
        where = f" ({ctx.command_path} -h for help)" if ctx is not None else ""
        click.echo(f"gyrocompass: error: {exc.format_message()}{where}", err=True)
        return 2
    except click.exceptions.Abort as exc:  # click turns an interrupt into Abort
        return _interrupted(exc.__context__)
    except KeyboardInterrupt as exc:
        return _interrupted(exc)
    except GyrocompassError as exc:
        click.echo(f"gyrocompass: error: {exc}", err=True)
        return 2
    except BrokenPipeError:
        return 0
    except OSError as exc:  # a path the user gave that cannot be read or written
        what = exc.strerror or str(exc)
        click.echo(f"gyrocompass: error: {what}: {exc.filename}" if exc.filename else f"gyrocompass: error: {what}", err=True)
        return 2
    except Exception as exc:  # a bug: say so in one line unless debugging
        if os.environ.get("GYROCOMPASS_DEBUG"):
            raise
        click.echo(f"gyrocompass: internal error: {type(exc).__name__}: {exc} (GYROCOMPASS_DEBUG=1 shows details)", err=True)
        return 1


if __name__ == "__main__":
    sys.exit(main())
