"""Characterize a gyro from a static recording (paper sections 2.1 and 3.1, fig. 1).

Opens the recording, screens it for spikes, computes the requested Allan-family deviations (the
overlapping ADEV always, since the noise terms and the verdict are read from it), estimates the
IEEE Std 952 noise terms and, given a latitude, tells whether the gyro can find north there.
"""

from __future__ import annotations

import contextlib
import importlib
import math
import sys
import threading
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from gyrocompass.core.allan import AllanResult, NoiseTerms, Verdict, analyse_source, estimate_noise_terms
from gyrocompass.core.allan.deviations import DEFAULT_CONFIDENCE, NonFiniteSampleError
from gyrocompass.core.allan.verdict import gyrocompass_verdict
from gyrocompass.core.conventions import ANGLE_UNIT_OF_RATE
from gyrocompass.core.physics.earth import check_latitude_deg
from gyrocompass.core.support.jsonable import json_safe
from gyrocompass.core.records.screening import STUCK_RUN, OutlierReport, OutlierScreen
from gyrocompass.core.errors import InputError
from gyrocompass.io.recordings import Recording, open_recording


def shown(value: float, digits: int = 10) -> float:
    """A measured figure to ``digits`` significant digits, as the JSON and the CSV give it: a rate
    from time stamps or a tau of whole samples is not known to the 16th digit, and
    ``1000.00000002`` Hz or a tau of ``0.00099999999998`` s only puzzles the reader."""
    v = float(value)
    return float(f"{v:.{digits}g}") if np.isfinite(v) else v


@dataclass
class Characterization:
    """Everything ``gyrocompass allan`` reports for one input."""

    recording: Recording
    allan: AllanResult
    kinds: tuple[str, ...]
    noise: NoiseTerms | None
    verdict: Verdict | None
    outliers: OutlierReport
    warnings: list[str] = field(default_factory=list)

    def as_dict(self) -> dict:
        """The JSON object of ``gyrocompass allan --json``."""
        rec = self.recording
        out: dict = {
            "input": rec.path,
            "column": rec.column,
            "rate_hz": shown(rec.rate_hz),
            "units": rec.units,
            "angle_units": ANGLE_UNIT_OF_RATE[rec.units],
            "n_samples": rec.n_samples,
            "mean_rate": self.allan.mean_rate,
            "confidence": self.allan.confidence,
            "taus_s": [shown(t) for t in np.asarray(self.allan.taus_s, float)],
            "m": self.allan.m,
            "noise_type_alpha": self.allan.alpha,
        }
        for kind in self.kinds:
            dev = self.allan[kind]
            out[kind] = dev.value
            out[f"{kind}_ci"] = list(zip(dev.ci_low, dev.ci_high))
            out[f"{kind}_edf"] = dev.edf
            out[f"{kind}_n"] = dev.n_terms
        if self.noise is not None:
            noise = dict(self.noise.summary())
            noise["tau_min_s"] = self.noise.floor_tau_s
            noise["floor_deg_s"] = self.noise.floor_deg_s
            noise["floor_reached"] = self.noise.floor_reached
            noise["readoff"] = {k: (v.as_dict() if v is not None else None) for k, v in self.noise.readoff.items()}
            noise["fit"] = {k: v.as_dict() for k, v in self.noise.fit.items()}
            noise["model"] = self.noise.model
            noise["misfit_max_sd"] = self.noise.misfit_max
            noise["misfit_at_tau_s"] = self.noise.misfit_tau_s
            noise["misfit_rms_sd"] = self.noise.misfit_rms
            out["noise"] = accel_noise_names(noise) if rec.quantity == "acceleration" else noise
        else:
            out["noise"] = None
        out["verdict"] = self.verdict.as_dict() if self.verdict is not None else None
        out["outliers"] = self.outliers.as_dict()
        out["time"] = rec.time.as_dict()
        out["warnings"] = list(self.warnings)
        return json_safe(out)


