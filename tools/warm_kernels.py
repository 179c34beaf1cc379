"""Compile the package's numba kernels into numba's cache, once, before the test suite starts.

``make test`` runs this first.  On a fresh clone nothing is cached yet, and each of the suite's
six workers, and every command a test starts before the cache is written, would compile the
same kernels at the same time (about 10 CPU-s each).  Here a few small runs of the commands that
call them compile each once; when the cache is already there this takes about a second.
"""

from __future__ import annotations

import contextlib
import io
import sys
import tempfile
from pathlib import Path

import numpy as np

from gyrocompass.cli.main import main


def _quietly(argv: list[str]) -> None:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    if code != 0:
        sys.exit(f"warm_kernels: gyrocompass {' '.join(argv)} exited {code}: {err.getvalue().strip()}")


def warm() -> None:
    with tempfile.TemporaryDirectory(prefix="gyrocompass-warm-") as tmp:
        d = Path(tmp)
        np.save(d / "rate.npy", np.random.default_rng(0).normal(0.0, 0.01, 400_000))
        _quietly(["--quiet", "allan", str(d / "rate.npy"), "--rate", "100", "--units", "deg/s", "--deviation", "adev,oadev,mdev,hdev,ohdev,tdev,totdev", "--json"])
        _quietly(["--quiet", "run", "seek", "--rate", "50", "--duration", "1h", "--dwell", "2min",
                  "--session", str(d / "seek"), "--json"])
        _quietly(["--quiet", "montecarlo", "--runs", "8", "--duration", "1h", "--workers", "1",
                  "--out", str(d / "mc"), "--json"])
    from gyrocompass.campaigns.runs import warm_kernels
    from gyrocompass.core.allan import ArraySource, analyse_source
    from gyrocompass.core.estimation import _gls_kernel

    # the long lags' chains (a record of 1e8 samples reaches them; a window of 64 reaches them here)
    analyse_source(ArraySource(np.random.default_rng(1).normal(size=4000)), fs_hz=1.0, window_span=64,
                   kinds=["adev", "oadev", "mdev", "hdev", "ohdev"])

    warm_kernels()
    # the bias-step search's (only a run with a step in it reaches it), with the types it is given
    z, d, u = np.zeros((2, 1, 2)), np.ones((2, 1)), np.zeros((2, 1))
    _gls_kernel.whiten_columns(z, z, z, z, d, 0, 0, 2, u, np.empty_like(u))


if __name__ == "__main__":
    warm()
