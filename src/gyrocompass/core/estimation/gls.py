"""``gls``: the heading from every dwell mean at once, weighted by the sensor's full noise model.

Beyond the paper (its section 2.4 shows the batch form, eqs. 11-12, and the EKF).  The dwell means
``mu_i`` at stage angles ``theta_i`` are modelled as

``mu_i = A g_i cos(psi + theta_i) + c + k (T_i - T_ref) + d s_i + n_i``

with ``A = Omega_e cos(lat)``, an unknown constant bias ``c``, an unknown temperature coefficient
``k`` (the sensor file's value is not trusted: it is estimated from the run), the dwell's mean
temperature ``T_i``, and noise ``n`` of covariance ``Sigma``.  A dwell at rest has the gain
``g_i = 1`` and ``s_i = 0``; a mean taken while the stage turns at a constant rate through the
angle ``Delta_i`` about ``theta_i`` (carouseling, :mod:`gyrocompass.experiments.carousel`) has
``g_i = sin(Delta_i / 2) / (Delta_i / 2)``, the mean of ``cos`` over the turn, and
``s_i = +-1`` by the turn's direction, with ``d`` the unknown bias that the turn itself adds
(the gyro's sensitivity to the stage's rate: its cross-axis sensitivity and the mount's
elevation), which changes sign with the direction.  The noise covariance is white noise, every flicker component,
the Gauss-Markov wander and the rate random walk, between every pair of dwells
(:meth:`~.noise_model.NoiseModel.dwell_mean_cross_covariance_rad2_s2`).  This is the model of the
Cramer-Rao bound of :func:`~.bounds.cramer_rao_sequence`, and its generalised least squares is the
estimator that reaches it.

How it is computed, a dwell at a time: the Cholesky factor ``L`` of ``Sigma`` grows by one row
per dwell, which whitens the new dwell's regressors (``cos theta``, ``sin theta``, 1, ``T``, ...)
and its mean; every correlated noise term being Markov, that row follows from a few numbers per
noise term, in a cost that does not grow with the run (:class:`~.whitening.DwellWhitening`), and
only the columns' small Gram matrix is kept.  The cost, with ``c`` and ``k``
(and ``d``) profiled out, is a trigonometric polynomial of degree 2 in ``psi`` (as in
:class:`~.batch.HeadingSums`), so the fit over the whole circle is a grid and a few Newton steps
(:func:`~.gls_fit.fit_grams`, over a batch of runs: a live run is a batch of one).

What it reports, honestly:

- the heading's variance scaled by the fit's own variance factor (the residuals against the noise
  model, with ``NU0`` pseudo-degrees of freedom for the file's word), with the Student quantile for
  the 2-sigma: a gyro noisier than its file widens the bounds instead of breaking them;
- the share of the temperature coefficient's uncertainty (``temperature_two_sigma_deg``) and of
  the stage's positioning error (``stage_two_sigma_deg``: a random walk of ``stage_position_sd``
  per move that accumulates in the shaft's true angle), added to the total;
- whether the quadrant is settled: the fit's second-best minimum (the mirror that pairs held near
  east leave in the west) must lie ``QUADRANT_DELTA_CHI2`` worse; until then the result says it is
  ambiguous and the 2-sigma spans both;
- the observable Earth rate fitted freely (``A cos``, ``A sin`` unconstrained), i.e. the latitude,
  with its uncertainty (section 2.3: the sine fit's amplitude checks the latitude).

It steers: its first two pairs are a quarter turn apart (0 and 90 deg), which resolves the quadrant
from any start; then it turns the axis to its estimated east like the paper's loop.

``best`` (:class:`BestEstimator`) is this fit with outlier screening, beyond the paper: a lab's
spikes, knocks and slammed doors put a dwell's mean far off (a 1 deg/s spike of 2 s moves a
5-min dwell's mean by 24 deg/h, ten times its noise), and one such dwell among ninety moves an 8-h
heading by a couple of degrees.  At every fit from :data:`SCREEN_FROM_DWELLS` dwells on, each
dwell's whitened residual (its innovation against the dwells before it, under the noise model,
less the fitted model) is compared with their robust scale (1.4826 times their median absolute
value, never below the noise model's 1); the worst beyond :data:`OUTLIER_SIGMA` of it is left
out, the factor rebuilt without it, and the fit repeated, up to :data:`MAX_EXCLUDED_SHARE` of the
dwells.  Early dwells are screened too, once there are enough to judge them.  What is left out is
reported (``excluded_dwells`` and their times); the 2-sigma is that of the dwells kept.  At
5 sigma a Gaussian dwell is left out once in about two million.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gyrocompass.core.physics.earth import EARTH_RATE_RAD_S
from gyrocompass.core.estimation._gls_kernel import residual_runs
from gyrocompass.core.estimation.gls_fit import (BIAS as _BIAS, DIR as _DIR, NU0, STEPS as _STEPS, TEMP as _TEMP,
                                                 GramFits, OneFit, fit_gram, fit_grams, reported_var_rad2,
                                                 residuals)
from gyrocompass.core.estimation.heading import HeadingEstimator, HeadingReport
from gyrocompass.core.estimation.measurements import DifferencedRate, Dwell
from gyrocompass.core.estimation.noise_model import FilterTuning, NoiseModel
from gyrocompass.core.estimation.whitening import DwellWhitening
from gyrocompass.core.records.screening import MAD_TO_SD

#: A dwell whose whitened residual stands beyond this many robust sigmas is left out (``best``).
OUTLIER_SIGMA = 5.0
#: Screening starts at this many dwells (the residuals' robust scale needs them).
SCREEN_FROM_DWELLS = 12
#: At most this share of the dwells is left out: beyond it the model is wrong, not the dwells.
MAX_EXCLUDED_SHARE = 0.2
#: A bias step is sought once the variance factor stands this many of its own standard errors
#: (``sqrt(2 / dof)``) above 1, and taken where its F statistic exceeds :data:`STEP_F`.
STEP_TRIGGER_SE = 3.0
STEP_F = 30.0
#: At most this many bias steps are fitted in a run.
MAX_STEPS = 6
#: A step is sought among the boundaries of the latest this many dwells (a step shows within a few
#: dwells of it; the search then costs the same at every length of run).
STEP_WINDOW = 48
#: ... at every this many dwells (and again at once after a step is found): a step shows for
#: several dwells, and a run whose variance factor stays high (a sensor file too quiet) does not
#: pay for a search at every fit.
STEP_EVERY = 4
#: The whitened columns (:mod:`.gls_fit`): g cos theta, g sin theta, the bias, the temperature, the
#: turn's direction, one column per bias step found (``best``), the mean (last).
_COLUMNS = 6


@dataclass(frozen=True)
class GLSFit:
    """The fit after the dwells so far (radians, rad/s).

    Attributes
    ----------
    heading_rad, heading_var_rad2 : float
        The stage zero's heading and its total variance (noise, temperature, stage).
    noise_var_rad2, temperature_var_rad2, stage_var_rad2 : float
        Its parts: the dwell noise with the temperature coefficient known, what not knowing the
        coefficient adds, and the stage's positioning error.
    variance_factor : float
        The pooled ratio of the residuals to the noise model (1 when the file is right).
    dof : float
        The variance factor's degrees of freedom.
    ambiguous : bool
        Whether a second minimum (the other quadrant) is still within reach.
    other_heading_rad : float or None
        That second minimum.
    amplitude_rad_s, amplitude_sd_rad_s : float
        The freely fitted observable Earth rate ``Omega_e cos(lat)`` and its sd (nan until known).
    """

    heading_rad: float
    heading_var_rad2: float
    noise_var_rad2: float
    temperature_var_rad2: float
    stage_var_rad2: float
    variance_factor: float
    dof: float
    ambiguous: bool
    other_heading_rad: float | None
    amplitude_rad_s: float
    amplitude_sd_rad_s: float

    @classmethod
    def of_fields(cls, fields: OneFit) -> GLSFit:
        """A fit from :func:`~.gls_fit.fit_gram`'s fields (the rival minimum nan where there is none)."""
        heading, var, noise, temp, stage, factor, dof, ambiguous, other, amp, amp_sd = fields
        return cls(heading, var, noise, temp, stage, factor, dof, ambiguous, None if math.isnan(other) else other,
                   amp, amp_sd)

    @classmethod
    def of_run(cls, fits: GramFits, r: int) -> GLSFit | None:
        """Run ``r``'s fit of a batch's (:func:`~.gls_fit.fit_grams`), or None where it has none."""
        if not fits.valid[r]:
            return None
        return cls.of_fields((float(fits.heading_rad[r]), float(fits.heading_var_rad2[r]), float(fits.noise_var_rad2[r]),
                              float(fits.temperature_var_rad2[r]), float(fits.stage_var_rad2[r]),
                              float(fits.variance_factor[r]), float(fits.dof[r]), bool(fits.ambiguous[r]),
                              float(fits.other_heading_rad[r]), float(fits.amplitude_rad_s[r]),
                              float(fits.amplitude_sd_rad_s[r])))

    def diagnostics(self) -> dict[str, Any]:
        """The fit's parts for the result: quadrant, uncertainty budget (2-sigma, deg), variance
        factor and the latitude fitted from the data."""
        out: dict[str, Any] = {
            "quadrant_ambiguous": self.ambiguous,
            "noise_two_sigma_deg": 2 * math.degrees(math.sqrt(self.noise_var_rad2)),
            "temperature_two_sigma_deg": 2 * math.degrees(math.sqrt(self.temperature_var_rad2)),
            "stage_two_sigma_deg": 2 * math.degrees(math.sqrt(self.stage_var_rad2)),
            "variance_factor": self.variance_factor,
        }
        if math.isfinite(self.amplitude_rad_s):
            lat, sd = latitude_from_amplitude_deg(self.amplitude_rad_s, self.amplitude_sd_rad_s)
            out.update(fitted_latitude_deg=lat, fitted_latitude_two_sigma_deg=2 * sd)
        return out