#: The accelerometer's names for the terms the same analysis finds (its values in m/s^2): each
#: gyro name, its accelerometer name, and the factor from the one to the other.
ACCEL_TERMS = {
    "arw_deg_rth": ("vrw_m_s_rth", 1.0),  # N [m/s^2 sqrt(s)] x 60: velocity random walk, m/s/sqrt(h)
    "bias_instability_deg_h": ("bias_instability_ug", 1.0 / (3600.0 * 9.80665e-6)),  # B x 3600 -> micro-g
    "rrw_deg_h_rth": ("accel_random_walk_m_s2_rth", 1.0 / 3600.0),  # K x 216000 -> m/s^2/sqrt(h)
    "quantization_deg": ("velocity_quantization_m_s", 1.0),
    "rate_ramp_deg_h2": ("accel_ramp_m_s2_h", 1.0 / 3600.0),
    "gm_bias_sd_deg_s": ("gm_bias_sd_m_s2", 1.0),
    "gm_bias_tau_s": ("gm_bias_tau_s", 1.0),
    "floor_deg_s": ("floor_m_s2", 1.0),
}


def accel_noise_names(noise: dict) -> dict:
    """A noise-term object of an accelerometer channel under the accelerometer's names."""
    def term(name, value):
        new, f = ACCEL_TERMS.get(name, (name, None))
        if f is None:
            return name, value
        if isinstance(value, dict):
            return new, {k: (v * f if isinstance(v, (int, float)) and k in ("value", "low", "high") else v)
                         for k, v in value.items()}
        return new, (value * f if isinstance(value, (int, float)) and not isinstance(value, bool) else value)

    out = dict(term(k, v) for k, v in noise.items() if k not in ("readoff", "fit"))
    for part in ("readoff", "fit"):
        if part in noise:
            out[part] = dict(term(k, v) for k, v in noise[part].items())
    return out


#: The noise terms as a reader names them, with their units, under the keys of the JSON's
#: ``noise`` object (an accelerometer channel's terms come under its own names and units).
NOISE_TERM_LABELS = {
    "arw_deg_rth": "angle random walk (deg/sqrt(h))",
    "bias_instability_deg_h": "bias instability (deg/h)",
    "rrw_deg_h_rth": "rate random walk (deg/h/sqrt(h))",
    "quantization_deg": "quantisation (deg)",
    "rate_ramp_deg_h2": "rate ramp (deg/h^2)",
    "gm_bias_sd_deg_s": "Gauss-Markov bias sigma (deg/s)",
    "gm_bias_tau_s": "its correlation time (s)",
    "vrw_m_s_rth": "velocity random walk (m/s/sqrt(h))",
    "bias_instability_ug": "bias instability (micro-g)",
    "accel_random_walk_m_s2_rth": "acceleration random walk (m/s^2/sqrt(h))",
    "velocity_quantization_m_s": "velocity quantisation (m/s)",
    "accel_ramp_m_s2_h": "acceleration ramp (m/s^2/h)",
    "gm_bias_sd_m_s2": "Gauss-Markov bias sigma (m/s^2)",
}


def _num(v: object) -> str:
    return format(v, ".4g") if isinstance(v, (int, float)) and math.isfinite(v) else "-"


def noise_term_rows(noise: dict) -> list[tuple[str, str, str]]:
    """What the command line and the report show of a characterization's JSON ``noise`` object:
    per term its label, the read-off from the OADEV slopes (with its interval and tau; an upper
    bound for the bias instability while the floor is not in the record) and the model fit."""
    rows = []
    for name, label in NOISE_TERM_LABELS.items():
        f = (noise.get("fit") or {}).get(name)
        if f is None:
            continue
        if name == "gm_bias_tau_s":
            rows.append((label, "(fit only)", _num(f["value"])))
            continue
        r = (noise.get("readoff") or {}).get(name)
        left = f"{_num(r['value'])} [{_num(r['low'])}, {_num(r['high'])}] at tau {r['tau_s']:g} s" if r else "no matching slope"
        if r and name.startswith("bias_instability") and not noise.get("floor_reached", True):
            left = f"< {_num(r['value'])} (upper bound) at tau {r['tau_s']:g} s"
        rows.append((label, left, f"{_num(f['value'])} [{_num(f['low'])}, {_num(f['high'])}]"))
    return rows


