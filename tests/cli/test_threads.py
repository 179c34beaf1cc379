"""The command starts with one BLAS thread unless the user's environment asks for more: a second
OpenBLAS thread only spun (0.2 CPU-s at every start, twice the CPU of ``plan``)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from gyrocompass.cli import BLAS_THREADS_VARIABLES as VARS

PROBE = ("import gyrocompass.cli.main, numpy, scipy.linalg, threadpoolctl; "
         "print(max(p['num_threads'] for p in threadpoolctl.threadpool_info() if p['user_api'] == 'blas'))")


def _blas_threads(**env) -> int:
    clean = {k: v for k, v in os.environ.items() if k not in VARS}  # the suite sets them for itself
    res = subprocess.run([sys.executable, "-c", PROBE], env={**clean, **env}, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    return int(res.stdout.strip())


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: BLAS starts one thread anyway")
def test_the_command_runs_one_blas_thread_unless_told_otherwise():
    assert _blas_threads() == 1
    assert _blas_threads(OPENBLAS_NUM_THREADS="2") == 2  # the user's word stands
