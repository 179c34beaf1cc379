"""``gyrocompass view SESSION_DIR``: the live view of a session in a browser (read-only)."""

from __future__ import annotations

import ipaddress
import os

import click

from gyrocompass.core.errors import InputError

DEFAULT_PORT = 8765
#: how much a run's view lowers its priority
VIEW_NICE = 3
LOOPBACK = "127.0.0.1"


def is_loopback(host: str) -> bool:
    """Whether ``host`` is this machine only (127.0.0.0/8, ::1, localhost)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def bind_view(host: str, port: int):
    """The view's listening socket, or one line on why it cannot be had; a warning once it is
    bound on an address other machines can reach."""
    from gyrocompass.view.server import bind

    if not 0 <= port <= 65535:
        raise InputError(f"--port {port} must lie within 0..65535")
    try:
        sock = bind(host, port)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise InputError(f"--host {host} --port {port}: cannot listen there ({reason}); "
                         f"{'choose another --port' if 'in use' in reason else 'give an address of this machine'}") from None
    if not is_loopback(host):
        click.echo(f"gyrocompass: warning: --host {host}: the page is visible to other machines on that network "
                   "(read-only; an SSH tunnel to 127.0.0.1 keeps it private)", err=True)
    return sock


def view_url(host: str, sock) -> str:
    """Where to point the browser."""
    port = sock.getsockname()[1]
    shown = f"[{host}]" if ":" in host else host
    return f"http://{shown}:{port}/"


def check_session_dir(session_dir: str) -> None:
    """A directory that is a session, undamaged, or a campaign's results: else one line (for a
    damaged session, what ``resume`` would say)."""
    from gyrocompass.sessions import is_session_dir
    from gyrocompass.sessions.reader import open_session
    from gyrocompass.view.campaign import is_campaign_dir

    if not os.path.isdir(session_dir):
        raise InputError(f"{session_dir}: no such session directory")
    if is_campaign_dir(session_dir):
        return
    if not is_session_dir(session_dir):
        raise InputError(f"{session_dir}: not a session (no manifest.jsonl); give the --session directory of a run")
    open_session(session_dir, segments="none")  # damage: its one line, exit 2


#: How long a run's view goes on serving after the run has ended, s: the open pages get the end,
#: while the command itself returns at once.
VIEW_LINGER_S = 5.0


def start_view(directory: str, host: str, port: int, *, campaign: bool = False):
    """``gyrocompass view`` of a session (or a campaign's results) about to be written, in a
    process of its own on a socket bound here (so a port in use is one line before the run
    starts); the line says where."""
    import subprocess
    import sys

    sock = bind_view(host, port)
    try:
        proc = subprocess.Popen([sys.executable, "-m", "gyrocompass", "view", directory, "--fd", str(sock.fileno()),
                                 "--wait", "--linger", f"{VIEW_LINGER_S:g}", "--parent", str(os.getpid()),
                                 *(["--campaign"] if campaign else [])],
                                pass_fds=(sock.fileno(),), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)  # it outlives the command by its linger: never hold a pipe
        click.echo(f"gyrocompass: view of the {'campaign' if campaign else 'run'} at {view_url(host, sock)}", err=True)
    finally:
        sock.close()
    return proc


def stop_view(proc, *, graceful: bool) -> None:
    """After a run that ended and recorded it (``graceful``), leave the view to show the end to
    the open pages: it ends by itself :data:`VIEW_LINGER_S` later (or once this process is gone),
    and the command does not wait for it.  Otherwise stop it now."""
    import subprocess

    if graceful:
        return
    proc.terminate()
    try:
        proc.wait(timeout=5.0)
    except subprocess.TimeoutExpired:
        proc.kill()


@click.command()
@click.argument("session_dir", type=click.Path(file_okay=False))
@click.option("--port", type=int, default=DEFAULT_PORT, show_default=True, help="TCP port (0: any free one).")
@click.option("--host", default=LOOPBACK, show_default=True,
              help="Address to listen on; another than loopback lets other machines see the page (a warning says so).")
@click.option("--fd", "fd", type=int, default=None, hidden=True, help="Serve on this inherited listening socket.")
@click.option("--wait", "wait", is_flag=True, hidden=True, help="The session may not exist yet (run --view).")
@click.option("--linger", "linger_s", type=float, default=None, hidden=True,
              help="End this long after the session has ended, s (run --view).")
@click.option("--parent", "parent_pid", type=int, default=None, hidden=True,
              help="The run's process: its end (with --linger) ends the view too.")
@click.option("--campaign", "campaign", is_flag=True, hidden=True, help="The directory is a campaign's (montecarlo --view).")
def view(session_dir, port, host, fd, wait, linger_s, parent_pid, campaign):
    """Serve a live, read-only page of a session, running or finished, or of a Monte Carlo
    campaign's results directory (Ctrl-C stops serving)."""
    import socket

    from gyrocompass.view.campaign import CampaignFollower, is_campaign_dir
    from gyrocompass.view.follow import SessionFollower
    from gyrocompass.view.server import create_app, serve

    if parent_pid is not None:
        try:  # a run's view yields the CPU to the run it shows, a little (at 10 it starved on a loaded machine)
            os.nice(VIEW_NICE)
        except OSError:
            pass
    if not wait:
        check_session_dir(session_dir)
    if fd is not None:
        sock = socket.socket(fileno=fd)
    else:
        sock = bind_view(host, port)
        click.echo(f"gyrocompass: view of {session_dir} at {view_url(host, sock)} (Ctrl-C stops it)", err=True)
    follower = CampaignFollower(session_dir) if campaign or is_campaign_dir(session_dir) else SessionFollower(session_dir)
    app = create_app(follower, linger_s=linger_s, parent_pid=parent_pid)
    serve(app, sock)
    return 0
