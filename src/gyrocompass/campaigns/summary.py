"""What a campaign says about each estimator: is it accurate, is its 2-sigma honest, how fast.

Per estimator, over the runs:

- over time (by pair, or dwell, index; the time is the mean over the runs that reached it): the
  median and 95th percentile of ``|error|``, the median reported 2-sigma, the coverage of the
  reported 2-sigma and the mean normalised estimation error squared (NEES, ``error^2 / sd^2``);
- at the end: the 95th percentile of ``|error|``, the median 2-sigma, the RMS error against the
  RMS reported sigma, the bias (mean error), the coverage of the reported 2-sigma with its exact
  (Clopper-Pearson) 95 % binomial interval, and the mean NEES with its 95 % chi-square band
  (``chi2(N) / N`` for N runs of a consistent estimator);
- the time after which the 95th percentile of ``|error|`` stays below 10, 5, 4, 2 and 1 deg
  (None where it never does).

It is computed as the chunks come (:class:`CampaignSummary`): each chunk is reduced where it ran
to a few numbers per run for the end figures and, per step, to sums and histograms, which add
up; the driver never holds the runs' rows.  The quantiles over time come from histograms of
``|error|`` and of the sd on a log scale (:data:`BINS_PER_DECADE` bins a decade, each order
statistic placed within its bin by its rank: within half a percent of the exact quantile); the
end figures are exact (five numbers a run and estimator: 40 MB for a million runs).
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
from scipy import special

from gyrocompass.experiments.base import Quantity

THRESHOLDS_DEG = (10.0, 5.0, 4.0, 2.0, 1.0)
CONFIDENCE = 0.95


def coverage_interval(inside: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Clopper-Pearson interval of a binomial proportion ``inside / n``."""
    a = 1.0 - confidence
    lo = 0.0 if inside == 0 else float(special.betaincinv(inside, n - inside + 1, a / 2))
    hi = 1.0 if inside == n else float(special.betaincinv(inside + 1, n - inside, 1 - a / 2))
    return lo, hi


