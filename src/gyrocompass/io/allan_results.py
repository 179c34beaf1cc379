"""Reading back what ``gyrocompass allan --json`` wrote, as a noise model for ``predict``."""

from __future__ import annotations

import json

from gyrocompass.core.conventions import RATE_UNITS_TO_DEG_S
from gyrocompass.core.estimation.noise_model import NoiseModel
from gyrocompass.core.gyro_model import GyroSpec
from gyrocompass.core.errors import InputError


def noise_model_from_allan_json(path: str, base: GyroSpec) -> NoiseModel:
    """A noise model from an Allan result: its fitted terms replace ``base``'s, and its measured
    curve (converted to deg/s) takes precedence for the Allan variance at a dwell."""
    try:
        with open(path, encoding="utf-8") as fh:
            doc = json.load(fh)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not the JSON of 'gyrocompass allan --json' ({exc})") from None
    if isinstance(doc, list):
        if len(doc) != 1:
            raise InputError(f"{path}: holds {len(doc)} analyses; predict takes one")
        doc = doc[0]
    try:
        noise = doc["noise"]
        to_deg_s = RATE_UNITS_TO_DEG_S[doc["units"]]
        taus = [float(t) for t, v in zip(doc["taus_s"], doc["oadev"]) if v is not None]
        devs = [float(v) * to_deg_s for v in doc["oadev"] if v is not None]
        spec = base.with_changes(
            name=f"{base.name} (from {path})",
            arw_deg_rth=float(noise["arw_deg_rth"]),
            bias_instability_deg_h=float(noise["bias_instability_deg_h"]),
            rrw_deg_h_rth=float(noise["rrw_deg_h_rth"] or 0.0),
            sample_rate_hz=float(doc["rate_hz"]),
            bandwidth_hz=min(base.bandwidth_hz, float(doc["rate_hz"]) / 2),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{path}: not the JSON of 'gyrocompass allan --json' (missing or bad {exc})") from None
    return NoiseModel(spec, tuple(taus), tuple(devs))
