"""The ``gyrocompass`` command: parse, convert units at the edge, call, show, exit."""

import os

# One BLAS thread for the command unless the user's environment says otherwise (set before numpy
# loads its BLAS, which reads these once).  The package's matrices are small (3 x 3 normal
# equations; at most a few thousand dwells in a bound or a plan), where a second BLAS thread only
# spins: `gyrocompass plan` took 4.4-4.9 s and 7-8 CPU-s with two threads on two cores, 3.9-4.3 s
# and 3.9-4.3 CPU-s with one, and beside other work the spinning costs the other processes.
#: The environment variables that set the BLAS libraries' thread counts.
BLAS_THREADS_VARIABLES = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS")
for _name in BLAS_THREADS_VARIABLES:
    os.environ.setdefault(_name, "1")
del _name
