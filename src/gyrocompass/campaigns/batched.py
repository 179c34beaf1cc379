"""Many seeks (or indexing runs) at once: a campaign's runs stepped through each dwell together, as arrays.

:func:`~.runs.run_one` runs a seek through the objects a live experiment uses, one run at a time:
about 14 ms of Python a run.  Here a chunk's runs advance together, every run's state an element
of an array with a leading run axis, so a dwell of a thousand runs costs about what a dwell of
one did.  What it runs is the paper's closed loop (:class:`~gyrocompass.experiments.seek.Seek`)
with the default estimator ``best``, or with the paper's EKF, on the dwell-mean simulator
(:class:`~gyrocompass.devices.sim.dwell_means.FastSimRig`), the same run for the same seed:

- **the rig**: every run's random streams are its own, drawn from the same seeds in the same
  order as the per-run simulator's (the gyro's, the stage's and the accelerometer's generators
  of ``SeedSequence(seed).spawn(3)``), and each dwell's mean follows the same steps: the stage's
  move (quantised, its positioning error, the backlash, the trapezoid and its settling), the
  Gauss-Markov and random-walk states over the gap and the dwell
  (:mod:`gyrocompass.core.physics.dwell_noise`), the white noise, the Earth rate through the
  stage's tilt and the mount (:meth:`~gyrocompass.devices.sim.world.SimWorld.input_rate_deg_s`
  on every run's truth at once), scale factor, g-sensitivity, ramp, turn-on bias, the
  temperature, its readings and the accelerometer's mean, the lab's spikes and bias steps where
  it has them (:mod:`gyrocompass.core.physics.disturbances`, drawn from each run's seed);
- **the estimator**: the GLS of :mod:`gyrocompass.core.estimation.gls`, through the very code a
  live run uses: the recursive whitening of :class:`~gyrocompass.core.estimation.whitening.DwellWhitening`
  (the factor of the noise covariance) and the fit of :func:`~gyrocompass.core.estimation.gls_fit.fit_grams`,
  all over the run axis.  Where a run's fit needs ``best``'s screening (a dwell's whitened
  residual beyond :data:`~gyrocompass.core.estimation.gls.OUTLIER_SIGMA`, or the variance
  factor high enough for the bias-step search), that run is handed to a
  :class:`~gyrocompass.core.estimation.gls.BestEstimator` that adopts the batch's state of it for
  that fit, and keeps the run if it leaves a dwell out or finds a step (else the run goes back to
  the batch): the screening has one implementation, and so have the reported 2-sigma
  (:func:`~gyrocompass.core.estimation.gls_fit.reported_var_rad2`) and the fit's diagnostics
  (:meth:`~gyrocompass.core.estimation.gls.GLSFit.diagnostics`);
- **the paper's EKF** (``--estimator paper-ekf``): eqs. (4)-(6) over the run axis through
  :func:`~gyrocompass.core.estimation.kalman.kalman_update_runs`, which the per-run filters call as
  a batch of one; its checks as the per-run seek makes them (the innovation test, the batch refit
  of the same pairs, its sums accumulated over the run axis by ``batch-gn``'s own
  :class:`~gyrocompass.core.estimation.batch.HeadingSums` and fitted once per run at the end by
  ``batch-gn`` itself, and the mirror);
- **the protocols**: the seek, ``best``'s quarter-turn start while the quadrant is open or the
  EKF's stated prior, then the axis turned to the estimated east; and indexing
  (:mod:`gyrocompass.experiments.indexing`: its N positions in their fixed order, ``best``'s fit,
  nothing steering); each with the time budget of :meth:`~gyrocompass.experiments.base.Experiment.measure_dwell`
  (no pair started that would end past it).

Tested against :func:`~.runs.run_one` on the same seeds (``tests/campaigns/test_batched.py``):
the same pairs, the same headings and 2-sigmas to 1e-6 deg.  What it does not do, and the
per-run path does (:func:`unsupported` says which applies, and ``montecarlo`` then runs the
runs one at a time): a sweep prior, a 2-sigma target, another estimator than these two or
further ones scored, the full-rate simulator, a protocol other than the seek and indexing.
Its results leave out what the summary does not read: the tilt's summary (the compensation
itself is done).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Sequence
from dataclasses import replace
from types import SimpleNamespace
from typing import Any, cast

import numpy as np
import pyarrow as pa

from gyrocompass.analysis.scoring import score
from gyrocompass.core.conventions import DEG_PER_RAD, RAD_PER_DEG
from gyrocompass.core.estimation.estimator_registry import ESTIMATORS, make_estimator
from gyrocompass.core.estimation.gls import (MAX_STEPS, OUTLIER_SIGMA, SCREEN_FROM_DWELLS, STEP_EVERY, STEP_TRIGGER_SE,
                                             BestEstimator, GLSFit, report_fields)
from gyrocompass.core.estimation.gls_fit import NU0, fit_grams, reported_var_rad2, residuals
from gyrocompass.core.estimation.heading import HeadingReport
from gyrocompass.core.estimation.kalman import kalman_update_runs
from gyrocompass.core.estimation.batch import BatchGNEstimator, HeadingSums, compensated_rate_rad_s
from gyrocompass.core.estimation.measurements import Dwell
from gyrocompass.core.estimation.paper_ekf import PaperEKFEstimator, measurement_model
from gyrocompass.core.physics.earth import differenced_rate_rad_s
from gyrocompass.core.estimation.whitening import DwellWhitening
from gyrocompass.core.physics.disturbances import spike_mean_deg_s
from gyrocompass.core.physics.dwell_noise import ou_dwell, ou_gap, walk_dwell
from gyrocompass.core.physics.gyro_model import markov_terms
from gyrocompass.core.physics.motion import trapezoid
from gyrocompass.core.physics.tilt import tilt_pickup_deg_s_per_g
from gyrocompass.devices.sim.accelerometer import ACCEL_NOISE_G, ACCEL_RATE_HZ
from gyrocompass.devices.sim.dwell_means import (dwell_bias_deg_s, gauss_markov_means, gyro_response_deg_s,
                                                 sample_span, temperature_mean_c, temperature_readings, walk_and_white)
from gyrocompass.devices.sim.world import SimWorld, Truth, settle_offset_deg
from gyrocompass.experiments.indexing import Indexing, IndexingConfig, indexing_result
from gyrocompass.experiments.seek import (Seek, SeekConfig, SeekResult, east_stage_angle_deg, mirror_check,
                                          no_heading_fields, seek_summary)

from gyrocompass.campaigns.results_dir import ChunkResult
from gyrocompass.campaigns.runs import RunResult, RunSpec, SpecRange
from gyrocompass.campaigns.summary import CampaignSummary
from gyrocompass.experiments.base import HEADING, next_pair_overruns

#: A chunk's runs stepped together at most.
BATCH = 1000
_COLUMNS = 6  # g cos, g sin, bias, temperature, direction, mean (no bias step: a run that finds one is handed over)


def chunk_runs(runs: int) -> int:
    """Runs per chunk on this engine: a quarter of the campaign (every worker of a small pool busy),
    50 to 1000 (a batch long enough to pay for its Python, short enough to balance)."""
    return min(1000, max(50, math.ceil(runs / 4)))


def unsupported(specs: Sequence[RunSpec]) -> str | None:
    """Why these runs cannot be stepped together (see the module notes), or None when they can."""
    if not specs:
        return "no runs"
    first = specs[0]
    cfg = first.config
    indexing = issubclass(first.experiment, Indexing) and isinstance(cfg, IndexingConfig)
    if not indexing and not (issubclass(first.experiment, Seek) and isinstance(cfg, SeekConfig)):
        return "only the seek and indexing are batched"
    if isinstance(cfg, SeekConfig):
        if ESTIMATORS.get(cfg.estimator) not in (BestEstimator, PaperEKFEstimator) or first.estimators:
            return "only best and the paper's EKF, each scored alone, are batched"
        if cfg.prior != "stated" or cfg.target_two_sigma_deg is not None:
            return "a sweep prior or a 2-sigma target is not batched"
    rig = first.rig
    spec = rig.sensor
    shortest = min(cfg.dwell_s, getattr(cfg, "start_dwell_s", None) or cfg.dwell_s)
    if shortest * spec.temperature_rate_hz < 2.0 or shortest * spec.sample_rate_hz < 2.0:
        return "dwells shorter than two temperature readings are not batched"
    if rig.stage.settle_amplitude_deg == 0.0 and cfg.settle_s == 0.0:
        return "a stage without settling and no settle time is not batched"
    truth = replace(rig.truth, heading_of_zero_deg=0.0)
    for s in specs:
        r = s.rig
        if s.full_rate:
            return "the full-rate simulator is not batched"
        if (s.experiment is not first.experiment or not (s.config is cfg or s.config == cfg)
                or s.estimators != first.estimators or r.sensor != rig.sensor or r.stage != rig.stage
                or r.environment != rig.environment or r.spikes != rig.spikes
                or replace(r.truth, heading_of_zero_deg=0.0) != truth):
            return "the runs differ in more than their seed and true heading"
    return None


class _Batch:
    """The state of a batch of seeks (see the module notes): every attribute an array over runs."""

    def __init__(self, first: RunSpec, seeds: list[int], headings_deg: list[float]) -> None:
        cfg = cast(Any, first.config)  # a SeekConfig or an IndexingConfig
        rig = first.rig
        # indexing: N positions in a fixed order, best's fit, nothing steers (experiments/indexing.py)
        self.indexing: Indexing | None = Indexing(cfg) if isinstance(cfg, IndexingConfig) else None
        self.start_dwell_s = getattr(cfg, "start_dwell_s", None)
        #: the name its results go by: the seek's estimator's, or the protocol's (run_one's)
        self.name = first.experiment.name if self.indexing is not None else cfg.estimator
        self.cfg, self.rig = cfg, rig
        self.spec = spec = rig.sensor
        R = self.R = len(seeds)
        self.headings_deg = headings_deg
        self.seeds = [int(x) for x in seeds]
        self.seek = Seek.scoring(cfg, [cfg.estimator]) if self.indexing is None else None
        self.tuning = (self.seek or self.indexing).tuning  # type: ignore[union-attr]
        # how many dwells a run can hold: the budget over the shortest pair (no move, no settling
        # beyond the settle time), and a pair more
        shortest = min(cfg.dwell_s, self.start_dwell_s or cfg.dwell_s)
        self.D = D = 2 * (int(cfg.duration_s // (2.0 * (shortest + cfg.settle_s))) + 2)
        tau, sd = markov_terms(spec)
        self.tau, self.var = tau, sd * sd
        k = self.k = tau.size
        # every run's random streams, in the order the per-run simulator draws them
        per_dwell = 3 * k + 5  # the noise states, the walk, the white noise, then the temperature reading
        gyro = np.empty((R, 1 + k + D * per_dwell))
        stage = np.empty((R, D + 2))
        accel = np.empty((R, D, 3))
        for i, seed in enumerate(seeds):
            g_seed, s_seed, a_seed = np.random.SeedSequence(seed).spawn(3)
            gyro[i] = np.random.default_rng(g_seed).standard_normal(gyro.shape[1])
            stage[i] = np.random.default_rng(s_seed).standard_normal(stage.shape[1])
            accel[i] = np.random.default_rng(a_seed).standard_normal((D, 3))
        self.turn_on = spec.bias_deg_s + spec.turn_on_bias_sd_deg_s * gyro[:, 0]
        self.x = gyro[:, 1 : 1 + k] * sd
        self.z = gyro[:, 1 + k :].reshape(R, D, per_dwell)
        self.stage_z, self.accel_z = stage, accel
        self.b = np.zeros(R)
        self.t_state = np.zeros(R)
        # the world: every run's truth at once (only its heading differs)
        tr = rig.truth
        truth = SimpleNamespace(latitude_deg=tr.latitude_deg, stage_tilt_deg=tr.stage_tilt_deg,
                                stage_tilt_azimuth_deg=tr.stage_tilt_azimuth_deg,
                                mount_elevation_deg=tr.mount_elevation_deg,
                                heading_of_zero_deg=np.array(headings_deg, dtype=float))
        self.world = SimWorld(cast(Truth, truth), rig.environment)
        # the stage: commanded and actual angles, the last move
        self.motor = np.zeros(R)
        self.actual = np.zeros(R)
        self.last_dir = np.zeros(R)
        self.n_moves = np.zeros(R, dtype=np.int64)
        self.mv_t0 = np.full(R, -math.inf)  # the last move's start (none yet: at rest at 0)
        self.mv_start = np.zeros(R)
        self.mv_end = np.zeros(R)
        self.mv_motion = np.zeros(R)
        self.now = np.zeros(R)
        # the estimator
        self.white = DwellWhitening(cfg.noise_model, _COLUMNS, R, capacity=D)
        self.W = np.zeros((R, D, _COLUMNS))
        self.G = self.white.G
        self.dwells = np.zeros((R, D, 7))  # as the per-run estimator stores them
        self.n = 0
        self.gls_moves = np.zeros(R, dtype=np.int64)
        self.distinct = np.zeros(R, dtype=np.int64)
        self.handed: dict[int, BestEstimator] = {}
        # the protocol
        self.reference = np.zeros(R)
        self.plus_deg = np.zeros(R)
        self.starting = np.ones(R, dtype=bool)  # the first pair is the steering estimator's own
        self.pair_ended = np.zeros(R)
        self.done = np.zeros(R, dtype=bool)
        self.pairs = np.zeros(R, dtype=np.int64)
        self.steps: list[tuple[np.ndarray, ...]] = []  # per pair: who has a heading, t, heading, sd (deg)
        self.finals: list[dict[str, Any] | None] = [None] * R
        self.fits: Any = None
        # the paper's EKF (eqs. 4-6) where it reports and steers, from the stated prior; its
        # pairs kept for the batch refit of the checks (batch-gn, at the end)
        self.ekf = self.indexing is None and ESTIMATORS[cfg.estimator] is PaperEKFEstimator
        if self.ekf:
            tun = self.tuning
            prior = cfg.prior_heading_deg * RAD_PER_DEG
            self.ekf_x = np.zeros((R, 2))
            self.ekf_x[:, 0] = prior
            self.ekf_P = np.zeros((R, 2, 2))
            self.ekf_P[:, 0, 0] = (cfg.prior_sd_deg * RAD_PER_DEG) ** 2
            self.ekf_P[:, 1, 1] = tun.delta_b_prior_var_rad2_s2
            self.ekf_stage = np.zeros(R)  # the filter's own stage angle: the rotations summed, rad
            self.nis: list[np.ndarray] = []
            counts: Any = np.zeros(R, dtype=np.int64)  # the sums of every run: arrays where one run's are numbers
            zeros: Any = np.zeros(R)
            self.refit_sums = HeadingSums(counts, zeros, zeros.copy(), zeros.copy(), zeros.copy(), zeros.copy())
            self.plus_deg = east_stage_angle_deg(np.zeros(R), self.ekf_x[:, 0] * DEG_PER_RAD)
            self.starting = np.zeros(R, dtype=bool)
        self.rep_rad = np.zeros(R)  # the reported heading (rad) and its variance after the last pair
        self.rep_var = np.zeros(R)
        self.rep_ok = np.zeros(R, dtype=bool)

    # ------------------------------------------------------------------ the rig
    def _angle_at(self, t: np.ndarray) -> np.ndarray:
        """The shaft's true angle at ``t``, every move settled by then (:class:`~gyrocompass.devices.sim.world._Move`'s
        last phase: the move's distance from its start, and the decaying settling oscillation)."""
        st = self.rig.stage
        moved = np.isfinite(self.mv_t0)
        sign = np.where(self.mv_end >= self.mv_start, 1.0, -1.0)
        ang = self.mv_start + sign * np.abs(self.mv_end - self.mv_start)
        if st.settle_amplitude_deg:
            s = np.where(moved, (t - self.mv_t0) - self.mv_motion, 0.0)
            ang = ang + settle_offset_deg(s, st.settle_amplitude_deg, st.settle_time_constant_s, st.settle_frequency_hz)
        return np.where(moved, ang, 0.0)

    def _move_to(self, target_deg: np.ndarray) -> None:
        """:meth:`~gyrocompass.devices.sim.stage.SimStage.move_to` and the wait for its end, every run."""
        st = self.rig.stage
        target = np.round(target_deg / st.step_deg) * st.step_deg
        delta = target - self.motor
        moving = delta != 0
        if not moving.any():
            return
        direction = np.copysign(1.0, delta)
        start = self._angle_at(self.now)
        error = st.stage_position_sd_deg * self.stage_z[np.arange(self.R), self.n_moves]
        backlash = np.where((self.last_dir != 0.0) & (direction != self.last_dir), -direction * st.backlash_deg, 0.0)
        actual = self.actual + delta + error + backlash
        t_acc, t_flat, _ = trapezoid(actual - start, st.speed_deg_s, st.accel_deg_s2)
        t_motion = 2 * t_acc + t_flat
        t_end = self.now + t_motion + (5.0 * st.settle_time_constant_s if st.settle_amplitude_deg else 0.0)
        self.mv_t0 = np.where(moving, self.now, self.mv_t0)
        self.mv_start = np.where(moving, start, self.mv_start)
        self.mv_end = np.where(moving, actual, self.mv_end)
        self.mv_motion = np.where(moving, t_motion, self.mv_motion)
        self.actual = np.where(moving, actual, self.actual)
        self.motor = np.where(moving, target, self.motor)
        self.last_dir = np.where(moving, direction, self.last_dir)
        self.n_moves += moving
        remaining = t_end - self.now
        self.now = np.where(moving & (remaining > 0), self.now + remaining, self.now)

    def _dwell(self, j: int, dwell_s: np.ndarray) -> dict[str, np.ndarray]:
        """:meth:`~gyrocompass.devices.sim.dwell_means.FastSimRig.dwell_summary`: dwell ``j`` of
        every run, ``dwell_s`` long."""
        spec, k = self.spec, self.k
        t_start = self.now
        self.now = self.now + dwell_s
        t_end = t_start + dwell_s
        true_angle = self._angle_at(t_start)
        fs = spec.sample_rate_hz
        _, _, n, t1, t2, T = sample_span(t_start, t_end, 0.0, fs)
        z = self.z[:, j]
        # the Gauss-Markov states over the gap since the last dwell, then over this one
        gap = np.maximum(t1 - self.t_state, 0.0)
        a_gap, innov_gap = ou_gap(self.tau, self.var, np.round(gap, 9)[:, None])  # the per-run cache's key
        a, c, l11, l21, l22 = ou_dwell(self.tau, self.var, T[:, None])
        gm = gauss_markov_means(self.x, (a_gap, innov_gap), (a, c, l11, l21, l22), z[:, :k], z[:, k : 2 * k],
                                z[:, 2 * k : 3 * k])
        share, self.b, white = walk_and_white(self.b, gap, n, T, z[:, 3 * k], z[:, 3 * k + 1], z[:, 3 * k + 2],
                                              z[:, 3 * k + 3], walk_dwell(spec.rrw_deg_s_rts**2, T), spec)
        noise = gm + share + white
        self.t_state = t2
        env = self.world.environment
        x = self.world.input_rate_deg_s(true_angle, np.zeros(self.R), spec.cross_axis_sensitivity,
                                        spec.g_sensitivity_deg_s_per_g)
        spikes = self.rig.spikes
        if spikes.on:  # each run's own spikes and steps (their times drawn from its seed), as the samples hold them
            x = x + np.array([spike_mean_deg_s(spikes, seed, a, b + 1.0 / fs)
                              for seed, a, b in zip(self.seeds, t1.tolist(), t2.tolist())])
        xs = gyro_response_deg_s(x, spec)
        bias = dwell_bias_deg_s(self.turn_on, t1, t2, 0.0, spec, env)
        r1, r2, m = temperature_readings(t1, t2, 0.0, spec)
        temp = temperature_mean_c(r1, r2, m, z[:, 3 * k + 4], spec, env)
        mean = xs + bias + noise
        # the accelerometer's mean over the dwell: the specific force along the axis, its noise
        n_acc = max(1, int(float(dwell_s[0]) * ACCEL_RATE_HZ)) if np.all(dwell_s == dwell_s[0]) else None
        scale = (ACCEL_NOISE_G / math.sqrt(n_acc) if n_acc is not None else
                 ACCEL_NOISE_G / np.sqrt(np.maximum(1, (dwell_s * ACCEL_RATE_HZ).astype(np.int64))))
        accel_x = self.world.specific_force_g(true_angle)[0] + scale * self.accel_z[:, j, 0]
        return {"t1": t1, "t2": t2, "angle": self.motor.copy(), "mean": mean, "temp": temp, "n": n, "m": m,
                "accel_x": accel_x}

    # ------------------------------------------------------------------ the estimator
    def _add_dwell(self, d: dict[str, np.ndarray], angle_rad: np.ndarray) -> None:
        """:meth:`~gyrocompass.core.estimation.gls.GLSEstimator.add_dwell`, every run."""
        n = self.n
        duration = np.maximum(d["t2"] - d["t1"], 1e-6)
        mean = d["rate"] * math.pi / 180.0
        v = np.stack([np.cos(angle_rad), np.sin(angle_rad), np.ones(self.R),
                      d["temp"] - self.cfg.noise_model.spec.temp_ref_c, np.zeros(self.R), mean], axis=1)
        self.W[:, n] = self.white.add(d["t1"], duration, v)
        self.dwells[:, n] = np.stack([d["t1"], duration, angle_rad, d["temp"], mean, np.ones(self.R),
                                      np.zeros(self.R)], axis=1)
        self.n = n + 1

    def _distinct_angles(self) -> np.ndarray:
        """How many distinct stage angles each run's dwells stand at (the fit needs three)."""
        a = np.sort(np.round(self.dwells[:, : self.n, 2] % (2 * math.pi), 6), axis=1)
        return 1 + np.sum(np.diff(a, axis=1) != 0, axis=1)

    def _fit(self) -> None:
        """Every run's fit after the pair; runs whose fit needs the screening handed over."""
        n = self.n
        if np.any(self.distinct < 3):
            self.distinct = self._distinct_angles()
        stage_var = math.radians(self.cfg.stage_position_sd_deg) ** 2 * self.gls_moves / 3.0
        f = fit_grams(self.G, np.full(self.R, n), self.tuning.amplitude_rad_s, stage_var, self.distinct >= 3)
        self.fits = f
        if n >= SCREEN_FROM_DWELLS:
            live = f.valid & ~self.done
            flag = np.zeros(self.R, dtype=bool)
            if n % STEP_EVERY == 0 and MAX_STEPS > 0:
                dof = np.maximum(f.dof - NU0, 1.0)
                flag |= f.variance_factor > 1.0 + STEP_TRIGGER_SE * np.sqrt(2.0 / dof)
            e = residuals(self.W, self.G, f, self.tuning.amplitude_rad_s, n)
            flag |= np.max(np.abs(e), axis=1) > OUTLIER_SIGMA
            for r_f in np.flatnonzero(live & flag).tolist():
                if r_f not in self.handed:
                    self._hand_over(r_f)
                    est = self.handed[r_f]
                    est.fit()  # the screening: nothing left out and no step found leaves the batch's fit
                    if not (est.excluded or est.steps):
                        del self.handed[r_f]
        var = reported_var_rad2(f.heading_var_rad2, np.where(f.valid, f.dof, 1.0), f.ambiguous, f.other_heading_rad,
                                f.heading_rad)
        self.rep_rad, self.rep_var, self.rep_ok = f.heading_rad.copy(), var, f.valid.copy()
        for r, est in self.handed.items():
            got = est.estimate()
            self.rep_ok[r] = got is not None
            if got is not None:
                self.rep_rad[r], self.rep_var[r] = got.heading_rad, got.var_rad2

    def _hand_over(self, r: int) -> None:
        """Run ``r`` goes on with ``best`` itself, from where the batch has it (it screens the
        dwells; where it leaves none out and finds no step, the run goes back to the batch)."""
        c = self.cfg
        est = BestEstimator(self.tuning, model=c.noise_model, stage_position_sd_deg=c.stage_position_sd_deg)
        if self.indexing is not None:
            est.start(0.0, math.pi**2, 0.0)  # as the indexing starts it
        else:
            est.start(c.prior_heading_deg * RAD_PER_DEG, (c.prior_sd_deg * RAD_PER_DEG) ** 2, 0.0)
        est.adopt(self.dwells[r, : self.n].tolist(), self.W[r, : self.n], self.white.take(r), int(self.gls_moves[r]))
        self.handed[r] = est

    # ------------------------------------------------------------------ the protocol
    def run(self) -> None:
        """Every run's pairs until its budget (see the module notes)."""
        c = self.cfg
        k_tilt = tilt_pickup_deg_s_per_g(c.latitude_deg, c.sensor.g_sensitivity_deg_s_per_g)
        j = 0
        if self.indexing is not None:
            self.starting[:] = False
        while not self.done.all():
            if j + 2 > self.D:
                raise RuntimeError("batched seek: a run outgrew its dwells (a bug)")
            dwell_s = self._dwell_lengths_s()
            pair = []
            if self.indexing is not None:  # the fixed schedule: the j-th dwell of every run at the same angle
                targets = (np.full(self.R, self.indexing.angle_deg(j)), np.full(self.R, self.indexing.angle_deg(j + 1)))
            else:
                targets = (self.plus_deg, (self.plus_deg + 180.0) % 360.0)
            for target in targets:
                self._move_to(target)
                if c.settle_s > 0:
                    self.now = self.now + c.settle_s
                d = self._dwell(j, dwell_s)
                j += 1
                d["rate"] = d["mean"] - k_tilt * d["accel_x"] if c.tilt_compensation else d["mean"]
                pair.append(d)
            plus, minus = pair
            # the tracker: the rotation to this pair, then the estimator takes both dwells
            rotation = (plus["angle"] - self.reference + 180.0) % 360.0 - 180.0
            self.reference = plus["angle"]
            active = ~self.done
            if self.ekf:
                self._ekf_pair(rotation, plus, minus, active)
                self._pair_done(plus, minus, dwell_s, active)
                continue
            if self.indexing is not None:
                rotation = np.full(self.R, 180.0)  # it predicts over a half turn every pair
            self.gls_moves += np.where(rotation != 0.0, 2, 0)
            angle_rad = plus["angle"] * RAD_PER_DEG
            self._add_dwell(plus, angle_rad)
            self._add_dwell(minus, angle_rad + math.pi)
            for r, est in self.handed.items():
                if active[r]:
                    est.predict(float(rotation[r]) * RAD_PER_DEG)
                    for d, ang in ((plus, angle_rad[r]), (minus, angle_rad[r] + math.pi)):
                        est.add_dwell(Dwell(float(d["t1"][r]), float(d["t2"][r]), float(d["angle"][r]),
                                            float(d["rate"][r]), float(d["temp"][r]), int(d["n"][r]), int(d["m"][r])),
                                      float(ang))
            self._fit()
            self.pairs += active
            if self.indexing is not None:  # nothing steers
                self._pair_done(plus, minus, dwell_s, active)
                continue
            # the steering: a quarter turn on while the quadrant is open, else the estimated east
            f = self.fits
            open_ = ~f.valid | f.ambiguous
            for r, est in self.handed.items():
                fit = est.fit()
                open_[r] = fit is None or fit.ambiguous
            east = east_stage_angle_deg(self.reference, (self.rep_rad + self.reference * RAD_PER_DEG) * DEG_PER_RAD)
            self.plus_deg = np.where(open_, (self.reference + 90.0) % 360.0, east)
            self.starting = open_
            self._pair_done(plus, minus, dwell_s, active)

    def _dwell_lengths_s(self) -> np.ndarray:
        """Every run's dwell for its next pair: the start's where it is still starting, s."""
        c = self.cfg
        return np.where(self.starting & (self.start_dwell_s is not None), self.start_dwell_s or c.dwell_s, c.dwell_s)

    def _pair_done(self, plus: dict[str, np.ndarray], minus: dict[str, np.ndarray], dwell_s: np.ndarray,
                   active: np.ndarray) -> None:
        """The record of the pair (as HeadingReport.heading_deg and .sd_deg) and the budget of
        :meth:`~gyrocompass.experiments.base.Experiment.measure_dwell`."""
        c = self.cfg
        self.steps.append((active & self.rep_ok, minus["t2"], (self.rep_rad * DEG_PER_RAD + 180.0) % 360.0 - 180.0,
                           np.sqrt(self.rep_var) * DEG_PER_RAD))
        ending = active & next_pair_overruns(self.now, self.pair_ended, 0.0, dwell_s, self._dwell_lengths_s(),
                                             c.duration_s)
        self.pair_ended = self.now.copy()
        for r_end in np.flatnonzero(ending).tolist():
            self.finals[r_end] = self._result(r_end)
        self.done |= ending

    def _ekf_pair(self, rotation_deg: np.ndarray, plus: dict[str, np.ndarray], minus: dict[str, np.ndarray],
                  active: np.ndarray) -> None:
        """:class:`~gyrocompass.core.estimation.paper_ekf.PaperEKFEstimator` over the pair, every
        run: eq. (5) over the rotation, eq. (6) with the differenced rate (eq. 3) and the
        temperature difference, the one Kalman update (:func:`~gyrocompass.core.estimation.kalman.kalman_update_runs`);
        the batch refit's sums (:class:`~gyrocompass.core.estimation.batch.HeadingSums`, batch-gn's
        own update over the run axis); then the steering to the filter's east."""
        tun = self.tuning
        rot = rotation_deg * RAD_PER_DEG
        self.ekf_x[:, 0] += rot
        self.ekf_P = self.ekf_P + tun.process_noise
        self.ekf_stage = self.ekf_stage + rot
        d_omega = differenced_rate_rad_s(plus["rate"] * RAD_PER_DEG, minus["rate"] * RAD_PER_DEG)
        d_temp = 0.5 * (plus["temp"] - minus["temp"])
        theta = tun.theta_c_per_rad_s
        use_temp = theta is not None and bool(np.all(np.isfinite(d_temp)))
        h, H = measurement_model(tun, self.ekf_x, use_temp)
        y = (np.stack([d_omega, d_temp], axis=1) if use_temp else d_omega[:, None]) - h
        x_new, P_new, _, nis = kalman_update_runs(self.ekf_x, self.ekf_P, y, H, tun.measurement_noise(use_temp))
        keep = active[:, None]
        self.ekf_x = np.where(keep, x_new, self.ekf_x)
        self.ekf_P = np.where(keep[:, :, None], P_new, self.ekf_P)
        self.nis.append(nis)
        # the batch refit's sums of the pairs (batch-gn's update), the done runs' left as they were
        z = compensated_rate_rad_s(d_omega, d_temp, theta)
        sums = self.refit_sums
        before = [np.copy(getattr(sums, k)) for k in ("n", "szz", "c", "s", "c2", "s2")]
        sums.add(plus["angle"] * RAD_PER_DEG, z)
        for k, old in zip(("n", "szz", "c", "s", "c2", "s2"), before):
            setattr(sums, k, np.where(active, getattr(sums, k), old))
        self.rep_rad = (self.ekf_x[:, 0] - self.ekf_stage + math.pi) % (2.0 * math.pi) - math.pi
        self.rep_var = np.maximum(self.ekf_P[:, 0, 0], 0.0)
        self.rep_ok = np.ones(self.R, dtype=bool)
        self.pairs += active
        axis_deg = (self.ekf_x[:, 0] + (self.reference * RAD_PER_DEG - self.ekf_stage)) * DEG_PER_RAD
        self.plus_deg = east_stage_angle_deg(self.reference, axis_deg)

    def _ekf_result_fields(self, r: int, rep: HeadingReport) -> dict[str, Any]:
        """The result's fields for run ``r`` with the paper's EKF reported: its checks against its
        innovations and against the batch refit of the same pairs (batch-gn from the batch's sums,
        fitted here once, as the per-run seek fits it at the end), and the mirror check."""
        c = self.cfg
        refit = make_estimator("batch-gn", self.tuning, model=c.noise_model, stage_position_sd_deg=c.stage_position_sd_deg)
        refit.start(c.prior_heading_deg * RAD_PER_DEG, (c.prior_sd_deg * RAD_PER_DEG) ** 2, 0.0)
        assert isinstance(refit, BatchGNEstimator)
        refit.adopt(self.refit_sums.run(r))
        k = int(self.pairs[r])
        nis = [float(v[r]) for v in self.nis[:k]]
        dof = 1 if self.tuning.theta_c_per_rad_s is None else 2
        fields = seek_summary((c.estimator, rep), rep, refit.estimate(), nis, dof)
        assert self.seek is not None
        fields.update(mirror_check(refit, fields.get("warning")))
        return fields

    def step_rows(self) -> tuple[np.ndarray, ...]:
        """Every pair's estimate of every run (pairs x runs): whether there is one, the time
        (s), heading, sd, the run's true heading, the error (deg)."""
        ok, t, v, sd = (np.stack(c) for c in zip(*self.steps))
        ref = np.array([f.get("true_heading_deg", math.nan) if f else math.nan for f in self.finals])
        return ok, t, v, sd, ref, (v - ref + 180.0) % 360.0 - 180.0

    def _result(self, r: int) -> dict[str, Any]:
        """Run ``r``'s result as :meth:`~gyrocompass.experiments.seek.Seek.result` gives it."""
        rep = HeadingReport(float(self.rep_rad[r]), float(self.rep_var[r])) if self.rep_ok[r] else None
        if self.indexing is not None:
            fields = None if rep is None else report_fields(rep, self._diagnostics(r), 0.0)
            done = indexing_result(int(self.pairs[r]), float(self.now[r]), self.cfg.positions, fields)
            return score(done.as_dict(), self.headings_deg[r])
        name = self.cfg.estimator
        if self.ekf and rep is not None:
            fields = self._ekf_result_fields(r, rep)
            result = SeekResult(pairs=int(self.pairs[r]), elapsed_s=float(self.now[r]), **fields).as_dict()
            return score(result, self.headings_deg[r])
        fields = seek_summary(None if rep is None else (name, rep), None, None, [], 1)
        if rep is None:
            fields.update(no_heading_fields(name))
        else:
            assert self.seek is not None
            fields.update(self.seek.diagnosed(self._diagnostics(r), fields.get("warning"), 0.0))
        result = SeekResult(pairs=int(self.pairs[r]), elapsed_s=float(self.now[r]), **fields).as_dict()
        return score(result, self.headings_deg[r])

    def _diagnostics(self, r: int) -> dict[str, Any]:
        """:meth:`~gyrocompass.core.estimation.gls.GLSEstimator.diagnostics` of run ``r`` (nothing left
        out and no step: a run where best finds either is its own)."""
        if r in self.handed:
            return self.handed[r].diagnostics()
        fit = GLSFit.of_run(self.fits, r)
        assert fit is not None  # a run with a heading has a fit
        return {**fit.diagnostics(), "excluded_dwells": 0, "excluded_dwell_starts_s": [], "bias_step_starts_s": []}


