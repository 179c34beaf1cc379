"""Every file a command reads whole to learn what to do (a sensor or rig TOML, a plan, the JSON of
an Allan analysis) is refused in one line when it is no regular file or far too large: ``/dev/zero``
as a sensor file filled memory until the process was killed, a named pipe was waited on for ever,
and a huge file was read whole before it was parsed."""

import pytest

from gyrocompass.cli.main import main
from gyrocompass.io.input_files import MAX_SMALL_FILE_BYTES
from tamper import fed_pipe

COMMANDS = {
    "predict --allan": lambda p, s: ["predict", "--latitude", "45", "--allan", p],
    "sensors show": lambda p, s: ["sensors", "show", p],
    "run --sensor": lambda p, s: ["run", "seek", "--sensor", p, "--duration", "20min", "--session", s],
    "run --rig": lambda p, s: ["run", "seek", "--rig", p, "--duration", "20min", "--session", s],
    "rig check": lambda p, s: ["rig", "check", p],
    "run --plan": lambda p, s: ["run", "seek", "--plan", p, "--session", s],
}


@pytest.mark.parametrize("command", list(COMMANDS))
@pytest.mark.parametrize("kind", ["pipe", "huge"])
def test_a_pipe_or_a_huge_file_is_one_line_at_once(tmp_path, capsys, command, kind):
    path = tmp_path / ("in.json" if "allan" in command else "in.toml")
    session = tmp_path / "session"
    if kind == "pipe":
        with fed_pipe(path, b"name = 1\n"):
            code = main(COMMANDS[command](str(path), str(session)))
    else:
        with open(path, "wb") as fh:
            fh.truncate(MAX_SMALL_FILE_BYTES + 1)  # sparse: no disk used
        code = main(COMMANDS[command](str(path), str(session)))
    err = capsys.readouterr().err.strip()
    want = "is not a regular file" if kind == "pipe" else "far larger than any file of this kind"
    assert code == 2 and want in err and len(err.splitlines()) == 1, err
    assert not session.exists()
