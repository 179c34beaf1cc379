"""``gyrocompass stage RIG.toml ...``: drive a real stage by hand, and ``gyrocompass rig check``."""

from __future__ import annotations

import math

import click

#: the longest a hand-driven move or homing may take, s
MOVE_TIMEOUT_S = 600.0


def _open_stage(rig_file: str):
    from gyrocompass.cli.configs import read_rig_file
    from gyrocompass.core.errors import InputError
    from gyrocompass.devices.hardware.hardware_rig import STAGE_DRIVERS, check_driver_table, open_stage

    from gyrocompass.devices.rig_kinds import rig_kind

    kind, tables = read_rig_file(rig_file, label="rig file")
    if rig_kind(kind).simulated:
        raise InputError(f"{rig_file}: [rig] kind={kind!r}; the stage command drives real hardware (kind = \"hardware\")")
    if "stage" not in tables:
        raise InputError(f"{rig_file}: no [stage] table")
    try:
        table = check_driver_table(tables["stage"], STAGE_DRIVERS, f"{rig_file} [stage]")
    except ValueError as exc:
        raise InputError(str(exc)) from None
    return open_stage(table)


def _angle(text: str, what: str) -> float:
    from gyrocompass.core.errors import InputError

    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{what} {text!r} is not an angle in degrees") from None
    if not math.isfinite(value):
        raise InputError(f"{what} {text} must be a finite angle (deg)")
    return value


@click.command(context_settings={"ignore_unknown_options": True})
@click.argument("rig_file", type=click.Path(dir_okay=False))
@click.argument("action", type=click.Choice(["position", "move", "turn", "home", "zero"]))
@click.argument("angle", required=False)
def stage(rig_file, action, angle):
    """Drive the rig's stage by hand and print the angle read back (deg, clockwise from above).

    \b
    position      the angle the controller reports
    move DEG      to an absolute angle
    turn DEG      by DEG from where it is (positive clockwise)
    home          find the home switch and make it 0
    zero          make the present angle 0 (a table without a home switch)
    Ctrl-C during a move stops the stage at once.
    """
    from gyrocompass.core.errors import InputError

    if action in ("move", "turn") and angle is None:
        raise InputError(f"stage {action} needs an angle in degrees")
    if action not in ("move", "turn") and angle is not None:
        raise InputError(f"stage {action} takes no angle")
    target = _angle(angle, action) if angle is not None else None  # the words first, then the port
    st = _open_stage(rig_file)
    try:
        if action == "move":
            st.move_to(target)
            st.wait_until_stopped(MOVE_TIMEOUT_S)
        elif action == "turn":
            st.move_to(st.angle_deg() + target)
            st.wait_until_stopped(MOVE_TIMEOUT_S)
        elif action == "home":
            st.home(MOVE_TIMEOUT_S)
        elif action == "zero":
            zero = getattr(st, "zero", None)
            if zero is None:
                raise InputError("this stage's driver homes on its own sensor; use 'home'")
            zero()
        click.echo(f"{st.angle_deg():.2f}")
    except KeyboardInterrupt:
        kill = getattr(st, "kill", st.stop)
        kill()
        raise
    finally:
        st.close()
    return 0