def nees_band(n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Where the mean NEES of ``n`` independent 1-dof errors of a consistent estimator lies."""
    a = 1.0 - confidence
    return float(2.0 * special.gammaincinv(n / 2.0, a / 2) / n), float(2.0 * special.gammaincinv(n / 2.0, 1 - a / 2) / n)


#: Resolution of the histograms behind the quantiles over time.
BINS_PER_DECADE = 500
_LOG_LO, _LOG_HI = -15.0, 6.0  # |error| and sd from 1e-15 to 1e6 of the unit; beyond, the edge bins
_NBINS = int(round((_LOG_HI - _LOG_LO) * BINS_PER_DECADE))


def _time_below(t: np.ndarray, p95: np.ndarray, threshold: float) -> float | None:
    above = np.flatnonzero(~(p95 < threshold))
    if above.size == 0:
        return float(t[0]) if t.size else None
    k = int(above[-1]) + 1
    return float(t[k]) if k < t.size else None


def _bins(x: np.ndarray) -> np.ndarray:
    """Histogram bin of each positive value: 0 below the range, ``_NBINS + 1`` above it."""
    with np.errstate(divide="ignore"):
        b = np.floor((np.log10(x) - _LOG_LO) * BINS_PER_DECADE)
    return (np.clip(np.nan_to_num(b, nan=-1.0, neginf=-1.0, posinf=_NBINS), -1, _NBINS) + 1).astype(np.int64)


def _quantile(hist: np.ndarray, q: float) -> float:
    """The ``q`` quantile read off a histogram, as numpy's default (linear between the order
    statistics at rank ``q (N - 1)``), each order statistic placed inside its bin by its rank."""
    n = int(hist.sum())
    if n == 0:
        return math.nan
    cum = np.cumsum(hist)

    def order_statistic(i: int) -> float:
        b = int(np.searchsorted(cum, i, side="right"))
        if b == 0:
            return 0.0
        if b > _NBINS:
            return 10.0**_LOG_HI
        f = (i - (cum[b] - hist[b]) + 0.5) / hist[b]
        return float(10.0 ** (_LOG_LO + (b - 1 + f) / BINS_PER_DECADE))

    rank = q * (n - 1)
    lo = int(math.floor(rank))
    v = order_statistic(lo)
    frac = rank - lo
    return v if frac == 0.0 or lo + 1 >= n else v + frac * (order_statistic(lo + 1) - v)


class _OverTime:
    """One estimator's per-step sums (rows grown as steps come).  The histograms are dense only
    where they are read (the driver): a chunk keeps each row's bins, a few integers a row, so that
    what it sends back is the size of its rows, not of the histograms."""

    _FLUSH_ROWS = 1 << 20  # rows' bins held before they go into the dense histograms

    def __init__(self) -> None:
        self.rows = np.zeros(0, dtype=np.int64)  # runs that reached the step
        self.ok = np.zeros(0, dtype=np.int64)  # of those, with a finite error and a positive sd
        self.t_sum = np.zeros(0)
        self.inside = np.zeros(0, dtype=np.int64)
        self.nees_sum = np.zeros(0)
        self.err_hist = np.zeros((0, _NBINS + 2), dtype=np.int32)
        self.sd_hist = np.zeros((0, _NBINS + 2), dtype=np.int32)
        self._binned: list[np.ndarray] = []  # (step, |error| bin, 2-sigma bin) rows not yet in the histograms
        self._held = 0

    def _grow(self, steps: int) -> None:
        have = self.rows.size
        if steps <= have:
            return
        extra = steps - have
        self.rows, self.ok, self.inside = (np.concatenate([a, np.zeros(extra, dtype=np.int64)])
                                           for a in (self.rows, self.ok, self.inside))
        self.t_sum, self.nees_sum = (np.concatenate([a, np.zeros(extra)]) for a in (self.t_sum, self.nees_sum))

    def _flush(self) -> None:
        if not self._binned:
            return
        b = np.concatenate(self._binned)
        self._binned, self._held = [], 0
        steps = self.rows.size
        if self.err_hist.shape[0] < steps:
            pad = np.zeros((steps - self.err_hist.shape[0], _NBINS + 2), dtype=np.int32)
            self.err_hist, self.sd_hist = np.concatenate([self.err_hist, pad]), np.concatenate([self.sd_hist, pad])
        np.add.at(self.err_hist, (b[:, 0], b[:, 1]), 1)
        np.add.at(self.sd_hist, (b[:, 0], b[:, 2]), 1)

    def _hold(self, binned: np.ndarray) -> None:
        if binned.size:
            self._binned.append(binned)
            self._held += binned.shape[0]
            if self._held > self._FLUSH_ROWS:
                self._flush()

    def add(self, k: np.ndarray, t: np.ndarray, err: np.ndarray, sd: np.ndarray) -> None:
        if k.size == 0:
            return
        self._grow(int(k.max()) + 1)
        np.add.at(self.rows, k, 1)
        np.add.at(self.t_sum, k, t)
        ok = np.isfinite(err) & np.isfinite(sd) & (sd > 0)
        k, e, s = k[ok], err[ok], sd[ok]
        np.add.at(self.ok, k, 1)
        np.add.at(self.inside, k, (e <= 2 * s).astype(np.int64))
        np.add.at(self.nees_sum, k, (e / s) ** 2)
        self._hold(np.stack([k, _bins(e), _bins(2 * s)], axis=1).astype(np.int32))

    def merge(self, other: _OverTime) -> None:
        self._grow(other.rows.size)
        n = other.rows.size
        for name in ("rows", "ok", "t_sum", "inside", "nees_sum"):
            getattr(self, name)[:n] += getattr(other, name)
        if other.err_hist.shape[0]:
            self._flush()
            m = other.err_hist.shape[0]
            if self.err_hist.shape[0] < m:
                pad = np.zeros((m - self.err_hist.shape[0], _NBINS + 2), dtype=np.int32)
                self.err_hist, self.sd_hist = np.concatenate([self.err_hist, pad]), np.concatenate([self.sd_hist, pad])
            self.err_hist[:m] += other.err_hist
            self.sd_hist[:m] += other.sd_hist
        for b in other._binned:
            self._hold(b)

    def figures(self, runs: int) -> dict[str, list[float]]:
        out: dict[str, list[float]] = {k_: [] for k_ in ("t_s", "abs_error_p50", "abs_error_p95", "two_sigma_median",
                                                          "coverage_two_sigma", "nees_mean", "runs")}
        self._flush()
        for i in range(self.rows.size):
            if self.rows[i] < max(2, runs // 2):  # a step most runs never reached says little
                continue
            ok = int(self.ok[i])
            out["t_s"].append(float(self.t_sum[i] / self.rows[i]))
            out["abs_error_p50"].append(_quantile(self.err_hist[i], 0.5) if ok else math.nan)
            out["abs_error_p95"].append(_quantile(self.err_hist[i], 0.95) if ok else math.nan)
            out["two_sigma_median"].append(_quantile(self.sd_hist[i], 0.5) if ok else math.nan)
            out["coverage_two_sigma"].append(float(self.inside[i] / ok) if ok else math.nan)
            out["nees_mean"].append(float(self.nees_sum[i] / ok) if ok else math.nan)
            out["runs"].append(float(self.rows[i]))
        return out


class _Finals:
    """One estimator's end figures, a few numbers per run."""

    def __init__(self) -> None:
        self.parts: list[np.ndarray] = []  # rows of (run, error, 2-sigma, warned, elapsed)

    def add(self, rows: np.ndarray) -> None:
        if rows.size:
            self.parts.append(np.asarray(rows, dtype=np.float64).reshape(-1, 5))

    def merge(self, other: _Finals) -> None:
        self.parts += other.parts

    def table(self) -> np.ndarray:
        if len(self.parts) > 1:
            self.parts = [np.concatenate(self.parts)]
        return self.parts[0] if self.parts else np.zeros((0, 5))


