"""The names of the deviations and the default confidence (light: the command line reads them
at start-up)."""

#: The deviations :mod:`.deviations` computes.
KINDS = ("adev", "oadev", "mdev", "hdev", "ohdev")

#: Phase-difference order behind each kind (2: Allan family, 3: Hadamard family).
KIND_ORDER = {"adev": 2, "oadev": 2, "mdev": 2, "hdev": 3, "ohdev": 3}

#: Default confidence of the reported intervals: 1 sigma, as Stable32 and NIST SP 1065 report.
DEFAULT_CONFIDENCE = 0.683
