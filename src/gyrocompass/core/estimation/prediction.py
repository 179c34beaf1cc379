"""How accurate can north finding get, and how fast: the prediction behind ``gyrocompass predict``.

For a schedule of positions (the one an experiment declares:
:attr:`~gyrocompass.experiments.base.Experiment.prediction_schedule`), a dwell, a dead time (slew
plus settling) and a time budget it gives, at the end of every cycle:

- ``heading_two_sigma_deg``: the schedule's own estimator as the paper predicts it (section 2.4):
  ``two-position`` (the seek: a reversal pair, once at east): the ``paper-ekf`` covariance
  recursion (eqs. 5-6) at the optimum ``psi = 90 deg`` with Q and R from the noise model;
  ``four-position`` (N, E, S, W): the closed form ``AVAR(T) / (2 A^2 K)`` for K sets;
  ``sweep``: eq. (12) with ``sigma^2 = AVAR(T) / 2``;
- ``cramer_rao_two_sigma_deg``: the Cramer-Rao bound for the same schedule under the full noise
  model (:func:`~.bounds.cramer_rao_sequence`);
- ``allan_two_sigma_deg``: the two-position Allan form ``sigma_A(T) / (A sqrt(2K))``;
- for the two-position schedule, ``quarter_turn_start_cramer_rao_two_sigma_deg``: the bound of the
  schedule ``best`` actually runs, its first two pairs at 45 and 135 deg from east (a typical
  start: it cannot hold east before it knows where east is), then at east;
- ``white_limit_two_sigma_deg``: the limit of any one-axis method, ``2 N / (A sqrt(t))``, the
  sensing axis at east for the whole time ``t`` with no dead time (N the angle random walk);
- the Riccati steady state (eq. 10), the times to reach 5, 2 and 1 deg, the optimal dwell, and
  for the four-position schedule the Earth-rate filter's 2-sigma (section 4.1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gyrocompass.core.conventions import DEG_PER_RAD, RAD_PER_DEG
from gyrocompass.core.physics.earth import check_latitude_deg, horizontal_earth_rate_rad_s
from gyrocompass.core.estimation import bounds
from gyrocompass.core.estimation.earth_rate_filter import earth_rate_filter, earth_rate_tuning
from gyrocompass.core.estimation.noise_model import NoiseModel, paper_ekf_tuning
from gyrocompass.core.estimation.paper_ekf import PaperEKF
from gyrocompass.core.support.jsonable import json_safe

#: The schedules a prediction is made for.
SCHEDULES = ("two-position", "four-position", "sweep")
TARGETS_DEG = (5.0, 2.0, 1.0)
#: A heading 2-sigma at or above this says nothing: the heading could be anywhere.
NO_INFORMATION_DEG = 180.0
#: The most dwells a prediction takes: the bound needs their full n x n noise covariance
#: (20,000 dwells: 3.2 GB), and memory grows with the square.
MAX_DWELLS = 20_000


@dataclass
class Prediction:
    """What :func:`predict_accuracy` gives: the 2-sigma curves over time (the estimator's, the Cramer-Rao bound's, the Allan form's), the times to reach the targets, the optimal dwells and the steady state, with the source of every figure."""
    protocol: str
    latitude_deg: float
    dwell_s: float
    dead_time_s: float
    duration_s: float
    times_s: list
    heading_two_sigma_deg: list
    cramer_rao_two_sigma_deg: list
    allan_two_sigma_deg: list
    time_to_two_sigma_s: dict
    cramer_rao_time_to_two_sigma_s: dict
    optimal_dwell_s: float
    optimal_dwell_white_flicker_s: float
    steady_state_two_sigma_deg: float | None
    earth_rate_two_sigma_deg_s: list | None = None
    white_limit_two_sigma_deg: list | None = None
    quarter_turn_start_cramer_rao_two_sigma_deg: list | None = None
    sources: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)

    def as_dict(self) -> dict:
        """The prediction as plain JSON values (non-finite numbers as null; a heading 2-sigma of
        180 deg or more, which says no more than "anywhere on the circle", as null too)."""
        d = json_safe(self.__dict__)
        for key in ("heading_two_sigma_deg", "cramer_rao_two_sigma_deg", "allan_two_sigma_deg"):
            d[key] = [None if (v is None or v >= NO_INFORMATION_DEG) else v for v in d[key]]
        for key in ("earth_rate_two_sigma_deg_s", "white_limit_two_sigma_deg", "quarter_turn_start_cramer_rao_two_sigma_deg"):
            if d[key] is None:
                d.pop(key)
        if "quarter_turn_start_cramer_rao_two_sigma_deg" in d:
            d["quarter_turn_start_cramer_rao_two_sigma_deg"] = [
                None if (v is None or v >= NO_INFORMATION_DEG) else v for v in d["quarter_turn_start_cramer_rao_two_sigma_deg"]]
        return d


