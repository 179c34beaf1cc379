"""``rig check``: what a rig's devices say about themselves, measured in a minute.

The gyro: a few seconds of samples (how many, at what rate and jitter, the mean and the noise,
flagged samples by cause, the temperature).  The stage: a turn of +10 deg and back, each read
back.  The levelling: the stage at ``angles`` stage angles round a turn, the accelerometer
averaged at each, the rotation axis' tilt fitted (:func:`~gyrocompass.core.physics.tilt.fit_axis_tilt`)
with the heading error it would cause through the vertical Earth rate.  Each part reports its
figures or its one-line problem; a problem in one part does not stop the others.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gyrocompass.core.records.samples import FLAG_NAMES
from gyrocompass.core.physics.tilt import fit_axis_tilt, heading_error_bound_deg
from gyrocompass.devices.interfaces import Accelerometer, Clock, DeviceError, Gyro, Stage

#: tilts below this cost less than a tenth of the paper's 2-sigma at 61 deg: 4.03 / 10 / tan(61.4 deg)
LEVEL_OK_DEG = 0.2


def check_gyro(gyro: Gyro, clock: Clock, seconds: float) -> dict[str, Any]:
    """A few seconds of samples, summarised."""
    gyro.read()
    clock.sleep(seconds)
    b = gyro.read()
    if b.n == 0:
        raise DeviceError(f"the gyro gave no sample in {seconds:g} s")
    good = b.sample_flags() == 0
    flags = b.sample_flags()
    out: dict[str, Any] = {"samples": b.n, "flagged": {name: int(np.count_nonzero(flags & bit))
                                                       for bit, name in FLAG_NAMES.items() if np.any(flags & bit)}}
    if b.n > 1:
        dt = np.diff(b.time_s)
        out.update(rate_hz=float((b.n - 1) / (b.time_s[-1] - b.time_s[0])), interval_jitter_ms=float(dt.std() * 1e3),
                   max_interval_ms=float(dt.max() * 1e3), nominal_rate_hz=gyro.sample_rate_hz)
    if np.any(good):
        out.update(mean_rate_deg_s=float(b.rate_deg_s[good].mean()), noise_rms_deg_s=float(b.rate_deg_s[good].std()))
    if b.temperature_c.size:
        out["temperature_c"] = float(b.temperature_c.mean())
    report = getattr(gyro, "acquisition", None)
    if report is not None:
        out["acquisition"] = report()
    return out


def check_stage(stage: Stage, *, turn_deg: float = 10.0, timeout_s: float = 120.0) -> dict[str, Any]:
    """A turn of ``turn_deg`` and back, each read back."""
    start = stage.angle_deg()
    stage.move_to(start + turn_deg)
    stage.wait_until_stopped(timeout_s)
    there = stage.angle_deg()
    stage.move_to(start)
    stage.wait_until_stopped(timeout_s)
    back = stage.angle_deg()
    return {"start_deg": start, "turned_to_deg": there, "back_deg": back,
            "ok": abs(there - start - turn_deg) < 0.011 and abs(back - start) < 0.011}


def check_level(stage: Stage, accel: Accelerometer, latitude_deg: float, *, angles: int = 4, average_s: float = 2.0,
                settle_s: float = 1.0, clock: Clock | None = None, timeout_s: float = 120.0) -> dict[str, Any]:
    """The rotation axis' tilt from the accelerometer at ``angles`` stage angles round a turn."""
    if angles < 4:
        raise ValueError(f"angles={angles}: the tilt check needs at least four stage angles")
    start = stage.angle_deg()
    got, xs, ys = [], [], []
    try:
        for k in range(angles):
            target = start + 360.0 * k / angles
            stage.move_to(target)
            stage.wait_until_stopped(timeout_s)
            if clock is not None and settle_s > 0:
                clock.sleep(settle_s)
            x, y, _z = accel.mean_g(average_s)
            got.append(stage.angle_deg())
            xs.append(x)
            ys.append(y)
    finally:
        stage.move_to(start)
        stage.wait_until_stopped(timeout_s)
    fit = fit_axis_tilt(got, xs, ys)
    bound = heading_error_bound_deg(fit.tilt_deg, latitude_deg)
    return {"tilt_deg": fit.tilt_deg, "tilt_sd_deg": None if math.isnan(fit.tilt_sd_deg) else fit.tilt_sd_deg,
            "toward_stage_deg": fit.toward_stage_deg, "offsets_g": list(fit.offsets_g), "angles_deg": got,
            "heading_error_bound_deg": bound, "ok": fit.tilt_deg <= LEVEL_OK_DEG}
