"""A simulated run paced against the wall clock (``run --time-scale``): the same session, only
slower.  Wall-time bounds here are lower bounds (a loaded machine only lengthens a wait) and,
where an upper one is needed, what a user would accept for it."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gyrocompass.devices.sim.world import SimClock


def test_a_paced_clock_waits_for_the_wall_clock_and_an_unpaced_one_does_not(monkeypatch):
    from gyrocompass.devices.sim import world

    waits = []
    real_sleep = world.time.sleep
    monkeypatch.setattr(world.time, "sleep", lambda s: (waits.append(s), real_sleep(s)))
    free, paced = SimClock(), SimClock()
    for _ in range(20):
        free.sleep(0.1)
    assert waits == []  # unpaced: the clock only moves
    paced.pace(20.0)  # 2 simulated seconds take at least 0.1 s
    t0 = time.monotonic()
    for _ in range(20):
        paced.sleep(0.1)
    waited_s = time.monotonic() - t0
    assert paced.now_s() == free.now_s() == pytest.approx(2.0)
    assert waited_s >= 0.1 and waits
    # falling behind (a slow step) is not made up by waiting less than nothing, and it is not
    # carried as a debt either: the clock stays where the simulation put it
    paced.sleep(0.0)
    assert paced.now_s() == pytest.approx(2.0)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_a_time_scale_must_be_a_finite_positive_number(bad):
    with pytest.raises(ValueError, match="finite number > 0"):
        SimClock().pace(bad)


def _run(session: Path, *extra: str) -> tuple[subprocess.CompletedProcess, float]:
    argv = [sys.executable, "-m", "gyrocompass", "--quiet", "run", "seek", "--rate", "50", "--duration", "40min",
            "--dwell", "1min", "--seed", "3", "--session", str(session), "--json", *extra]
    t0 = time.monotonic()
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    return proc, time.monotonic() - t0


def _steps(session: Path) -> list[str]:
    records = [json.loads(line) for line in (session / "manifest.jsonl").read_text().splitlines()]
    return [r["segment"]["sha256"] for r in records if r["type"] == "step"]


def test_a_paced_run_records_the_session_of_an_unpaced_one_and_takes_its_time(tmp_path):
    # 40 simulated minutes at 600x real time: at least 4 s from the first step on
    paced, paced_s = _run(tmp_path / "paced", "--time-scale", "600")
    free, free_s = _run(tmp_path / "free")
    assert paced.returncode == 0 and free.returncode == 0, paced.stderr + free.stderr
    assert paced_s >= 40 * 60 / 600
    assert _steps(tmp_path / "paced") == _steps(tmp_path / "free") and len(_steps(tmp_path / "free")) > 10
    result = lambda p: {k: v for k, v in json.loads(p.stdout.splitlines()[-1]).items() if k != "session"}  # noqa: E731
    assert result(paced) == result(free)


@pytest.mark.parametrize("value", ["0", "-2", "nan", "inf"])
def test_a_time_scale_that_is_no_speed_is_one_line(tmp_path, value):
    proc, _ = _run(tmp_path / "s", "--time-scale", value)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "--time-scale" in proc.stderr and not (tmp_path / "s").exists()


def test_a_real_rig_takes_no_time_scale(tmp_path):
    rig = tmp_path / "lab.toml"
    rig.write_text('[rig]\nkind = "hardware"\nlatitude_deg = 61.449\n[stage]\ndriver = "vxm"\nport = "/dev/nonexistent"\n'
                   '[gyro]\ndriver = "scc1300"\nport = "/dev/nonexistent"\n')
    proc = subprocess.run([sys.executable, "-m", "gyrocompass", "run", "seek", "--rig", str(rig), "--time-scale", "10",
                           "--session", str(tmp_path / "s")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "--time-scale applies to a simulated rig only" in proc.stderr and not (tmp_path / "s").exists()
