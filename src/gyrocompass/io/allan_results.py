"""Reading back what ``gyrocompass allan --json`` wrote, as a noise model for ``predict``."""

from __future__ import annotations

import json
import os

from gyrocompass.core.conventions import RATE_UNITS_TO_DEG_S
from gyrocompass.core.estimation.noise_model import NoiseModel
from gyrocompass.core.gyro_model import GyroSpec
from gyrocompass.core.errors import InputError


def noise_model_from_allan_json(path: str, base: GyroSpec, *, base_chosen: bool = False) -> NoiseModel:
    """A noise model from an Allan result: its fitted terms replace ``base``'s, and its measured
    curve (converted to deg/s) takes precedence for the Allan variance at a dwell.

    The measured curve already holds the quantisation (dithered into white noise), so the model
    adds none.  A recording says nothing about the temperature: ``base``'s coefficient is kept
    only when the user chose ``base`` (``base_chosen``), and is zero otherwise.
    """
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
        name = os.path.basename(path)
        spec = base.with_changes(
            name=f"{name} (temperature coefficient of {base.name})" if base_chosen else name,
            quantization_deg_s=0.0,
            temp_coeff_deg_s_per_c=base.temp_coeff_deg_s_per_c if base_chosen else 0.0,
            arw_deg_rth=float(noise["arw_deg_rth"]),
            bias_instability_deg_h=float(noise["bias_instability_deg_h"]),
            rrw_deg_h_rth=float(noise["rrw_deg_h_rth"] or 0.0),
            sample_rate_hz=float(doc["rate_hz"]),
            # the Gauss-Markov bias the fit took (allan's chi-square test), if any
            gm_bias_sd_deg_s=float(((noise.get("fit") or {}).get("gm_bias_sd_deg_s") or {}).get("value") or 0.0),
            gm_bias_tau_s=float(((noise.get("fit") or {}).get("gm_bias_tau_s") or {}).get("value") or base.gm_bias_tau_s),
            bandwidth_hz=min(base.bandwidth_hz, float(doc["rate_hz"]) / 2),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{path}: not the JSON of 'gyrocompass allan --json' (missing or bad {exc})") from None
    return NoiseModel(spec, tuple(taus), tuple(devs))
