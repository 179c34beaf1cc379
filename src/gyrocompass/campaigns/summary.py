"""What a campaign says about each estimator: is it accurate, is its 2-sigma honest, how fast.

Per estimator, over the runs:

- over time (by pair, or dwell, index; the time is the median over the runs): the median and
  95th percentile of ``|error|``, the median reported 2-sigma, the coverage of the reported
  2-sigma and the mean normalised estimation error squared (NEES, ``error^2 / sd^2``);
- at the end: the 95th percentile of ``|error|``, the median 2-sigma, the RMS error against the
  RMS reported sigma, the bias (mean error), the coverage of the reported 2-sigma with its exact
  (Clopper-Pearson) 95 % binomial interval, and the mean NEES with its 95 % chi-square band
  (``chi2(N) / N`` for N runs of a consistent estimator);
- the time after which the 95th percentile of ``|error|`` stays below 10, 5, 4, 2 and 1 deg
  (None where it never does).
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
from scipy import stats

from gyrocompass.experiments.base import Quantity

THRESHOLDS_DEG = (10.0, 5.0, 4.0, 2.0, 1.0)
CONFIDENCE = 0.95


def coverage_interval(inside: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Clopper-Pearson interval of a binomial proportion ``inside / n``."""
    a = 1.0 - confidence
    lo = 0.0 if inside == 0 else float(stats.beta.ppf(a / 2, inside, n - inside + 1))
    hi = 1.0 if inside == n else float(stats.beta.ppf(1 - a / 2, inside + 1, n - inside))
    return lo, hi


def nees_band(n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Where the mean NEES of ``n`` independent 1-dof errors of a consistent estimator lies."""
    a = 1.0 - confidence
    return float(stats.chi2.ppf(a / 2, n) / n), float(stats.chi2.ppf(1 - a / 2, n) / n)


def _time_below(t: np.ndarray, p95: np.ndarray, threshold: float) -> float | None:
    above = np.flatnonzero(~(p95 < threshold))
    if above.size == 0:
        return float(t[0]) if t.size else None
    k = int(above[-1]) + 1
    return float(t[k]) if k < t.size else None


def over_time(steps: pa.Table, estimator: str, runs: int) -> dict[str, list[float]]:
    """The figures over time of one estimator (see the module notes)."""
    sel = steps.filter(pc.equal(steps["estimator"], estimator))
    k = sel["step"].to_numpy()
    t = sel["t_s"].to_numpy()
    err = np.abs(sel["error"].to_numpy())
    sd = sel["sd"].to_numpy()
    out: dict[str, list[float]] = {k_: [] for k_ in ("t_s", "abs_error_p50", "abs_error_p95", "two_sigma_median",
                                                      "coverage_two_sigma", "nees_mean", "runs")}
    if k.size == 0:
        return out
    order = np.argsort(k, kind="stable")
    k, t, err, sd = k[order], t[order], err[order], sd[order]
    bounds = np.flatnonzero(np.diff(k)) + 1
    for lo, hi in zip(np.r_[0, bounds], np.r_[bounds, k.size]):
        if hi - lo < max(2, runs // 2):  # a step most runs never reached says little
            continue
        e, s = err[lo:hi], sd[lo:hi]
        ok = np.isfinite(e) & np.isfinite(s) & (s > 0)
        out["t_s"].append(float(np.median(t[lo:hi])))
        out["abs_error_p50"].append(float(np.percentile(e[ok], 50)) if ok.any() else math.nan)
        out["abs_error_p95"].append(float(np.percentile(e[ok], 95)) if ok.any() else math.nan)
        out["two_sigma_median"].append(float(2 * np.median(s[ok])) if ok.any() else math.nan)
        out["coverage_two_sigma"].append(float(np.mean(e[ok] <= 2 * s[ok])) if ok.any() else math.nan)
        out["nees_mean"].append(float(np.mean((e[ok] / s[ok]) ** 2)) if ok.any() else math.nan)
        out["runs"].append(float(hi - lo))
    return out


def summarize(steps: pa.Table, finals: pa.Table, experiment: str, quantity: Quantity) -> dict[str, Any]:
    """The campaign's summary: ``{"runs": N, "experiment": NAME, "unit": UNIT, "estimators":
    {NAME: {...}}}`` (see the module notes) of the experiment's ``quantity``."""
    names = list(dict.fromkeys(finals["estimator"].to_pylist()))
    runs = len(set(finals["run"].to_pylist()))
    unit = quantity.key_unit
    out: dict[str, Any] = {"runs": runs, "experiment": experiment, "quantity": quantity.label, "unit": quantity.unit,
                           "estimators": {}}
    for name in names:
        rows = [json.loads(j) for j, e in zip(finals["json"].to_pylist(), finals["estimator"].to_pylist()) if e == name]
        err = np.array([quantity.result_error(r) for r in rows], dtype=float)
        two = np.array([r.get(quantity.two_sigma_key, math.nan) for r in rows], dtype=float)
        ok = np.isfinite(err) & np.isfinite(two) & (two > 0)
        e, s2 = err[ok], two[ok]
        inside = int(np.sum(np.abs(e) <= s2))
        n = int(e.size)
        series = over_time(steps, name, runs)
        entry: dict[str, Any] = {
            f"final_abs_error_p95_{unit}": float(np.percentile(np.abs(e), 95)) if n else None,
            f"final_abs_error_p50_{unit}": float(np.percentile(np.abs(e), 50)) if n else None,
            f"final_abs_error_max_{unit}": float(np.max(np.abs(e))) if n else None,
            f"final_two_sigma_median_{unit}": float(np.median(s2)) if n else None,
            f"rms_error_{unit}": float(np.sqrt(np.mean(e**2))) if n else None,
            f"rms_reported_sd_{unit}": float(np.sqrt(np.mean((s2 / 2) ** 2))) if n else None,
            f"bias_{unit}": float(np.mean(e)) if n else None,
            "coverage_two_sigma": inside / n if n else None,
            "coverage_two_sigma_interval_95": list(coverage_interval(inside, n)) if n else None,
            "nees_mean": float(np.mean((e / (s2 / 2)) ** 2)) if n else None,
            "nees_band_95": list(nees_band(n)) if n else None,
            "runs_with_estimate": n,
            "warned": float(np.mean([bool(r.get("warning")) for r in rows])) if rows else None,
            "elapsed_median_s": float(np.median([r.get("elapsed_s", math.nan) for r in rows])) if rows else None,
        }
        if quantity.is_angle:  # how long north takes
            t = np.array(series["t_s"])
            p95 = np.array(series["abs_error_p95"])
            entry["time_to_p95_below_threshold_s"] = {f"{x:g}": _time_below(t, p95, x) for x in THRESHOLDS_DEG}
        entry["over_time"] = series
        out["estimators"][name] = entry
    return out


def at_hours(over: dict[str, list[float]], hours) -> list[dict[str, float | None]]:
    """The figures over time at whole hours (the last step at or before each)."""
    t = np.array(over["t_s"])
    out = []
    for h in hours:
        k = int(np.searchsorted(t, h * 3600.0 + 1.0, side="right")) - 1
        if k < 0:
            out.append({"hour": h, "abs_error_p95": None, "coverage_two_sigma": None, "two_sigma_median": None})
            continue
        out.append({"hour": h, "abs_error_p95": over["abs_error_p95"][k], "coverage_two_sigma": over["coverage_two_sigma"][k],
                    "two_sigma_median": over["two_sigma_median"][k], "runs": over["runs"][k]})
    return out
