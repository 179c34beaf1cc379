"""Fit a sensor preset's noise terms to part of a recording's overlapping Allan deviation.

How the adis16405 preset was made (its held-out test is tests/io/test_sensor_files.py)::

    .venv/bin/python tools/fit_sensor_preset.py ../shared/data/adis16405_static_100hz.csv.gz \
        --column gyro_x_deg_s --rate 100 --first-half --base adis16405

The model is :func:`gyrocompass.core.physics.gyro_model.analytic_adev` (band-limited white noise,
quantisation, flicker, a first-order Gauss-Markov bias and rate random walk); the residual of
each octave tau is the log ratio of model to measurement in units of the half width of its 68 %
interval (log scale), so short taus, measured to a fraction of a per cent, and long ones, to tens
of per cent, weigh by what they know.  Taus below ``--min-tau`` are left out: there the sensor's
own decimation filter shapes the curve.  Prints the fitted fields as TOML lines.
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.optimize import least_squares

from gyrocompass.core.allan import allan_deviation
from gyrocompass.core.physics.gyro_model import analytic_adev
from gyrocompass.io.recordings import open_recording
from gyrocompass.io.sensor_files import load_sensor

FIELDS = ("arw_deg_rth", "bias_instability_deg_h", "rrw_deg_h_rth", "gm_bias_sd_deg_s", "gm_bias_tau_s", "bandwidth_hz")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("path")
    ap.add_argument("--column", required=True)
    ap.add_argument("--rate", type=float, required=True, help="sample rate, Hz")
    ap.add_argument("--first-half", action="store_true", help="fit the first half only (hold out the second)")
    ap.add_argument("--base", required=True, help="preset whose other fields (quantisation, filter order...) stay")
    ap.add_argument("--min-tau", type=float, default=0.5, help="shortest tau fitted, s")
    args = ap.parse_args()
    rec = open_recording(args.path, column=args.column, rate_hz=args.rate)
    y = rec.source.read(0, rec.n_samples) * rec.to_deg_s
    if args.first_half:
        y = y[: y.size // 2]
    r = allan_deviation(y, fs_hz=args.rate)
    d = r["oadev"]
    keep = (r.taus_s >= args.min_tau) & np.isfinite(d.value)
    taus, value = r.taus_s[keep], d.value[keep]
    half_width = np.log(d.ci_high[keep] / d.ci_low[keep]) / 2
    base = load_sensor(args.base)
    x0 = np.log([max(getattr(base, k), 1e-6) for k in FIELDS])
    hi = x0 + 3
    hi[FIELDS.index("bandwidth_hz")] = np.log(0.49 * args.rate)  # no aliasing

    def residual(lx):
        spec = base.with_changes(**dict(zip(FIELDS, np.exp(lx))))
        return np.log(analytic_adev(spec, taus) / value) / half_width

    fit = least_squares(residual, np.minimum(x0, hi - 1e-9), bounds=(x0 - 3, hi))
    for k, v in zip(FIELDS, np.exp(fit.x)):
        print(f"{k} = {float(f'{v:.4g}')}")
    print(f"# residuals (68 % half widths) at taus {np.round(taus, 2).tolist()}: {np.round(fit.fun, 2).tolist()}")


if __name__ == "__main__":
    main()