def _full(d: list[float]) -> list[float]:
    """A stored dwell with its gain and direction (a dwell at rest written without them)."""
    return d if len(d) == 7 else [*d, 1.0, 0.0]


def _short(d: list[float]) -> list[float]:
    """A dwell as stored: a dwell at rest without its gain and direction."""
    return list(d[:5]) if d[5] == 1.0 and d[6] == 0.0 else list(d)


class GLSEstimator(HeadingEstimator):
    """``gls`` (see the module notes)."""

    name = "gls"
    steers = True
    #: Whether dwells far off the fit are left out (see the module notes); ``best`` does.
    screens_outliers = False

    def __init__(self, tuning: FilterTuning, *, model: NoiseModel | None = None, stage_position_sd_deg: float = 0.0) -> None:
        super().__init__(tuning, model=model, stage_position_sd_deg=stage_position_sd_deg)
        if model is None:
            raise ValueError("gls needs the sensor's noise model")
        self.noise = model
        self.stage_var_per_move_rad2 = math.radians(stage_position_sd_deg) ** 2
        self._reset(0.0, math.pi**2)

    def _reset(self, prior_rad: float, prior_var: float) -> None:
        self.prior_rad, self.prior_var_rad2 = float(prior_rad), float(prior_var)
        self.moves = 0
        self.excluded: list[list[float]] = []  # the dwells left out as outliers, as self.dwells holds them
        self.steps: list[float] = []  # the times of the bias steps found (best), s
        self._clear_dwells()

    def _clear_dwells(self) -> None:
        self.dwells: list[list[float]] = []  # start, duration, stage angle, temperature, mean (rad/s)
        m = _COLUMNS + len(self.steps)
        self._mu = m - 1  # the mean's column
        self._white = DwellWhitening(self.noise, m)  # the factor of the dwells' covariance, recursively
        self._W = np.zeros((16, m))  # whitened columns: g cos, g sin, 1, T, s, steps, mu (grown by doubling)
        self._G = self._white.G[0]  # their Gram matrix, a dwell's outer product at a time
        self._angles: set[float] = set()
        self._fit: GLSFit | None = None
        self._fit_n = -1
        self._nu = [_BIAS]

    # ---------------------------------------------------------------- the interface
    def start(self, heading_of_zero_rad: float, var_rad2: float, stage_angle_rad: float) -> None:
        """The prior is kept for the record only: the fit is the data's."""
        self._reset(heading_of_zero_rad, var_rad2)

    def predict(self, rotation_rad: float) -> None:
        """Count the moves (the stage's positioning error accumulates with them)."""
        if rotation_rad != 0.0:
            self.moves += 2

    def update(self, pair: DifferencedRate) -> None:
        """Take both dwells of the pair.

        Raises
        ------
        ValueError
            If the pair does not carry its dwells.
        """
        if pair.plus is None or pair.minus is None:
            raise ValueError("gls needs the dwells of every pair (DifferencedRate.plus and .minus)")
        for d, angle in ((pair.plus, pair.stage_angle_rad), (pair.minus, pair.stage_angle_rad + math.pi)):
            self.add_dwell(d, angle)

    def add_dwell(self, d: Dwell, angle_rad: float, *, gain: float = 1.0, direction: float = 0.0) -> None:
        """Take one dwell mean at the stage angle ``angle_rad`` (from the stage zero): at rest
        (``gain`` 1, ``direction`` 0), or taken while turning at a constant rate, with the gain
        of its turn and the turn's direction (+1 clockwise, -1 anticlockwise; see the module
        notes)."""
        temp = d.temperature_c if math.isfinite(d.temperature_c) else (self.dwells[-1][3] if self.dwells else
                                                                       self.noise.spec.temp_ref_c)
        self._add([d.t_start_s, max(d.t_end_s - d.t_start_s, 1e-6), float(angle_rad), temp,
                   d.rate_deg_s * math.pi / 180.0, float(gain), float(direction)])

    def _add(self, dwell: list[float]) -> None:
        start, duration, angle, temp, mean, gain, direction = dwell
        n = len(self.dwells)
        after = [min(max((start + duration - t) / duration, 0.0), 1.0) for t in self.steps]  # each step's share
        v = np.array([[gain * math.cos(angle), gain * math.sin(angle), 1.0, temp - self.noise.spec.temp_ref_c,
                       direction, *after, mean]])
        if n == self._W.shape[0]:
            W = np.zeros((2 * n, self._W.shape[1]))
            W[:n] = self._W
            self._W = W
        self._white.add_one(start, duration, v, self._W[n : n + 1])
        self.dwells.append(list(dwell))
        self._angles.add(round(angle % (2 * math.pi), 6))

    def adopt(self, dwells: list[list[float]], whitened: np.ndarray, whitening: DwellWhitening, moves: int) -> None:
        """Take over a run whose dwells (as :meth:`state_dict` has them, with gain and direction)
        were whitened elsewhere: their whitened rows and the whitening's state (a batch of one,
        :meth:`~.whitening.DwellWhitening.take`), as :meth:`_add` would have left them; nothing
        left out, no step found (a campaign's batched engine hands such a run over when its fit
        needs the screening)."""
        self._reset(self.prior_rad, self.prior_var_rad2)
        self.moves = int(moves)
        self.dwells = [list(d) for d in dwells]
        self._white = whitening
        self._W = np.array(whitened, dtype=float)
        self._G = whitening.G[0]
        self._angles = {round(d[2] % (2 * math.pi), 6) for d in dwells}

    def fit(self) -> GLSFit | None:
        """The fit of the dwells so far (less those left out), or None before three distinct
        positions."""
        n = len(self.dwells)
        if n != self._fit_n:
            fit = self._compute()
            found = False
            while self.screens_outliers and fit is not None and len(self.dwells) >= SCREEN_FROM_DWELLS:
                due = found or len(self.dwells) % STEP_EVERY == 0  # a pure function of the dwells (a resume agrees)
                step = self._step_search(fit) if due and len(self.steps) < MAX_STEPS else None
                found = step is not None
                if step is not None:  # a bias step: a nuisance of its own from now on
                    self.steps.append(step)
                    self._rebuild(self.dwells)
                    fit = self._compute()
                    continue
                worst = self._worst_outlier(fit)
                total = len(self.dwells) + len(self.excluded)
                if worst is None or len(self.excluded) + 1 > MAX_EXCLUDED_SHARE * total:
                    break
                self._leave_out(worst)
                fit = self._compute()
            self._fit_n, self._fit = len(self.dwells), fit
        return self._fit

    def _worst_outlier(self, f: GLSFit) -> int | None:
        """The dwell whose whitened residual is largest, if it stands beyond :data:`OUTLIER_SIGMA`
        robust sigmas; else None."""
        n = len(self.dwells)
        nu = np.zeros((1, self._G.shape[0]), dtype=bool)
        nu[0, self._nu] = True  # those of the fit just computed
        e = np.empty((1, n))
        residual_runs(self._W[None, :n], self._G[None], nu, np.array([f.heading_rad]), self.tuning.amplitude_rad_s,
                      n, e)
        e = np.abs(e[0])
        i = int(np.argmax(e))
        if e[i] <= OUTLIER_SIGMA:  # the scale is never below 1: nothing stands out (the usual case)
            return None
        scale = max(MAD_TO_SD * float(np.median(e)), 1.0)
        return i if e[i] > OUTLIER_SIGMA * scale else None

    def _leave_out(self, i: int) -> None:
        """Leave dwell ``i`` out: the factor is rebuilt from the others, in their order."""
        kept = self.dwells[:i] + self.dwells[i + 1 :]
        self.excluded.append(self.dwells[i])
        self._rebuild(kept)

    def _rebuild(self, dwells: list[list[float]]) -> None:
        """The factor and the whitened rows built again from ``dwells`` (with the steps found)."""
        dwells = list(dwells)
        self._clear_dwells()
        for d in dwells:
            self._add(d)

    def _step_search(self, f: GLSFit) -> float | None:
        """The start of the dwell where a bias step most likely happened, if the residuals hold one.

        Sought at every :data:`STEP_EVERY`-th dwell (:meth:`fit`), and only where the variance
        factor stands :data:`STEP_TRIGGER_SE` standard errors above 1 (a quiet run's fits almost
        never pay for it).  With the cos and sin columns free and the
        nuisances (and the steps found) fitted, every boundary between dwells is tried as a step
        (the whitened column of ones from that dwell on, made orthogonal to the model), and the
        best is taken where its F statistic against the other residuals exceeds :data:`STEP_F`
        (5.5 sigma; the largest of a quiet run's ninety boundaries exceeds it about once in
        250 000 runs).  Two dwells at least lie either side of it.  Only the boundaries of the
        latest :data:`STEP_WINDOW` dwells are tried: a step column is zero above its dwell, so its
        whitened form needs only the factor's trailing block, and the search costs the same at
        every length of run.
        """
        n = len(self.dwells)
        dof = max(f.dof - NU0, 1.0)
        if f.variance_factor <= 1.0 + STEP_TRIGGER_SE * math.sqrt(2.0 / dof) or n < SCREEN_FROM_DWELLS:
            return None
        W = self._W[:n]
        cols = [0, 1, *self._nu]
        M = W[:, cols]
        q, _ = np.linalg.qr(M)
        y = W[:, self._mu]
        e = y - q @ (q.T @ y)
        lo = max(n - STEP_WINDOW, 0)
        w = n - lo
        Z = np.zeros((n, w))  # column j: a step at dwell lo + j, whitened (zero above it)
        Z[lo:] = self._white.whiten_from(0, lo, np.tril(np.ones((w, w))))
        Z -= q @ (q.T @ Z)
        num = (Z.T @ e) ** 2
        den = np.einsum("ij,ij->j", Z, Z)
        k_all = np.arange(lo, n)
        ok = (den > 1e-9 * max(float(den.max()), 1e-300)) & (k_all >= 2) & (k_all <= n - 2)
        for t in self.steps:  # not where one was found already
            ok &= np.array([abs(self.dwells[k][0] - t) > 1e-9 for k in k_all])
        if not ok.any():
            return None
        stat = np.where(ok, num / np.where(ok, den, 1.0), 0.0)
        j = int(np.argmax(stat))
        k = lo + j
        rest = (float(e @ e) - stat[j]) / max(n - len(cols) - 1, 1)
        if rest <= 0 or stat[j] / rest <= STEP_F:
            return None
        return float(self.dwells[k][0])

    def estimate(self) -> HeadingReport | None:
        """The heading of the stage zero and its variance, scaled so that twice its square root is
        the Student 95.45 % half-width; while the quadrant is ambiguous it spans both."""
        f = self.fit()
        if f is None:
            return None
        other = math.nan if f.other_heading_rad is None else f.other_heading_rad
        return HeadingReport(f.heading_rad, float(reported_var_rad2(f.heading_var_rad2, f.dof, f.ambiguous, other,
                                                                    f.heading_rad)))

    def next_stage_angle_deg(self, reference_deg: float) -> float | None:
        """The first pair where the stage stands, the second a quarter turn on, and more quarter
        turns while the quadrant is not settled; None once it is (then: the estimated east)."""
        n = len(self.dwells)
        if n == 0:
            return float(reference_deg)
        f = self.fit()
        if f is None or f.ambiguous:
            return float((reference_deg + 90.0) % 360.0)
        return None

    def diagnostics(self) -> dict[str, Any]:
        """The fit's parts for the result: quadrant, uncertainty budget (2-sigma, deg), variance
        factor and the latitude fitted from the data."""
        f = self.fit()
        if f is None:
            return {"quadrant_ambiguous": True}
        out = f.diagnostics()
        if self.screens_outliers:
            out.update(excluded_dwells=len(self.excluded),
                       excluded_dwell_starts_s=sorted(float(d[0]) for d in self.excluded),
                       bias_step_starts_s=sorted(self.steps))
        return out

    # ---------------------------------------------------------------- the fit
    def _compute(self) -> GLSFit | None:
        """The fit of the dwells so far: :func:`~.gls_fit.fit_gram`, the batch of one of
        :func:`~.gls_fit.fit_grams`."""
        n = len(self.dwells)
        if n < 4 or len(self._angles) < 3:
            return None
        got = fit_gram(self._G, n, self.tuning.amplitude_rad_s, self.stage_var_per_move_rad2 * self.moves / 3.0, True)
        if got is None:
            self._nu = []
            return None
        fields, nuisances = got
        self._nu = [j for j in (_BIAS, _DIR, *range(_STEPS, self._mu), _TEMP) if nuisances[j]]
        return GLSFit.of_fields(fields)

    # ---------------------------------------------------------------- state
    def state_dict(self) -> dict[str, Any]:
        """The prior, the moves, the dwells and those left out (the factor and the whitened rows
        are rebuilt)."""
        out = {"prior_rad": self.prior_rad, "prior_var_rad2": self.prior_var_rad2, "moves": self.moves,
               "dwells": [_short(d) for d in self.dwells]}
        if self.excluded:
            out["excluded"] = [_short(d) for d in self.excluded]
        if self.steps:
            out["steps"] = list(self.steps)
        return out

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state_dict` (the factor rebuilt dwell by dwell, as it was built)."""
        try:
            self._reset(float(state["prior_rad"]), float(state["prior_var_rad2"]))
            self.moves = int(state["moves"])
            dwells = [[float(v) for v in d] for d in state["dwells"]]
            excluded = [[float(v) for v in d] for d in state.get("excluded", [])]
            steps = [float(t) for t in state.get("steps", [])]
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"gls: malformed state ({exc})") from None
        if any(len(d) not in (5, 7) for d in dwells + excluded):
            raise ValueError("gls: malformed state (a dwell is start, duration, angle, temperature, mean[, gain, "
                             "direction])")
        if len(steps) > MAX_STEPS or not all(math.isfinite(t) for t in steps):
            raise ValueError("gls: malformed state (steps)")
        dwells, excluded = [_full(d) for d in dwells], [_full(d) for d in excluded]
        self.steps = steps
        self._rebuild(dwells)
        self.excluded = excluded


class BestEstimator(GLSEstimator):
    """``best``: the method the north-finding campaigns found best (docs/north-finding.md), with
    outlier screening (see the module notes)."""

    name = "best"
    screens_outliers = True


def left_out_note(starts_h: Sequence[float], step_starts_h: Sequence[float] = ()) -> str | None:
    """The result's line on the dwells :class:`BestEstimator` left out (their starts, h into the
    run) and the bias steps it found, or None when there are neither."""
    parts = []
    if starts_h:
        at = ", ".join(f"{t:.2f}" for t in starts_h[:6]) + (", ..." if len(starts_h) > 6 else "")
        parts.append(f"left out {len(starts_h)} dwell(s) whose mean stood more than {OUTLIER_SIGMA:g} sigma off the "
                     f"fit (a spike, a knock), starting {at} h into the run; the 2-sigma is that of the dwells kept")
    if step_starts_h:
        at = ", ".join(f"{t:.2f}" for t in step_starts_h)
        parts.append(f"found {len(step_starts_h)} bias step(s) (the gyro's offset jumped, as after a shock) at the "
                     f"dwells starting {at} h into the run; the fit takes each as an unknown of its own")
    return "; ".join(parts) if parts else None


def heading_fields(est: HeadingEstimator, t0_s: float) -> dict[str, Any] | None:
    """What a protocol whose heading is ``best``'s fit reports of it (indexing, carousel):
    ``heading_deg``, ``heading_two_sigma_deg``, ``excluded_dwells``, ``quadrant_ambiguous`` and the
    ``note`` on the dwells left out (their starts from ``t0_s``); None before a heading."""
    report = est.estimate()
    if report is None:
        return None
    return report_fields(report, est.diagnostics(), t0_s)


def report_fields(report: HeadingReport, diag: dict[str, Any], t0_s: float) -> dict[str, Any]:
    """:func:`heading_fields` of an estimate and its diagnostics (a batch's run, too)."""
    note = left_out_note([(t - t0_s) / 3600.0 for t in diag.get("excluded_dwell_starts_s", [])],
                         [(t - t0_s) / 3600.0 for t in diag.get("bias_step_starts_s", [])])
    return {"heading_deg": report.heading_deg, "heading_two_sigma_deg": report.two_sigma_deg,
            "excluded_dwells": diag.get("excluded_dwells"), "quadrant_ambiguous": diag.get("quadrant_ambiguous"),
            "note": note}


def latitude_from_amplitude_deg(amplitude_rad_s: float, sd_rad_s: float) -> tuple[float, float]:
    """The latitude ``acos(A / Omega_e)`` (deg, its hemisphere unknown) and its sd from a fitted
    amplitude."""
    x = min(max(amplitude_rad_s / EARTH_RATE_RAD_S, 0.0), 1.0)
    lat = math.degrees(math.acos(x))
    sin = math.sqrt(max(1.0 - x * x, 1e-12))
    return lat, math.degrees(sd_rad_s / EARTH_RATE_RAD_S / sin)


def warm_kernels() -> None:
    """Load the compiled kernel this estimator calls (from numba's cache where it is there), so
    that a worker's first run does not pay for it."""
    from gyrocompass.core.physics.gyro_model import GyroSpec

    DwellWhitening(NoiseModel(GyroSpec("warm-up", 0.1, 1.0)), 2).add(np.zeros(1), np.ones(1), np.ones((1, 2)))
    fits = fit_grams(np.eye(6)[None], np.array([0]), 1.0, np.zeros(1), np.array([False]))
    residuals(np.zeros((1, 1, 6)), np.eye(6)[None], fits, 1.0)  # (the screening's, at its first fit)