#: What an analysis imports only after its pass (the deviations' intervals, the noise-term fit)
_AFTER_THE_PASS = ("scipy.special", "scipy.optimize")

#: The interpreter's switch interval while the start-up's work runs beside the analysis, s (its
#: default is 5 ms)
_BESIDE_SWITCH_S = 2e-4
_beside_lock = threading.Lock()
_beside = {"users": 0, "default": 0.0}  # analyses whose start-up work is running, and the interval before them


def _shorter_switch_interval() -> None:
    with _beside_lock:
        if _beside["users"] == 0:
            _beside["default"] = sys.getswitchinterval()
            sys.setswitchinterval(_BESIDE_SWITCH_S)
        _beside["users"] += 1


def _default_switch_interval() -> None:
    with _beside_lock:
        _beside["users"] -= 1
        if _beside["users"] == 0:
            sys.setswitchinterval(_beside["default"])


def start_analyses(first_source) -> float:
    """Start-up of a command's analyses: returns the first record's screening noise deviation
    (for :func:`characterize_recording`'s ``noise_sd``), and leaves what the analyses need after
    their pass importing on a thread of their own.

    Three pieces of work wait on one another unless they run side by side:

    - numba sets up its compiled loops at the first compiled call: it loads its registries and
      scipy.linalg, 0.3 s of Python that the analysis' pass waits for (done here, first);
    - the screening's noise deviation (:func:`screening_noise_sd`) reads 16 blocks spread over the
      record, which from Parquet are 16 row groups to decode; its reads, decodes and medians
      hold no GIL, so it runs on a thread beside numba's set-up (0.04 s from a ``.npy`` of 1e8
      samples, 0.2-0.5 s from Parquet, that the pass no longer waits for);
    - what the analysis needs only after its pass, ``scipy.special`` for the deviations'
      intervals and ``scipy.optimize`` for the noise-term fit (0.2 s), is imported beside the
      pass, whose compiled loops hold no GIL, and is there when it ends.  Should an import fail,
      the user's own import of it says why.

    Meanwhile the interpreter hands the GIL on after 0.2 ms instead of 5: each thread takes it
    only between calls that release it, and at the default each of those waits could last a
    whole interval.  The imports starting after numba's set-up, with this interval: 1.91 s
    against 2.07 s for ``allan`` on 1e8 samples (medians of eight, alternated).
    """
    from concurrent.futures import ThreadPoolExecutor

    from gyrocompass.core.allan import prepare_compiled_loops
    from gyrocompass.core.records.screening import screening_noise_sd

    _shorter_switch_interval()
    try:
        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="screening-sd") as pool:
            sd = pool.submit(screening_noise_sd, first_source)
            prepare_compiled_loops()
            noise_sd = sd.result()
    except BaseException:
        _default_switch_interval()
        raise

    def run() -> None:
        try:
            for name in _AFTER_THE_PASS:
                with contextlib.suppress(Exception):
                    importlib.import_module(name)
        finally:
            _default_switch_interval()

    threading.Thread(target=run, name="imports beside the pass", daemon=True).start()
    return noise_sd


#: A fitted model further than this from the curve (in units of the points' spreads) is said so.
MISFIT_WARNING_SD = 3.0