def _first_time(times, values, target) -> float | None:
    for t, v in zip(times, values):
        if math.isfinite(v) and v <= target:
            return float(t)
    return None


def predict_accuracy(
    model: NoiseModel,
    *,
    latitude_deg: float,
    schedule: str,
    dwell_s: float,
    dead_time_s: float,
    duration_s: float,
    stage_position_sd_deg: float = 0.005,
    protocol: str | None = None,
) -> Prediction:
    """Predict the heading accuracy of a schedule over time (see the module notes); ``protocol``
    names the experiment for the result (default: the schedule's name).

    Raises
    ------
    ValueError
        For an unknown schedule, latitude at a pole, a zero or negative dwell, or a budget that
        holds no complete cycle or more than :data:`MAX_DWELLS` dwells.
    """
    lat = check_latitude_deg(latitude_deg)
    if schedule not in SCHEDULES:
        raise ValueError(f"schedule={schedule!r} is unknown; use {', '.join(SCHEDULES)}")
    protocol = schedule if protocol is None else protocol
    if not (math.isfinite(dwell_s) and dwell_s > 0):
        raise ValueError(f"dwell_s={dwell_s} must be > 0 s")
    if not (math.isfinite(dead_time_s) and dead_time_s >= 0):
        raise ValueError(f"dead_time_s={dead_time_s} must be >= 0 s")
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration_s={duration_s} must be > 0 s")
    n_dwells = duration_s / (dwell_s + dead_time_s)
    if n_dwells > MAX_DWELLS:
        raise ValueError(f"a budget of {duration_s / 3600:g} h holds {n_dwells:.0f} dwells of {dwell_s:g} s; a prediction "
                         f"takes at most {MAX_DWELLS} (its bound needs their n x n noise covariance): shorten the "
                         f"budget or lengthen the dwell")
    a = float(horizontal_earth_rate_rad_s(lat * RAD_PER_DEG))
    avar = model.avar_rad2_s2(dwell_s)
    if not (math.isfinite(avar) and avar > 0):
        raise ValueError(f"{model.spec.name}: its noise model gives no Allan variance at the {dwell_s:g}-s dwell (no "
                         "angle random walk, bias instability or other noise term): a noiseless gyro has no error "
                         "bound to predict; give the sensor's measured noise")
    sources = {}
    if schedule == "two-position":
        sched = bounds.two_position_schedule(dwell_s, dead_time_s, duration_s)
        per_cycle = 2
        tun = paper_ekf_tuning(model, latitude_rad=lat * RAD_PER_DEG, dwell_s=dwell_s,
                               stage_position_sd_deg=stage_position_sd_deg)
        k = sched.starts_s.size // 2
        # the filter the seek runs, held at the optimum psi = 90 deg from a 1-sigma of 90 deg
        ekf = PaperEKF(tun, psi_rad=math.pi / 2, psi_var_rad2=(math.pi / 2) ** 2)
        with_temp = tun.theta_c_per_rad_s is not None
        H, Q, R = ekf.jacobian(), tun.process_noise, tun.measurement_noise(with_temp)
        seq = bounds.ekf_covariance_sequence(ekf.P, H, Q, R, k)
        heading_var = seq[:, 0, 0]
        # without the temperature row delta_b stays at zero: the steady state is psi's alone
        n_obs = 2 if with_temp else 1
        try:
            _, p_ss = bounds.riccati_steady_state(H[:, :n_obs], Q[:n_obs, :n_obs] + 1e-30 * np.eye(n_obs), R)
            steady = 2 * math.sqrt(p_ss[0, 0]) * DEG_PER_RAD
        except ValueError:
            steady = None
        sources["heading_two_sigma_deg"] = "paper-ekf covariance recursion (eqs. 5-6) at psi = 90 deg, Q and R from the noise model"
        sources["steady_state_two_sigma_deg"] = "discrete algebraic Riccati equation (eq. 10) at psi = 90 deg"
        psi0 = math.pi / 2
    elif schedule == "four-position":
        sched = bounds.four_position_schedule(dwell_s, dead_time_s, duration_s)
        per_cycle = 4
        k = sched.starts_s.size // 4
        heading_var = avar / (2.0 * a * a * np.arange(1, k + 1))
        steady = None
        sources["heading_two_sigma_deg"] = "four-position closed form, AVAR(T) / (2 A^2 K) for K sets of N, E, S, W"
        psi0 = 0.0
    else:
        sched = bounds.sweep_schedule(dwell_s, dead_time_s, duration_s)
        per_cycle = 2
        k = sched.starts_s.size // 2
        s2 = np.cumsum(np.sin(sched.angles_rad[0::2]) ** 2)
        with np.errstate(divide="ignore"):
            heading_var = 0.5 * avar / (a * a * s2)
        steady = None
        sources["heading_two_sigma_deg"] = "batch Gauss-Newton, eq. (12) with sigma^2 = AVAR(T) / 2 per differenced pair"
        psi0 = 0.0
    ends = sched.ends_s
    times = ends[per_cycle - 1 :: per_cycle][:k]
    factor = bounds.dwell_mean_factor(model, sched.starts_s, sched.durations_s)  # (the quarter-turn start's too)
    crb = bounds.cramer_rao_sequence(model, sched, psi0_rad=psi0, amplitude_rad_s=a,
                                     factor=factor)[per_cycle - 1 :: per_cycle][:k]
    sources["cramer_rao_two_sigma_deg"] = "Cramer-Rao bound for this schedule under the full noise model (bias as nuisance)"
    quarter = None
    if schedule == "two-position" and sched.angles_rad.size >= 4:
        q = bounds.cramer_rao_sequence(model, bounds.with_quarter_turn_start(sched), psi0_rad=psi0,
                                       amplitude_rad_s=a, factor=factor)[per_cycle - 1 :: per_cycle][:k]
        quarter = [float(v) for v in 2.0 * np.sqrt(q) * DEG_PER_RAD]
        sources["quarter_turn_start_cramer_rao_two_sigma_deg"] = (
            "Cramer-Rao bound of best's schedule: its first two pairs at 45 and 135 deg from east, then at east")
    arw = model.spec.arw_deg_rts * RAD_PER_DEG
    white = [float(2.0 * arw / (a * math.sqrt(t)) * DEG_PER_RAD) for t in times] if arw > 0 else None
    if white is not None:
        sources["white_limit_two_sigma_deg"] = ("2 N / (A sqrt(t)): the axis at east the whole time, no dead time "
                                                "(the limit of any one-axis method)")
    # pairs complete at each time (a pair ends one dead time before its cycle does)
    pairs = np.maximum(1, np.floor((times + dead_time_s) / (2 * (dwell_s + dead_time_s)) + 1e-9).astype(int))
    allan = bounds.allan_two_position_sigma_rad(avar, a, pairs)
    sources["allan_two_sigma_deg"] = "sigma_A(T) / (A sqrt(2K)) for the K reversal pairs that fit"
    two_sigma = 2.0 * np.sqrt(heading_var) * DEG_PER_RAD
    crb_2s = 2.0 * np.sqrt(crb) * DEG_PER_RAD
    earth = None
    if schedule == "four-position":
        # the experiment's own filter at the schedule's headings: its covariance needs no data
        kf = earth_rate_filter(*earth_rate_tuning(model, dwell_s))
        earth = []
        for i, ang in enumerate(sched.angles_rad[: 4 * k]):
            kf.update(0.0, float(ang))
            if i % 4 == 3:
                earth.append(2.0 * kf.earth_rate_sd_rad_s * DEG_PER_RAD)
        sources["earth_rate_two_sigma_deg_s"] = "Earth-rate Kalman filter (section 4.1), variances from AVAR(T)"
    opt = bounds.optimal_dwell_s(model, dead_time_s=dead_time_s, duration_s=duration_s)
    opt_wf = bounds.optimal_dwell_white_flicker_s(model.spec.arw_deg_rts, model.spec.flicker_floor_deg_s, dead_time_s)
    sources["optimal_dwell_s"] = "minimum of AVAR(T) (T + dead time) under the full model"
    notes = _notes(times, two_sigma, crb_2s, steady, protocol)
    if model.measured_taus_s and 2 * dwell_s > max(model.measured_taus_s):
        # a pair's difference spans two dwells; beyond the record's longest tau there is no measurement
        notes.append(f"the Allan record's longest tau is {max(model.measured_taus_s):g} s, shorter than the pairs' "
                     f"{2 * dwell_s:g} s (two dwells of {dwell_s:g} s): the Allan variance there comes from the fitted "
                     "terms, not the measurement; a record of ten times that settles it")
    return Prediction(
        protocol=protocol,
        latitude_deg=lat,
        dwell_s=float(dwell_s),
        dead_time_s=float(dead_time_s),
        duration_s=float(duration_s),
        times_s=[float(t) for t in times],
        heading_two_sigma_deg=[float(v) for v in two_sigma],
        cramer_rao_two_sigma_deg=[float(v) for v in crb_2s],
        allan_two_sigma_deg=[float(v) for v in 2.0 * allan * DEG_PER_RAD],
        time_to_two_sigma_s={f"{t:g}": _first_time(times, two_sigma, t) for t in TARGETS_DEG},
        cramer_rao_time_to_two_sigma_s={f"{t:g}": _first_time(times, crb_2s, t) for t in TARGETS_DEG},
        optimal_dwell_s=opt,
        optimal_dwell_white_flicker_s=opt_wf,
        steady_state_two_sigma_deg=steady,
        earth_rate_two_sigma_deg_s=earth,
        white_limit_two_sigma_deg=white,
        quarter_turn_start_cramer_rao_two_sigma_deg=quarter,
        sources=sources,
        notes=notes,
    )


