"""The durations every command takes (``--duration``, ``--dwell``, ``--settle``, ...): seconds from
the units a person writes, and one line for anything else."""

from __future__ import annotations

import pytest

from gyrocompass.cli.main import main
from gyrocompass.cli.params import parse_duration_s
from gyrocompass.core.errors import GyrocompassError


@pytest.mark.parametrize("text, seconds", [("90s", 90.0), ("5min", 300.0), ("8h", 28_800.0), ("1.5h", 5_400.0),
                                           ("1e3s", 1_000.0), ("1 h", 3_600.0), ("1.5d", 129_600.0)])
def test_a_duration_in_seconds(text, seconds):
    assert parse_duration_s(text) == seconds


@pytest.mark.parametrize("text, says", [
    ("1h30min", "is not a duration"), ("inf", "is not a duration"), ("nan", "is not a duration"),
    ("1H", "is not a duration"), ("0x10s", "is not a duration"), ("1_000s", "is not a duration"),
    ("-1h", "must be > 0"), ("0s", "must be > 0"),
    ("400d", "is longer than a year"),
    ("1e400s", "is longer than a year"),  # too large for a float: was "must be > 0"
])
def test_what_is_not_a_duration_is_one_line(text, says, capsys):
    with pytest.raises(GyrocompassError, match=says):
        parse_duration_s(text)
    assert main(["predict", "--latitude", "45", "--duration", text]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err