def characterize_recording(
    recording: Recording,
    *,
    kinds: Sequence[str] = ("oadev",),
    taus: str | Sequence[float] = "octave",
    latitude_deg: float | None = None,
    confidence: float = DEFAULT_CONFIDENCE,
    progress: Callable[[int], None] | None = None,
    noise_sd: float | None = None,
) -> Characterization:
    """Characterize an opened recording (see the module notes).

    ``progress`` is called with sample counts, ``N`` in all.  ``noise_sd`` is the screening's
    noise deviation, if taken ahead (:func:`~gyrocompass.core.records.screening.screening_noise_sd`
    of the recording's source).
    """
    notes = list(recording.time.warnings())
    if latitude_deg is not None:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                latitude_deg = check_latitude_deg(latitude_deg)
            except ValueError as exc:
                raise InputError(str(exc)) from None
        notes.extend(str(w.message) for w in caught)
    wanted = tuple(dict.fromkeys(["oadev", *[k.lower() for k in kinds]]))
    screen = OutlierScreen(recording.source, noise_sd=noise_sd)  # fed by the analysis' pass: one read
    try:
        result = analyse_source(
            recording.source,
            fs_hz=recording.rate_hz,
            taus=taus,
            kinds=wanted,
            confidence=confidence,
            progress=progress,
            on_chunk=screen.feed,
        )
    except NonFiniteSampleError as exc:
        raise InputError(f"{recording.path}: column {recording.column!r}, {exc}") from None
    except ValueError as exc:
        raise InputError(f"{recording.path}: {exc}") from None
    outliers = screen.report()
    if outliers.constant:
        value = float(recording.source.read(0, 1)[0])
        raise InputError(f"{recording.path}: column {recording.column!r} never changes (all {recording.n_samples} samples "
                         f"are {value:g} {recording.units}): a stuck or disconnected gyro, nothing to analyse")
    if outliers.stuck_fraction > 0.01:
        t0 = outliers.longest_run_start / recording.rate_hz
        notes.append(
            f"{100 * outliers.stuck_fraction:.1f} % of the samples lie in runs of {STUCK_RUN} or more identical values, "
            f"the longest {outliers.longest_run} samples ({outliers.longest_run / recording.rate_hz:g} s) from "
            f"t = {t0:g} s: a stuck or saturated channel, or a resolution coarser than the noise; the Allan curve "
            "there is not the sensor's")
    if outliers.flagged:
        notes.append(
            f"{outliers.count} spike(s) ({100 * outliers.fraction:.3f} % of samples) beyond "
            f"{outliers.threshold:g} noise deviations, the first at sample {outliers.first_indices[0]}: "
            "the record is contaminated and its Allan curve is not the sensor's"
        )
    to_deg_s = recording.to_deg_s
    dev = result["oadev"]
    noise = None
    verdict = None
    try:
        noise = estimate_noise_terms(
            result.taus_s,
            dev.value * to_deg_s,
            dev.ci_low * to_deg_s,
            dev.ci_high * to_deg_s,
            dev.edf,
            confidence=confidence,
        )
        if noise.misfit_max > MISFIT_WARNING_SD:
            notes.append(f"the fitted {noise.model} model lies {noise.misfit_max:.1f} interval half-widths from the "
                         f"measured curve at tau {noise.misfit_tau_s:g} s: there its terms do not describe this sensor")
    except ValueError as exc:
        notes.append(f"noise terms not estimated: {exc}")
    if latitude_deg is not None and recording.quantity != "rate":
        notes.append("no gyrocompassing verdict for an accelerometer channel")
    elif latitude_deg is not None:
        verdict = gyrocompass_verdict(result.taus_s, dev.value * to_deg_s, latitude_deg=latitude_deg,
                                      ci_low_deg_s=dev.ci_low * to_deg_s, ci_high_deg_s=dev.ci_high * to_deg_s,
                                      record_s=recording.n_samples / recording.rate_hz)
    ordered = tuple(k for k in dict.fromkeys(k.lower() for k in kinds))
    return Characterization(recording, result, ordered, noise, verdict, outliers, notes)


def characterize_path(path, *, column=None, units=None, rate_hz=None, **kwargs) -> Characterization:
    """Open a recording file and characterize it."""
    return characterize_recording(open_recording(path, column=column, units=units, rate_hz=rate_hz), **kwargs)
