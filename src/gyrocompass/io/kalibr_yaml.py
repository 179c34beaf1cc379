"""The gyro noise of ``gyrocompass allan`` as the IMU YAML of Kalibr and imu_utils.

Kalibr's ``imu.yaml`` (and the output of imu_utils and allan_variance_ros) gives continuous-time
noise densities: ``gyroscope_noise_density`` in rad/s/sqrt(Hz), the angle random walk, and
``gyroscope_random_walk`` in rad/s^2/sqrt(Hz), the rate (bias) random walk.  From the Allan
terms in named units:

- noise density = ARW [deg/sqrt(h)] x (pi/180) / 60;
- random walk  = RRW [deg/h/sqrt(h)] x (pi/180) / (3600 x 60).

Each term is the IEEE Std 952 slope read-off where the curve shows its slope (-1/2 for the ARW,
+1/2 for the RRW), else the weighted fit's value; the comment beside each value says which.
Several gyro axes give their mean (imu_utils' "avg-axis"), each axis listed in the comments.
There are no accelerometer lines: accelerometer columns are not analysed.
"""

from __future__ import annotations

from collections.abc import Sequence

from gyrocompass.core.conventions import arw_deg_rth_to_rad_s_rthz, rrw_deg_h_rth_to_rad_s2_rthz


def _term(noise, name: str) -> tuple[float, str]:
    r = noise.readoff.get(name)
    if r is not None and r.value is not None:
        return float(r.value), f"slope read-off at tau {r.tau_s:g} s"
    return float(noise.fit[name].value), "weighted fit (no matching slope in the curve)"


def kalibr_yaml(results: Sequence, *, rostopic: str = "/imu0") -> str:
    """The YAML text for one IMU from the characterizations of its gyro axes.

    Raises
    ------
    ValueError
        If a characterization has no noise terms.
    """
    rows = []
    for res in results:
        if res.noise is None:
            raise ValueError(f"{res.recording.path} [{res.recording.column}]: no noise terms to convert")
        arw, arw_from = _term(res.noise, "arw_deg_rth")
        rrw, rrw_from = _term(res.noise, "rrw_deg_h_rth")
        rows.append((res, arw_deg_rth_to_rad_s_rthz(arw), arw_from, rrw_deg_h_rth_to_rad_s2_rthz(rrw), rrw_from))
    n = len(rows)
    density = sum(r[1] for r in rows) / n
    walk = sum(r[3] for r in rows) / n
    rate = rows[0][0].recording.rate_hz
    lines = ["# gyro noise from 'gyrocompass allan' (Allan terms converted to continuous-time densities)"]
    for res, d, d_from, w, w_from in rows:
        lines.append(f"# {res.recording.path} [{res.recording.column}]: noise density {d:.6e} ({d_from}), "
                     f"random walk {w:.6e} ({w_from})")
    if n > 1:
        lines.append(f"# the values below are the mean of these {n} axes")
    lines += [
        "#Gyroscopes",
        f"gyroscope_noise_density: {density:.6e}   # rad/s/sqrt(Hz), the angle random walk",
        f"gyroscope_random_walk: {walk:.6e}   # rad/s^2/sqrt(Hz), the rate random walk",
        f"rostopic: {rostopic}",
        f"update_rate: {rate:g}   # Hz",
        "",
    ]
    return "\n".join(lines)