def run_batch(specs: Sequence[RunSpec]) -> list[RunResult]:
    """Run these specs together (:func:`unsupported` must be None for them), in batches of
    :data:`BATCH`; each run's result as :func:`~.runs.run_one` gives it."""
    out: list[RunResult] = []
    for index, seeds, batch, each in _batches(specs):
        name = batch.name
        ok, t, v, sd, ref, err = batch.step_rows()
        for r, (i, seed) in enumerate(zip(index, seeds)):
            final = batch.finals[r]
            assert final is not None
            k = ok[:, r]
            rows = np.stack([t[k, r], v[k, r], sd[k, r], np.full(int(k.sum()), ref[r]), err[k, r]], axis=1)
            out.append(RunResult(i, seed, {name: final}, {name: rows.tolist()}, each))
    return out


def _batches(specs: Sequence[RunSpec]):
    """Each batch of :data:`BATCH` runs run: their indices and seeds, the batch, the seconds a run
    took.  A :class:`~.runs.SpecRange` gives its runs' seeds and headings without making their specs."""
    if not len(specs):
        return
    first = specs[0]
    why = unsupported([first])
    if why is not None:
        raise ValueError(f"the batched engine cannot run these: {why}")
    if isinstance(specs, SpecRange):
        drawn = [specs.seed_and_heading(i) for i in range(specs.start, specs.stop)]
        index = list(range(specs.start, specs.stop))
        seeds = [s for s, _ in drawn]
        headings = [first.rig.truth.heading_of_zero_deg if h is None else h for _, h in drawn]
    else:
        if unsupported(list(specs)) is not None:
            raise ValueError(f"the batched engine cannot run these: {unsupported(list(specs))}")
        index = [s.index for s in specs]
        seeds = [s.rig.seed for s in specs]
        headings = [s.rig.truth.heading_of_zero_deg for s in specs]
    for lo in range(0, len(seeds), BATCH):
        start = time.perf_counter()
        batch = _Batch(first, seeds[lo : lo + BATCH], headings[lo : lo + BATCH])
        batch.run()
        yield index[lo : lo + BATCH], seeds[lo : lo + BATCH], batch, (time.perf_counter() - start) / batch.R