def final_rows(quantity: Quantity, finals: list[tuple[int, dict[str, Any]]]) -> np.ndarray:
    """The numbers of each run's scored result the summary needs: ``(run, error, 2-sigma,
    warned, elapsed_s)`` rows."""
    out = np.full((len(finals), 5), math.nan)
    for i, (run, r) in enumerate(finals):
        two = r.get(quantity.two_sigma_key, math.nan)
        elapsed = r.get("elapsed_s", math.nan)
        out[i] = (run, quantity.result_error(r), two if isinstance(two, (int, float)) else math.nan,
                  float(bool(r.get("warning"))), elapsed if isinstance(elapsed, (int, float)) else math.nan)
    return out


class CampaignSummary:
    """A campaign's summary (see the module notes), chunk by chunk.

    ``add_steps`` and ``add_finals`` take a chunk's rows; :meth:`merge` adds another summary
    (a chunk's, reduced where it ran); :meth:`result` gives the summary's JSON object.  It holds
    a few numbers per run and a fixed amount per step, never the rows.
    """

    def __init__(self, experiment: str, quantity: Quantity, estimators: list[str] | tuple[str, ...] = ()) -> None:
        self.experiment = experiment
        self.quantity = quantity
        # the estimators in the order the summary lists them (the campaign's), others after them
        self._steps: dict[str, _OverTime] = {name: _OverTime() for name in estimators}
        self._finals: dict[str, _Finals] = {name: _Finals() for name in estimators}

    def add_steps(self, estimator: str, step: np.ndarray, t_s: np.ndarray, error: np.ndarray, sd: np.ndarray) -> None:
        """Steps of one estimator: their index, time, error and reported sd."""
        self._steps.setdefault(estimator, _OverTime()).add(np.asarray(step, dtype=np.int64), np.asarray(t_s, float),
                                                          np.abs(np.asarray(error, float)), np.asarray(sd, float))

    def add_finals(self, estimator: str, rows: np.ndarray) -> None:
        """Final results of one estimator as :func:`final_rows`."""
        self._finals.setdefault(estimator, _Finals()).add(rows)
        self._steps.setdefault(estimator, _OverTime())

    def add_tables(self, steps: pa.Table, finals: pa.Table) -> None:
        """A chunk's two tables as :class:`~.results_dir.CampaignDir` stores them."""
        est = finals["estimator"].to_numpy(zero_copy_only=False)
        runs = finals["run"].to_numpy()
        docs = finals["json"].to_pylist()
        for name in dict.fromkeys(est.tolist()):
            pick = np.flatnonzero(est == name)
            self.add_finals(name, final_rows(self.quantity, [(int(runs[i]), json.loads(docs[i])) for i in pick]))
        names = steps["estimator"].to_numpy(zero_copy_only=False)
        cols = [steps[c].to_numpy() for c in ("step", "t_s", "error", "sd")]
        for name in dict.fromkeys(names.tolist()):
            pick = names == name
            self.add_steps(name, *(c[pick] for c in cols))

    def merge(self, other: CampaignSummary) -> None:
        """Add another summary of the same campaign (other runs)."""
        for name, o in other._steps.items():
            self._steps.setdefault(name, _OverTime()).merge(o)
        for name, f in other._finals.items():
            self._finals.setdefault(name, _Finals()).merge(f)

    @property
    def runs(self) -> int:
        """The runs summarised so far."""
        ids = [f.table()[:, 0] for f in self._finals.values()]
        return int(np.unique(np.concatenate(ids)).size) if ids else 0

    def result(self) -> dict[str, Any]:
        """``{"runs": N, "experiment": NAME, "unit": UNIT, "estimators": {NAME: {...}}}``."""
        quantity, unit = self.quantity, self.quantity.key_unit
        runs = self.runs
        out: dict[str, Any] = {"runs": runs, "experiment": self.experiment, "quantity": quantity.label,
                               "unit": quantity.unit, "estimators": {}}
        for name, fin in self._finals.items():
            rows = fin.table()
            if rows.shape[0] == 0:
                continue
            err, two = rows[:, 1], rows[:, 2]
            ok = np.isfinite(err) & np.isfinite(two) & (two > 0)
            e, s2 = err[ok], two[ok]
            inside = int(np.sum(np.abs(e) <= s2))
            n = int(e.size)
            series = self._steps[name].figures(runs)
            have = rows.shape[0] > 0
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
                "warned": float(np.mean(rows[:, 3])) if have else None,
                "elapsed_median_s": float(np.median(rows[:, 4])) if have else None,
            }
            if quantity.is_angle:  # how long north takes
                t = np.array(series["t_s"])
                p95 = np.array(series["abs_error_p95"])
                entry["time_to_p95_below_threshold_s"] = {f"{x:g}": _time_below(t, p95, x) for x in THRESHOLDS_DEG}
            entry["over_time"] = series
            out["estimators"][name] = entry
        return out


def over_time(steps: pa.Table, estimator: str, runs: int) -> dict[str, list[float]]:
    """The figures over time of one estimator (see the module notes) from a steps table."""
    sel = steps.filter(pc.equal(steps["estimator"], estimator))
    acc = _OverTime()
    acc.add(sel["step"].to_numpy().astype(np.int64), sel["t_s"].to_numpy(), np.abs(sel["error"].to_numpy()),
            sel["sd"].to_numpy())
    return acc.figures(runs)


def summarize(steps: pa.Table, finals: pa.Table, experiment: str, quantity: Quantity) -> dict[str, Any]:
    """The campaign's summary of whole tables (:class:`CampaignSummary` of one chunk)."""
    acc = CampaignSummary(experiment, quantity)
    acc.add_tables(steps, finals)
    return acc.result()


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
