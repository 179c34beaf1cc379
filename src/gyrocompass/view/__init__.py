"""The live view: one browser page for a session, running or finished (``gyrocompass view``,
``gyrocompass run ... --view``).

The view reads what the session writes (its append-only manifest and segments, through the one
session reader, :mod:`gyrocompass.sessions.reader`), in a process of its own, so a slow, closed
or crashed browser or view costs the run nothing.  It keeps fixed-size, decimated buffers
(:mod:`gyrocompass.core.records.decimation`), so its memory and the page's stay flat from the first minute to the sixteenth
hour, and pushes a snapshot to the page by server-sent events whenever the session grows
(:mod:`.server`).  The protocol's own figures come from the protocol
(:meth:`~gyrocompass.experiments.base.Experiment.figures`).  The page is read-only: nothing on
it can move or stop the rig.
"""
