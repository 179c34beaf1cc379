"""The names of the deviations and the default confidence (light: the command line reads them
at start-up)."""

#: The deviations :mod:`.deviations` computes.  ``tdev`` (time deviation, ``tau MDEV / sqrt 3``)
#: is in the rate's unit times seconds, i.e. an angle; ``totdev`` (total deviation) needs the
#: record in memory.
KINDS = ("adev", "oadev", "mdev", "hdev", "ohdev", "tdev", "totdev")

#: Phase-difference order behind each kind (2: Allan family, 3: Hadamard family).
KIND_ORDER = {"adev": 2, "oadev": 2, "mdev": 2, "hdev": 3, "ohdev": 3, "tdev": 2, "totdev": 2}

#: Kinds whose unit is the rate's times seconds (an angle), not the rate's.
ANGLE_KINDS = ("tdev",)

#: Default confidence of the reported intervals: 1 sigma, as Stable32 and NIST SP 1065 report.
DEFAULT_CONFIDENCE = 0.683
