"""Allan analysis of gyro rate data (section 2.1 and eq. (1) of Iozan et al. 2012).

- :mod:`.taus` -- averaging-time grids of whole sample counts.
- :mod:`.deviations` -- ADEV (eq. 1), overlapping ADEV, modified ADEV, Hadamard deviations,
  computed in one streaming pass with bounded memory.
- :mod:`.confidence` -- noise identification (lag-1 autocorrelation) and chi-square intervals
  with Greenhall's equivalent degrees of freedom.
- :mod:`.noise_terms` -- IEEE Std 952 noise terms: slope read-offs and a weighted fit.
- :mod:`.verdict` -- can this gyro find north at this latitude (section 3.1)?
"""

from __future__ import annotations

import importlib
from typing import Any

# names re-exported from the submodules, imported on first use: a command that needs one
# constant of this package does not pay for numba and scipy.stats at start-up
_WHERE = {
    "KINDS": "deviations", "AllanResult": "deviations", "ArraySource": "deviations", "RateSource": "deviations",
    "allan_deviation": "deviations", "analyse_source": "deviations", "prepare_compiled_loops": "deviations",
    "NoiseTerm": "noise_terms",
    "NoiseTerms": "noise_terms", "estimate_noise_terms": "noise_terms", "averaging_factors": "taus",
    "Verdict": "verdict", "gyrocompass_verdict": "verdict",
}

__all__ = list(_WHERE)


def __getattr__(name: str) -> Any:
    """The re-exported names, from their submodules."""
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_WHERE[name]}"), name)
