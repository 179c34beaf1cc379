"""A stop signal that comes while the driver waits for a chunk acts only once the wait is over.

``concurrent.futures.wait`` takes every pending future's lock in a Python loop; a
``KeyboardInterrupt`` raised in the middle of it leaves some of them held, and the pool's own
thread then blocks forever handing a finished chunk its result: a campaign stopped with SIGTERM
beside a CPU hog never ended (seen in ``make test``).  The signal here is raised from inside
the wait itself, the worst moment there is.
"""

from __future__ import annotations

import signal
from concurrent import futures
from concurrent.futures import ThreadPoolExecutor

import pytest

from gyrocompass.campaigns import runs
from gyrocompass.sessions.signals import Interrupted, stop_signals_as_interrupts


def test_a_stop_signal_in_the_wait_for_a_chunk_stops_the_campaign_after_it(monkeypatch):
    real = futures.wait
    returned = []

    def wait(fs, timeout=None, return_when=futures.ALL_COMPLETED):
        if not returned:
            signal.raise_signal(signal.SIGTERM)  # as if it came while the wait held the futures' locks
        got = real(fs, timeout=timeout, return_when=return_when)
        returned.append(len(got.done))
        return got

    monkeypatch.setattr(runs.futures, "wait", wait)
    seen = []
    with ThreadPoolExecutor(max_workers=2) as ex:
        with pytest.raises(Interrupted) as stopped, stop_signals_as_interrupts():
            runs.campaign(None, ex, chunks=([k] for k in range(1000)), task=lambda chunk: chunk,
                          on_chunk=lambda k, result: seen.append(k))
    assert stopped.value.signum == signal.SIGTERM
    assert len(returned) == 1  # the wait the signal came in ran to its end, and no other began
    assert len(seen) < 1000  # and the campaign stopped there
