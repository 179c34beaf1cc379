"""Empty values and session paths that cannot be sessions: one line, exit 2, nothing written.

An empty value was taken as given: ``allan rec.csv --csv ''`` exited 0 having written no CSV,
``run seek --sensor ''`` ran the default sensor, ``--session ''`` was the working directory.  A
session path that is a device was "already exists and is not empty", and one whose directory
could not be made lost its reason to the clean-up ("No such file or directory: /proc/foo").
"""

from __future__ import annotations

import pytest

from gyrocompass.cli.main import main

RUN = ["run", "seek", "--rate", "20", "--duration", "4min", "--dwell", "1min"]


def _one_error_line(capsys) -> str:
    err = [line for line in capsys.readouterr().err.strip().splitlines() if not line.startswith("gyrocompass: warning:")]
    assert len(err) == 1, err
    return err[0]


@pytest.mark.parametrize("argv, named", [
    (["allan", "{rec}", "--csv", ""], "'--csv'"),
    (["allan", "{rec}", "--kalibr", ""], "'--kalibr'"),
    (["allan", ""], "'PATHS...'"),
    (RUN + ["--session", "{tmp}/s", "--sensor", ""], "'--sensor'"),
    (RUN + ["--session", "{tmp}/s", "--rig", ""], "'--rig'"),
    (RUN + ["--session", ""], "'--session'"),
    (["simulate", "--sensor", "bmi160", "--latitude", "45", "--duration", "1min", "--out", ""], "'--out'"),
    (["predict", "--latitude", "45", "--sensor", ""], "'--sensor'"),
    (["resume", ""], "'SESSION_DIR'"),
    (["replay", ""], "'SESSION_DIR'"),
    (["sensors", "show", ""], "'NAME'"),
])
def test_an_empty_value_is_refused(argv, named, tmp_path, capsys):
    rec = tmp_path / "rec.csv"
    rec.write_text("time_s,rate_deg_s\n" + "".join(f"{i / 100:.2f},{(-1) ** i * 0.01}\n" for i in range(2000)))
    before = sorted(p.name for p in tmp_path.iterdir())
    argv = [a.format(rec=rec, tmp=tmp_path) for a in argv]
    assert main(argv) == 2
    line = _one_error_line(capsys)
    assert "is empty" in line and named in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written


def test_a_session_path_that_cannot_be_a_session_says_why(tmp_path, capsys):
    afile = tmp_path / "a-file"
    afile.write_text("x")
    # a device: not "already exists and is not empty"
    assert main(RUN + ["--session", "/dev/null"]) == 2
    line = _one_error_line(capsys)
    assert "/dev/null exists and is not a directory" in line, line
    # a directory that cannot be made (its parent is a file): the reason is the OS's, said once
    assert main(RUN + ["--session", str(afile / "s")]) == 2
    line = _one_error_line(capsys)
    assert f"session {afile / 's'} cannot be created (Not a directory)" in line, line
    assert afile.read_text() == "x" and sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]