def run_chunk_batched(specs: Sequence[RunSpec]) -> ChunkResult:
    """:func:`~.results_dir.run_chunk_tables` of the batched engine: a chunk's two tables and
    its summary, built from the batch's arrays."""
    start = time.perf_counter()
    steps, finals = [], []
    acc = CampaignSummary(specs[0].experiment.name, HEADING)
    for index_list, seed_list, batch, _ in _batches(specs):
        name = batch.name
        ok, t, v, sd, ref, err = batch.step_rows()
        pair, run = np.nonzero(ok)  # pair by pair, then run by run: the per-run tables' order
        order = np.lexsort((pair, run))
        pair, run = pair[order], run[order]
        index = np.array(index_list, dtype=np.int64)
        seeds = np.array(seed_list, dtype=np.uint64)
        step = np.concatenate([np.arange(int(n)) for n in ok.sum(axis=0)]) if ok.any() else np.zeros(0, np.int64)
        steps.append(pa.table({"run": index[run], "seed": pa.array(seeds[run], type=pa.uint64()),
                               "estimator": [name] * run.size, "step": step, "t_s": t[pair, run],
                               "estimate": v[pair, run], "sd": sd[pair, run], "truth": ref[run],
                               "error": err[pair, run]}))
        docs = [json.dumps(f, allow_nan=True) for f in batch.finals]
        finals.append(pa.table({"run": index, "seed": pa.array(seeds, type=pa.uint64()),
                                "estimator": [name] * batch.R, "json": docs}))
    steps_table, finals_table = pa.concat_tables(steps), pa.concat_tables(finals)
    acc.add_tables(steps_table, finals_table)  # as a resumed campaign reads the chunk back: the same sums
    return ChunkResult(steps_table, finals_table, acc, len(specs), time.perf_counter() - start)