def _notes(times, two_sigma, crb_2s, steady, protocol) -> list[str]:
    """What the curves alone would let a reader misread."""
    notes = []
    two_sigma, crb_2s = np.asarray(two_sigma, float), np.asarray(crb_2s, float)
    below = np.flatnonzero(np.isfinite(crb_2s) & (two_sigma < 0.98 * crb_2s))
    if below.size:
        notes.append(
            f"the {protocol} estimator's own 2-sigma lies below the Cramer-Rao bound up to {times[below[-1]] / 3600:.2g} h: "
            "no estimator can be that good, so there its figure is what it would claim, not what it would reach "
            "(its Q leaves out the noise model's correlated terms); the bound is the honest figure")
    wide = np.flatnonzero(two_sigma >= NO_INFORMATION_DEG)
    if wide.size:
        notes.append(f"until {times[wide[-1]] / 3600:.2g} h the 2-sigma is 180 deg or more: no heading information yet "
                     "(shown as null)")
    final = float(two_sigma[-1]) if two_sigma.size else math.nan
    if steady is not None and math.isfinite(final) and steady < 0.5 * final:
        notes.append(f"the Riccati steady state ({steady:.3g} deg) is where the filter would settle; within this budget it "
                     f"gets to {final:.3g} deg")
    return notes
