"""The view's web server: one read-only page per session, updated by server-sent events.

Routes: ``/`` the page; ``/static/...`` its script, style and the plotting library (uPlot,
shipped in the wheel: no internet needed); ``/events`` the event stream; ``/snapshot`` the
latest snapshot as JSON; ``/report`` the session's report (``gyrocompass report``), made on
demand once the session has ended.  Nothing here can move or stop the rig.

Events: each carries a whole snapshot (bounded: :mod:`.follow`) with ``id:`` its version.  A
client that reconnects with ``Last-Event-ID`` gets the snapshot at once if it has missed one
(and nothing if not), so a reload catches up with no gap; a comment line every
``heartbeat_s`` keeps proxies open and shows a dead client, whose stream then ends.  One poller
refreshes the follower for every client (off the event loop, in a worker thread).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import os
import socket
import tempfile
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any, Protocol

from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import FileResponse, HTMLResponse, JSONResponse, Response, StreamingResponse
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from gyrocompass.view.follow import SessionFollower

STATIC = Path(__file__).with_name("static")


class Follower(Protocol):
    """What the server needs of what it follows (a session, a campaign)."""

    dir: Path
    snapshot: dict[str, Any]
    finished: bool
    version: int

    def refresh(self) -> bool:
        """Read what was added; True when the snapshot changed."""
        ...


class ViewState:
    """The follower, the poller's wake-up for the streams, and what the poller is told."""

    def __init__(self, follower: Follower, *, poll_s: float, heartbeat_s: float, linger_s: float | None,
                 parent_pid: int | None = None) -> None:
        self.follower, self.poll_s, self.heartbeat_s, self.linger_s = follower, poll_s, heartbeat_s, linger_s
        self.parent_pid = parent_pid
        #: the shortest time between two snapshots sent to one page, s
        self.min_push_s = 1.0
        self.changed = asyncio.Event()
        self.report_dir = tempfile.TemporaryDirectory(prefix="gyrocompass-view-")
        self.finished_at: float | None = None
        self.should_exit = False

    async def poll(self) -> None:
        """Refresh the follower every ``poll_s``; wake the streams on a change; with ``linger_s``,
        ask the server to end that long after the session has ended."""
        loop = asyncio.get_running_loop()
        while True:
            try:
                changed = await asyncio.to_thread(self.follower.refresh)
            except Exception as exc:  # a view that cannot read says so on the page, it does not die
                f = self.follower
                f.version += 1
                f.snapshot = {**f.snapshot, "version": f.version, "message": f"the view cannot read the session: {exc}"}
                changed = True
            if changed:
                self.changed.set()
                self.changed = asyncio.Event()
            # a run's view: the session has ended, or the run that started it is gone (a run that
            # failed before its session began leaves nothing to wait for)
            orphaned = self.parent_pid is not None and os.getppid() != self.parent_pid
            if self.linger_s is not None and (self.follower.finished or orphaned):
                if self.finished_at is None:
                    self.finished_at = loop.time()
                elif loop.time() - self.finished_at >= self.linger_s:
                    self.should_exit = True
            await asyncio.sleep(self.poll_s)


def _event(snapshot: dict[str, Any]) -> str:
    return f"id: {snapshot['version']}\nevent: snapshot\ndata: {json.dumps(snapshot, allow_nan=False)}\n\n"


def create_app(follower: Follower, *, poll_s: float = 0.5, heartbeat_s: float = 10.0,
               linger_s: float | None = None, parent_pid: int | None = None) -> Starlette:
    """The view's application over a follower (see the module notes); with ``linger_s`` it ends
    that long after the session has ended, or after its ``parent_pid`` is gone."""
    state = ViewState(follower, poll_s=poll_s, heartbeat_s=heartbeat_s, linger_s=linger_s, parent_pid=parent_pid)

    async def page(request: Request) -> Response:
        return FileResponse(STATIC / "index.html", media_type="text/html")

    async def snapshot(request: Request) -> Response:
        return JSONResponse(state.follower.snapshot)

    async def events(request: Request) -> Response:
        last = request.headers.get("last-event-id")

        async def stream() -> AsyncIterator[str]:
            sent = int(last) if last is not None and last.isdigit() else -1
            loop = asyncio.get_running_loop()
            pushed = -math.inf
            yield "retry: 2000\n\n"
            while True:
                waiting = state.changed  # taken before the snapshot: a change in between wakes it
                snap = state.follower.snapshot
                if snap.get("version", 0) != sent:
                    # at most one snapshot a min_push_s: a run faster than real time does not make
                    # the page redraw for every step (the latest is sent, none is lost)
                    wait = pushed + state.min_push_s - loop.time()
                    if wait > 0 and not state.follower.finished:
                        await asyncio.sleep(wait)
                        continue
                    snap = state.follower.snapshot
                    sent = snap.get("version", 0)
                    pushed = loop.time()
                    yield _event(snap)
                    continue
                try:
                    await asyncio.wait_for(waiting.wait(), timeout=state.heartbeat_s)
                except asyncio.TimeoutError:
                    yield ": heartbeat\n\n"  # a dead client fails this write and ends the stream

        return StreamingResponse(stream(), media_type="text/event-stream",
                                 headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})

    async def report(request: Request) -> Response:
        if not isinstance(state.follower, SessionFollower):
            return HTMLResponse("<p>A campaign has no report: its summary is montecarlo's --json.</p>", status_code=404)
        if not state.follower.finished:
            return HTMLResponse("<p>The report is made once the session has ended.</p>", status_code=409)
        out = Path(state.report_dir.name) / "report.html"
        if not out.exists():
            from gyrocompass.analysis.report import write_report

            try:
                await asyncio.to_thread(write_report, state.follower.dir, out)
            except Exception as exc:
                return HTMLResponse(f"<p>No report: {exc}</p>", status_code=500)
        return FileResponse(out, media_type="text/html")

    @contextlib.asynccontextmanager
    async def lifespan(app: Starlette) -> AsyncIterator[None]:
        await asyncio.to_thread(state.follower.refresh)  # the first page shows the session, not "waiting"
        task = asyncio.create_task(state.poll())
        try:
            yield
        finally:
            task.cancel()
            state.report_dir.cleanup()

    async def no_icon(request: Request) -> Response:
        return Response(status_code=204)

    app = Starlette(routes=[Route("/", page), Route("/snapshot", snapshot), Route("/events", events),
                            Route("/report", report), Route("/favicon.ico", no_icon),
                            Mount("/static", StaticFiles(directory=STATIC), name="static")],
                    lifespan=lifespan)
    app.state.view = state
    return app


def bind(host: str, port: int) -> socket.socket:
    """A listening socket on ``host:port`` (OSError when it cannot be bound)."""
    infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    family, _, _, _, address = infos[0]
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(address)
        sock.listen(64)
    except OSError:
        sock.close()
        raise
    sock.set_inheritable(True)
    return sock


def serve(app: Starlette, sock: socket.socket) -> None:
    """Serve ``app`` on a bound socket until Ctrl-C, or until the app's linger after the
    session's end is over."""
    import uvicorn

    config = uvicorn.Config(app, log_level="warning", access_log=False, lifespan="on", timeout_graceful_shutdown=1)
    server = uvicorn.Server(config)
    state: ViewState = app.state.view

    async def main() -> None:
        async def watch() -> None:
            while not state.should_exit:
                await asyncio.sleep(0.2)
            server.should_exit = True

        watcher = asyncio.create_task(watch())
        try:
            await server.serve(sockets=[sock])
        finally:
            watcher.cancel()

    asyncio.run(main())
