"""The gyro noise of ``gyrocompass allan`` as the IMU YAML of Kalibr and imu_utils.

Kalibr's ``imu.yaml`` (and the output of imu_utils and allan_variance_ros) gives continuous-time
noise densities: ``gyroscope_noise_density`` in rad/s/sqrt(Hz), the angle random walk, and
``gyroscope_random_walk`` in rad/s^2/sqrt(Hz), the rate (bias) random walk.  From the Allan
terms in named units:

- noise density = ARW [deg/sqrt(h)] x (pi/180) / 60;
- random walk  = RRW [deg/h/sqrt(h)] x (pi/180) / (3600 x 60).

Each term is the IEEE Std 952 slope read-off where the curve shows its slope (-1/2 for the ARW,
+1/2 for the RRW), else the weighted fit's value, or, where the fit's interval reaches zero (the
record shows no such term), the upper bound it supports; the comment beside each value says which.
Several gyro axes give their mean (imu_utils' "avg-axis"), each axis listed in the comments.
Accelerometer channels (``allan --column all``, or named ones) give the accelerometer lines the
same way, in m/s^2/sqrt(Hz) and m/s^3/sqrt(Hz): ``accelerometer_noise_density`` = VRW
[m/s/sqrt(h)] / 60, ``accelerometer_random_walk`` = the acceleration random walk
[m/s^2/sqrt(h)] / 60 (the same analysis in m/s^2, so both are N and K in m/s^2 sqrt(s) and
m/s^2 / sqrt(s)).
"""

from __future__ import annotations

from collections.abc import Sequence

from gyrocompass.core.conventions import arw_deg_rth_to_rad_s_rthz, rrw_deg_h_rth_to_rad_s2_rthz


def _term(noise, name: str) -> tuple[float, str]:
    r = noise.readoff.get(name)
    if r is not None and r.value is not None:
        return float(r.value), f"slope read-off at tau {r.tau_s:g} s"
    f = noise.fit[name]
    if f.low <= 0.0:
        # the fit's interval reaches zero: the record shows no such term, and its value (pinned near
        # zero, e.g. 8e-15) would tell a filter the term is absent; the bound the data allow says more
        return float(f.high), ("not detected: the upper bound the weighted fit supports (no matching slope in "
                               "the curve); a longer record narrows it")
    return float(f.value), "weighted fit (no matching slope in the curve)"


def _rows(results, quantity):
    rows = []
    for res in results:
        if res.recording.quantity != quantity:
            continue
        if res.noise is None:
            raise ValueError(f"{res.recording.path} [{res.recording.column}]: no noise terms to convert")
        white, white_from = _term(res.noise, "arw_deg_rth")
        walk, walk_from = _term(res.noise, "rrw_deg_h_rth")
        # the terms in the channel's own unit: deg/s for a gyro (then to rad), m/s^2 for an accelerometer
        rows.append((res, arw_deg_rth_to_rad_s_rthz(white) if quantity == "rate" else white / 60.0, white_from,
                     rrw_deg_h_rth_to_rad_s2_rthz(walk) if quantity == "rate" else walk / 216000.0, walk_from))
    return rows


def kalibr_yaml(results: Sequence, *, rostopic: str = "/imu0") -> str:
    """The YAML text for one IMU from the characterizations of its gyro (and accelerometer) axes.

    Raises
    ------
    ValueError
        If a characterization has no noise terms, or there is no gyro axis.
    """
    gyro, accel = _rows(results, "rate"), _rows(results, "acceleration")
    if not gyro:
        raise ValueError("no gyro axis among the analyses: Kalibr's file needs one")
    rate = gyro[0][0].recording.rate_hz
    lines = ["# IMU noise from 'gyrocompass allan' (Allan terms converted to continuous-time densities)"]
    blocks = []
    if accel:
        blocks.append(("Accelerometers", "accelerometer", accel, "m/s^2/sqrt(Hz), the velocity random walk",
                       "m/s^3/sqrt(Hz), the acceleration random walk"))
    blocks.append(("Gyroscopes", "gyroscope", gyro, "rad/s/sqrt(Hz), the angle random walk",
                   "rad/s^2/sqrt(Hz), the rate random walk"))
    for _, _, rows, _, _ in blocks:
        for res, d, d_from, w, w_from in rows:
            lines.append(f"# {res.recording.path} [{res.recording.column}]: noise density {d:.6e} ({d_from}), "
                         f"random walk {w:.6e} ({w_from})")
    for title, key, rows, d_unit, w_unit in blocks:
        n = len(rows)
        if n > 1:
            lines.append(f"# {key}: the mean of these {n} axes")
        lines += [f"#{title}",
                  f"{key}_noise_density: {sum(r[1] for r in rows) / n:.6e}   # {d_unit}",
                  f"{key}_random_walk: {sum(r[3] for r in rows) / n:.6e}   # {w_unit}"]
    lines += [f"rostopic: {rostopic}", f"update_rate: {rate:g}   # Hz", ""]
    return "\n".join(lines)
