"""``gyrocompass stage RIG.toml ...`` against the emulated VXM: the must-show figures of the real
rig (9000 steps for 90 deg, or -9000 with the direction flipped; 90.00 read back; a controller
silent mid-command is exit 2 and one line within 30 s), and Ctrl-C during a move kills it."""

from __future__ import annotations

import time

import pytest

from gyrocompass.cli.main import main
from gyrocompass.devices.emulators.vxm import VXMEmulator
from gyrocompass.devices.hardware.vxm import VXMStage


@pytest.fixture
def emu():
    with VXMEmulator(time_scale=50) as e:
        yield e


def _rig(tmp_path, emu, direction=None):
    rig = tmp_path / "rig.toml"
    extra = f'direction = "{direction}"\n' if direction else ""
    rig.write_text(f'[rig]\nkind = "hardware"\nlatitude_deg = 61.449\n[stage]\ndriver = "vxm"\nport = "{emu.port}"\n{extra}')
    return str(rig)


@pytest.mark.parametrize("direction,steps", [("cw", 9000), (None, -9000)])
def test_move_90_and_position(tmp_path, capsys, emu, direction, steps):
    rig = _rig(tmp_path, emu, direction)
    assert main(["stage", rig, "move", "90"]) == 0
    assert capsys.readouterr().out.strip() == "90.00" and emu.steps == steps
    assert main(["stage", rig, "position"]) == 0
    assert capsys.readouterr().out.strip() == "90.00"
    assert main(["stage", rig, "turn", "-10.5"]) == 0
    assert capsys.readouterr().out.strip() == "79.50"
    assert main(["stage", rig, "home"]) == 0
    assert capsys.readouterr().out.strip() == "0.00"


def test_silent_mid_command_is_exit_2_and_one_line_within_30_s(tmp_path, capsys, emu):
    rig = _rig(tmp_path, emu)
    emu.time_scale = 1.0
    emu.silent_after_run = True
    t0 = time.monotonic()
    code = main(["stage", rig, "move", "180"])
    took = time.monotonic() - t0
    err = capsys.readouterr().err
    assert code == 2 and took < 30 and err.count("\n") == 1 and err.startswith("gyrocompass: error: VXM on"), err


def test_bad_angles(tmp_path, capsys, emu):
    rig = _rig(tmp_path, emu)
    for args, text in ((["move", "north"], "not an angle"), (["move", "nan"], "finite"), (["position", "3"], "takes no angle")):
        assert main(["stage", rig, *args]) == 2
        assert text in capsys.readouterr().err


def test_ctrl_c_during_a_move_kills_it(emu):
    st = VXMStage.open(emu.port)
    emu.time_scale = 1.0
    st.move_to(300.0)
    calls = {"n": 0}
    real = st.is_moving

    def interrupted():
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real()

    st.is_moving = interrupted
    with pytest.raises(KeyboardInterrupt):
        st.wait_until_stopped(60)
    t_end = time.monotonic() + 1.0
    while emu.kills == 0 and time.monotonic() < t_end:
        time.sleep(0.01)
    assert emu.kills == 1 and not emu.running and emu._motion is None
    st.close()


def test_the_words_are_checked_before_the_port_and_the_file_is_named_as_typed(tmp_path, capsys):
    """'stage rig.toml move abc' complained about the port first; a missing rig file named a
    --rig option nobody typed."""
    rig = tmp_path / "rig.toml"
    rig.write_text('[rig]\nkind = "hardware"\nlatitude_deg = 61.449\n[stage]\ndriver = "vxm"\nport = "/dev/nonexistent"\n')
    assert main(["stage", str(rig), "move", "abc"]) == 2
    assert "move 'abc' is not an angle in degrees" in capsys.readouterr().err
    assert main(["stage", str(tmp_path / "missing.toml"), "position"]) == 2
    err = capsys.readouterr().err
    assert "rig file " in err and "--rig" not in err
