"""The project's error types.

Every error a user can cause (bad input, impossible parameters) is a :class:`GyrocompassError`
whose message is one line naming the parameter, its value and unit, and what is allowed. The
command line turns it into that line on stderr and exit code 2.
"""


class GyrocompassError(ValueError):
    """A user-facing error with a one-line message."""


class InputError(GyrocompassError):
    """A recording or parameter that cannot be used as given."""


class MeasurementError(GyrocompassError):
    """A measurement that cannot give a value (a dwell without a usable sample)."""
