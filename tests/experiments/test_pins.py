"""What a seed gives did not change when the house was reshaped (issue 10).

``tests/pins/before_reshape.json`` holds the results of a few runs recorded with the code before
the reshaping (commit e487c28), through the same command line.  The reshaped code sums a dwell in
one pass and runs one shared Kalman update, so the values agree to rounding, not to the bit; two
results that changed by design are listed there with the reason.
"""

import json
from pathlib import Path

import pytest

from gyrocompass.cli.main import main

PINS = json.loads((Path(__file__).resolve().parents[1] / "pins" / "before_reshape.json").read_text())


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    return tmp_path_factory.mktemp("pins")


@pytest.mark.parametrize("name", list(PINS["runs"]))
def test_a_seed_gives_what_it_gave_before_the_reshaping(name, sessions, capsys):
    run = PINS["runs"][name]
    argv = [a.format(a=str(sessions / "a"), e=str(sessions / "e")) for a in run["argv"]]
    if argv[0] == "run":
        argv += ["--session", str(sessions / name)]
    elif not (sessions / "a").exists():
        assert main(PINS["runs"]["a"]["argv"] + ["--session", str(sessions / "a"), "--json"]) == 0
        capsys.readouterr()
    assert main(argv + ["--json"]) == 0
    got = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for key, want in run["expect"].items():
        assert got[key] == pytest.approx(want, rel=1e-9, abs=1e-12), key
