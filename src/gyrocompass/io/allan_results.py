"""The JSON that ``gyrocompass allan --json`` wrote, read back as a noise model for ``predict``; and
the deviation table as CSV (``allan --csv``)."""

from __future__ import annotations

import json
import math
import os

from gyrocompass.core.allan.kinds import ANGLE_KINDS
from gyrocompass.core.conventions import ANGLE_UNIT_OF_RATE, RATE_UNITS_TO_DEG_S
from gyrocompass.core.estimation.noise_model import NoiseModel
from gyrocompass.core.physics.gyro_model import GyroSpec
from gyrocompass.core.errors import InputError
from gyrocompass.io.input_files import check_small_file


def noise_model_from_allan_json(path: str, base: GyroSpec, *, base_chosen: bool = False) -> NoiseModel:
    """A noise model from an Allan result: its fitted terms replace ``base``'s, and its measured
    curve (converted to deg/s) takes precedence for the Allan variance at a dwell.

    The measured curve already holds the quantisation (dithered into white noise), so the model
    adds none.  A recording says nothing about the temperature: ``base``'s coefficient is kept
    only when the user chose ``base`` (``base_chosen``), and is zero otherwise.
    """
    if not os.path.exists(path):
        raise InputError(f"{path}: no such file")
    check_small_file(path, str(path))
    try:
        with open(path, encoding="utf-8") as fh:
            doc = json.load(fh)
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not the JSON of 'gyrocompass allan --json' ({exc})") from None
    if isinstance(doc, list):
        if len(doc) != 1:
            raise InputError(f"{path}: holds {len(doc)} analyses; predict takes one")
        doc = doc[0]
    try:
        noise = doc["noise"]
        to_deg_s = RATE_UNITS_TO_DEG_S[doc["units"]]
        if len(doc["taus_s"]) != len(doc["oadev"]):  # (each deviation is its tau's: a shorter list shifts them)
            raise ValueError("taus_s and oadev, of different lengths")
        pairs = [(float(t), float(v) * to_deg_s) for t, v in zip(doc["taus_s"], doc["oadev"]) if v is not None]
        taus, devs = [t for t, _ in pairs], [v for _, v in pairs]
        name = os.path.basename(path)
        spec = base.at_rate(
            float(doc["rate_hz"]),
            name=f"{name} (temperature coefficient of {base.name})" if base_chosen else name,
            quantization_deg_s=0.0,
            temp_coeff_deg_s_per_c=base.temp_coeff_deg_s_per_c if base_chosen else 0.0,
            arw_deg_rth=float(noise["arw_deg_rth"]),
            bias_instability_deg_h=float(noise["bias_instability_deg_h"]),
            rrw_deg_h_rth=float(noise["rrw_deg_h_rth"] or 0.0),
            # the Gauss-Markov bias the fit took (allan's chi-square test), if any
            gm_bias_sd_deg_s=float(((noise.get("fit") or {}).get("gm_bias_sd_deg_s") or {}).get("value") or 0.0),
            gm_bias_tau_s=float(((noise.get("fit") or {}).get("gm_bias_tau_s") or {}).get("value") or base.gm_bias_tau_s),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{path}: not the JSON of 'gyrocompass allan --json' (missing or bad {exc})") from None
    bad = [t for t, v in zip(taus, devs) if not (math.isfinite(t) and t > 0 and math.isfinite(v) and v > 0)]
    if bad or len(taus) < 2 or any(b <= a for a, b in zip(taus, taus[1:])):
        what = f"a tau of {bad[0]!r} s or its deviation is not a positive number" if bad else \
            "its taus are not at least two, increasing"
        raise InputError(f"{path}: not the JSON of 'gyrocompass allan --json' ({what})")
    return NoiseModel(spec, tuple(taus), tuple(devs))


def write_deviation_csv(path: str, results) -> None:
    """The deviation table of characterizations as CSV (comma, decimal point, a header line):
    one row per input and tau, each deviation with its interval, EDF and unit.  OSError as raised."""
    import csv

    kinds = list(dict.fromkeys(k for r in results for k in r.kinds))
    header = ["input", "column", "units", "tau_s", "m", "noise_type_alpha"]
    for k in kinds:
        header += [k, f"{k}_ci_low", f"{k}_ci_high", f"{k}_edf", f"{k}_units"]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r in results:
            a = r.allan
            for i, tau in enumerate(a.taus_s):
                row = [r.recording.path, r.recording.column, r.recording.units, repr(float(f'{float(tau):.10g}')), int(a.m[i]),
                       int(a.alpha[i])]
                for k in kinds:
                    if k not in r.kinds:
                        row += ["", "", "", "", ""]
                        continue
                    d = a[k]
                    cells = [float(d.value[i]), float(d.ci_low[i]), float(d.ci_high[i]), float(d.edf[i])]
                    row += ["" if not math.isfinite(c) else repr(c) for c in cells]
                    row.append(ANGLE_UNIT_OF_RATE[r.recording.units] if k in ANGLE_KINDS else r.recording.units)
                w.writerow(row)
