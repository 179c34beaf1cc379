"""``seek`` (section 4.2, fig. 7 of Iozan et al. 2012): the closed loop that turns the axis east.

Each cycle: turn the omega+ position to the estimated east, dwell, turn 180 deg, dwell,
difference (eq. 3); every estimator then predicts with the rotation the stage made (eq. 5, as
read back) and updates with the pair (eq. 6 for the paper's EKF), through the one loop
:class:`~gyrocompass.core.estimation.heading.SeekTracker`.  The stage turns by the chosen
estimator's heading when it can steer, else by the paper's EKF (the paper's control loop).  The
initial heading is a stated prior on the stage zero or a coarse sweep of reversal pairs
(section 2.3, :class:`~.sweep.PairSweep`).

The reported heading is that of the stage zero.  Every result also carries the paper EKF's
heading and the batch refit of all pairs (eqs. 11-12), and the EKF's innovation test, which
put a one-line warning in the result when they doubt the reported 2-sigma.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Collection
from dataclasses import dataclass
from typing import Any

from gyrocompass.core.conventions import DEG_PER_RAD, RAD_PER_DEG, wrap_deg_180, wrap_deg_360
from gyrocompass.core.estimation.batch import BatchGNEstimator
from gyrocompass.core.estimation.consistency import nis_test
from gyrocompass.core.estimation.gls import left_out_note
from gyrocompass.core.estimation.gls_fit import QUADRANT_DELTA_CHI2
from gyrocompass.core.estimation.heading import HeadingReport, SeekTracker
from gyrocompass.core.estimation.measurements import Dwell, difference_pair
from gyrocompass.core.estimation.noise_model import FilterTuning, paper_ekf_tuning
from gyrocompass.core.estimation.estimator_registry import ESTIMATORS, make_estimator
from gyrocompass.devices.interfaces import Rig
from gyrocompass.experiments.base import (HEADING, ConfigError, Experiment, ExperimentConfig, Figure, RunState, SparseResult,
                                          StepOutput, _finite)
from gyrocompass.experiments.sweep import PairSweep, sweep_positions

#: The estimators every seek runs beside the chosen one, for its result and its checks.
BASELINES = ("paper-ekf", "batch-gn")
PRIORS = ("stated", "sweep")


@dataclass(frozen=True, kw_only=True)
class SeekConfig(ExperimentConfig):
    """The closed-loop seek.

    Attributes
    ----------
    prior : str
        ``stated`` (``prior_heading_deg`` +- ``prior_sd_deg``) or ``sweep`` (a 360 deg sweep of
        reversal pairs, ``sweep_step_deg`` apart, ``sweep_dwell_s`` each, fitted by a sine).
    prior_heading_deg, prior_sd_deg : float
        The stated prior on the heading of the stage zero and its 1-sigma, deg (0 < sd <= 180).
    estimator : str
        The reported estimator (:mod:`gyrocompass.core.estimation.estimator_registry`); ``best`` (the default)
        is ``gls``, ``paper-ekf`` the paper's EKF.
    target_two_sigma_deg : float or None
        End once the reported 2-sigma is down to this and no check doubts it, deg.
    sweep_dwell_s, sweep_step_deg : float
        The sweep prior's dwell (s) and step (deg).
    start_dwell_s : float or None
        The dwell of the pairs the steering estimator places itself before it turns the axis to
        its east (``best``'s quarter-turn start, while the quadrant is open), s; None: ``dwell_s``.
        Shorter ones settle the quadrant sooner and spend less time off east.
    """

    min_dwells = 2  # one reversal pair
    experiment = "seek"

    prior: str = "stated"
    prior_heading_deg: float = 90.0
    prior_sd_deg: float = 45.0
    estimator: str = "best"
    target_two_sigma_deg: float | None = None
    sweep_dwell_s: float = 60.0
    sweep_step_deg: float = 30.0
    start_dwell_s: float | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.prior not in PRIORS:
            raise ConfigError("prior", self.prior, f"must be one of {', '.join(PRIORS)}")
        _finite("prior_heading_deg", self.prior_heading_deg, unit="deg")
        sd = _finite("prior_sd_deg", self.prior_sd_deg, low=0.0, low_open=True, unit="deg")
        if sd > 180.0:
            raise ConfigError("prior_sd_deg", self.prior_sd_deg, "must lie in (0, 180] deg")
        if self.estimator not in ESTIMATORS:
            raise ConfigError("estimator", self.estimator, f"is unknown; use {', '.join(ESTIMATORS)}")
        if self.target_two_sigma_deg is not None:
            _finite("target_two_sigma_deg", self.target_two_sigma_deg, low=0.0, low_open=True, unit="deg")
        _finite("sweep_dwell_s", self.sweep_dwell_s, low=0.0, low_open=True, unit="s")
        _finite("sweep_step_deg", self.sweep_step_deg, low=0.0, low_open=True, unit="deg")
        if self.start_dwell_s is not None:
            _finite("start_dwell_s", self.start_dwell_s, low=0.0, low_open=True, unit="s")


@dataclass
class SeekState(RunState):
    """What a seek needs to continue: the phase, the pair in progress, the next omega+ angle and
    the estimators' states (not their history)."""

    phase: str = "plus"
    plus: Dwell | None = None
    stage_plus_deg: float = 0.0
    starting: bool = False  # the next pair is one the steering estimator placed itself (its start)
    tracker: SeekTracker | None = None
    sweep: PairSweep | None = None
    sweep_fit: dict[str, float] | None = None
    pairs: int = 0
    target_held: bool = False


@dataclass(frozen=True)
class SeekResult(SparseResult):
    """The seek's result: the reported estimator's heading of the stage zero with its 2-sigma,
    beside the paper EKF's and the batch refit's, and the checks' warning (one line) if any."""

    pairs: int
    elapsed_s: float
    heading_deg: float | None = None
    heading_two_sigma_deg: float | None = None
    estimator: str | None = None
    ekf_heading_deg: float | None = None
    ekf_heading_two_sigma_deg: float | None = None
    batch_gn_heading_deg: float | None = None
    batch_gn_heading_two_sigma_deg: float | None = None
    ekf_mean_nis: float | None = None
    ekf_nis_bound: float | None = None
    quadrant_ambiguous: bool | None = None
    noise_two_sigma_deg: float | None = None
    temperature_two_sigma_deg: float | None = None
    stage_two_sigma_deg: float | None = None
    variance_factor: float | None = None
    fitted_latitude_deg: float | None = None
    fitted_latitude_two_sigma_deg: float | None = None
    excluded_dwells: int | None = None
    excluded_dwell_starts_s: list[float] | None = None
    warning: str | None = None
    note: str | None = None
    sweep_prior: dict[str, float] | None = None
    protocol: str = "seek"


def _deg(report: HeadingReport) -> tuple[float, float]:
    return report.heading_deg, report.sd_deg


class Seek(Experiment[SeekConfig, SeekState]):
    """Fig. 7: the loop turns the sensing axis toward east (see the module notes)."""

    name = "seek"
    config_type = SeekConfig
    quantity = HEADING
    truth_from_east = True
    scores_estimators = True
    prediction_schedule = "two-position"
    plan_schedule = "seek-pairs"

    def __init__(self, config: SeekConfig, *, every_pair: Collection[str] | None = None) -> None:
        super().__init__(config)
        c = config
        self.tuning: FilterTuning = paper_ekf_tuning(c.noise_model, latitude_rad=c.latitude_deg * RAD_PER_DEG,
                                                     dwell_s=c.dwell_s, stage_position_sd_deg=c.stage_position_sd_deg)
        self.steering = c.estimator if ESTIMATORS[c.estimator].steers else "paper-ekf"
        if every_pair is None:
            # a session's seek: every pair's record carries every estimator's estimate, and the
            # result the baselines' figures and checks beside the chosen one
            self.every_pair: set[str] | None = None
            names = list(BASELINES) + ([c.estimator] if c.estimator not in BASELINES else [])
        else:
            # a campaign's: only what it scores, and what the reported result depends on: the
            # steering estimator, and for the paper EKF the batch refit its checks compare with
            scored = [c.estimator, *every_pair, self.steering]
            if "paper-ekf" in scored:
                scored.append("batch-gn")
            names = list(dict.fromkeys(scored))
            # whose estimate each pair's record carries: the scored ones and the reported one (a
            # batch refit run for the checks answers at the end only: its search is its cost)
            self.every_pair = set(every_pair) | {c.estimator}
        self.estimator_names = names

    # ---------------------------------------------------------------- what the layers above ask
    @classmethod
    def scoring(cls, config: SeekConfig, estimators: Collection[str]) -> Seek:
        """A seek whose pairs carry only the scored estimators' estimates."""
        return cls(config, every_pair=estimators)

    @classmethod
    def replay_config(cls, config: SeekConfig, estimator: str | None) -> SeekConfig:
        """Any registered heading estimator re-estimates a seek's pairs (it then reports)."""
        return config if estimator is None else dataclasses.replace(config, estimator=estimator)

    def campaign_series(self, estimates: list[dict[str, Any]], names: list[str]) -> dict[str, list[list[float]]]:
        """Each scored estimator's heading and 1-sigma after every pair that gave it one."""
        out: dict[str, list[list[float]]] = {n: [] for n in names}
        for e in estimates:
            for n in names:
                got = (e.get("estimates") or {}).get(n)
                if got is not None:
                    out[n].append([e["t_s"], got[0], got[1]])
        return out

    def figures(self, estimates: list[dict[str, Any]], result: dict[str, Any], reference: float | None) -> list[Figure]:
        """Fig. 7 (the heading, or its error against the truth, with 2-sigma), the estimators side
        by side, and the paper EKF's innovations against their bound."""
        out = super().figures(estimates, result, reference)
        if out:
            out[0] = Figure("estimate", "Error of the heading estimate against the simulated true heading, with the "
                            "estimator's own 2-sigma bounds (fig. 7)" if reference is not None else
                            "Heading of the stage zero with its 2-sigma bounds (fig. 7)", out[0].data)
        multi = [x for x in estimates if isinstance(x.get("estimates"), dict)]
        names = list(dict.fromkeys(n for x in multi for n in x["estimates"]))
        by = {}
        for n in names:  # an estimator without a heading yet (one pair, say) is null there
            got = [(x["t_s"], *x["estimates"][n]) for x in multi if x["estimates"].get(n) is not None]
            if got:
                by[n] = tuple(map(list, zip(*got)))
        if len(by) > 1:
            out.append(Figure("estimators", "The paper EKF and the refits side by side, each with its own 2-sigma",
                              {"by_estimator": by, "reference": reference}))
        nis = [x for x in estimates if isinstance(x.get("nis"), (int, float))]
        if nis:
            out.append(Figure("innovations", "The paper EKF's innovations: a running mean far above 1 says its "
                              "covariance is wrong", {"t_s": [x["t_s"] for x in nis], "nis": [x["nis"] for x in nis],
                                                       "dof": 1}))
        return out

    # ---------------------------------------------------------------- the tracker
    def _new_tracker(self) -> SeekTracker:
        c = self.config
        return SeekTracker({n: make_estimator(n, self.tuning, model=c.noise_model,
                                              stage_position_sd_deg=c.stage_position_sd_deg)
                            for n in self.estimator_names}, every_pair=self.every_pair)

    def _tracker(self, state: SeekState) -> SeekTracker:
        if state.tracker is None:
            raise ValueError("seek: no estimator has started yet")
        return state.tracker

    def _start(self, state: SeekState, heading_of_zero_rad: float, var_rad2: float, stage_angle_deg: float) -> None:
        tracker = self._new_tracker()
        tracker.start(heading_of_zero_rad, var_rad2, stage_angle_deg)
        state.tracker = tracker
        self._aim_east(state, tracker)

    def _aim_east(self, state: SeekState, tracker: SeekTracker) -> None:
        """Plan the next omega+ position (the move happens in the next step): where the steering
        estimator asks for it, else at its estimated east."""
        steer = tracker.estimators[self.steering]
        asked = steer.next_stage_angle_deg(tracker.reference_deg)
        state.starting = asked is not None
        if asked is not None:
            state.stage_plus_deg = float(wrap_deg_360(asked))
            return
        axis_deg = steer.axis_heading_rad(tracker.reference_deg * RAD_PER_DEG) * DEG_PER_RAD
        state.stage_plus_deg = float(east_stage_angle_deg(tracker.reference_deg, axis_deg))

    # ---------------------------------------------------------------- state
    def _sweep_plan(self) -> PairSweep:
        return PairSweep(sweep_positions(self.config.sweep_step_deg, 360.0, include_end=False), wrap_minus=True)

    def initial_state(self, t0_s: float) -> SeekState:
        """Before the first dwell: the stated prior started, or the sweep ahead."""
        c = self.config
        st = SeekState(t0_s=t0_s, now_s=t0_s)
        if c.prior == "sweep":
            st.phase, st.sweep = "sweep", self._sweep_plan()
        else:
            # psi refers to stage angle 0, where the prior's stage zero is
            self._start(st, c.prior_heading_deg * RAD_PER_DEG, (c.prior_sd_deg * RAD_PER_DEG) ** 2, 0.0)
        return st

    def state_to_dict(self, state: SeekState) -> dict[str, Any]:
        """Plain values."""
        return {**state.run_dict(), "phase": state.phase, "plus": None if state.plus is None else state.plus.as_dict(),
                "stage_plus_deg": state.stage_plus_deg,
                "tracker": None if state.tracker is None else state.tracker.state_dict(),
                "sweep": None if state.sweep is None else state.sweep.to_dict(), "sweep_fit": state.sweep_fit,
                "pairs": state.pairs, "target_held": state.target_held, "starting": state.starting}

    def state_from_dict(self, d: dict[str, Any]) -> SeekState:
        """Read back, checked (the estimators load their own states)."""
        st = SeekState(**RunState.run_fields(d))
        try:
            st.phase = d["phase"]
            st.plus = None if d["plus"] is None else Dwell.from_dict(d["plus"])
            st.stage_plus_deg = float(d["stage_plus_deg"])
            if d["tracker"] is not None:  # the estimators check their states
                st.tracker = self._new_tracker()
                st.tracker.load_state_dict(d["tracker"])
            st.sweep_fit = d["sweep_fit"]
            st.pairs, st.target_held = d["pairs"], d["target_held"]
            st.starting = bool(d.get("starting", False))
            if d["sweep"] is not None:
                st.sweep = self._sweep_plan()
                st.sweep.load(d["sweep"])
        except (KeyError, TypeError) as exc:
            raise ValueError(f"malformed seek state ({exc})") from None
        if st.phase not in ("sweep", "plus", "minus") or (st.phase == "sweep") != (st.tracker is None):
            raise ValueError(f"malformed seek state (phase {st.phase!r})")
        if isinstance(st.pairs, bool) or not isinstance(st.pairs, int) or st.pairs < 0 or not isinstance(st.target_held, bool):
            raise ValueError("malformed seek state (pairs, target_held)")
        return st

    # ---------------------------------------------------------------- running
    def _next(self, state: SeekState) -> tuple[float, float, str]:
        c = self.config
        if state.phase == "sweep":
            assert state.sweep is not None
            return state.sweep.next_angle_deg(), c.sweep_dwell_s, "sweep-" + state.sweep.next_role()
        dwell_s = c.start_dwell_s if (state.starting and c.start_dwell_s is not None) else c.dwell_s
        if state.phase == "plus":
            return state.stage_plus_deg, dwell_s, "plus"
        return float(wrap_deg_360(state.stage_plus_deg + 180.0)), dwell_s, "minus"

    def upcoming_dwell_s(self, state: SeekState) -> float | None:
        """The next pair's dwell: the start dwell while the steering estimator places the pairs."""
        return None if state.phase == "sweep" or state.done else self._next(state)[1]

    def step(self, rig: Rig, state: SeekState) -> StepOutput:
        """One dwell: of the sweep prior, or omega+ at the planned east, or omega- 180 deg away."""
        angle, dwell_s, role = self._next(state)
        return self.measure_dwell(rig, state, angle, dwell_s, role, ends_pair=role != "plus")

    def consume(self, state: SeekState, dwell: Dwell, role: str) -> dict[str, Any] | None:
        """Take one dwell in its role; a completed pair updates every estimator."""
        if role.startswith("sweep-"):
            assert state.sweep is not None
            state.sweep.consume(dwell, state.t0_s)
            if not state.sweep.finished:
                return None
            fit = state.sweep.fit()
            state.sweep_fit = {"heading_deg": fit.psi0_rad * DEG_PER_RAD, "sd_deg": math.sqrt(fit.psi0_var_rad2) * DEG_PER_RAD,
                               "amplitude_deg_s": fit.amplitude_rad_s * DEG_PER_RAD}
            state.phase = "plus"
            self._start(state, fit.psi0_rad, fit.psi0_var_rad2, dwell.stage_angle_deg)
            return {"t_s": dwell.t_end_s - state.t0_s, "sweep_prior": state.sweep_fit}
        if role == "plus":
            state.plus, state.phase = dwell, "minus"
            return None
        if role != "minus" or state.plus is None:
            raise ValueError(f"seek: a {role!r} dwell cannot follow phase {state.phase!r}")
        pair = difference_pair(state.plus, dwell)
        tracker = self._tracker(state)
        reports = tracker.add_pair(pair, state.plus.stage_angle_deg)
        state.pairs += 1
        state.plus, state.phase = None, "plus"
        self._aim_east(state, tracker)
        shown = self._reported(reports)
        ekf = tracker.estimators.get("paper-ekf")
        nis = ekf.nis() if ekf is not None else []
        delta: dict[str, Any] = {
            "t_s": pair.t_s - state.t0_s, "stage_plus_deg": tracker.reference_deg,
            "delta_omega_deg_s": pair.delta_omega_rad_s * DEG_PER_RAD, "delta_temp_c": pair.delta_temp_c,
            "nis": nis[-1] if nis else None,
            "estimates": {n: (None if r is None else list(_deg(r))) for n, r in reports.items()},
        }
        if shown is not None:
            delta["heading_deg"], delta["heading_sd_deg"] = _deg(shown[1])
        target = self.config.target_two_sigma_deg
        if target is not None:
            # the target counts only for a 2-sigma that neither check doubts
            summary = self._summary(state, tracker)
            below = summary.heading_two_sigma_deg is not None and summary.heading_two_sigma_deg <= target
            if below and summary.warning is None:
                state.done = True
            state.target_held = below and summary.warning is not None
        return delta

    def _reported(self, reports: dict[str, HeadingReport | None]) -> tuple[str, HeadingReport] | None:
        """The chosen estimator's estimate; while it has none, the paper EKF's stands in only for an
        estimator that does not steer (batch-gn, sine-fit: the EKF steered the pairs they fit).
        A steering estimator without an estimate (one pair of ``best``: the quadrant cannot be
        told yet) reports no heading rather than borrow a 2-sigma it would not vouch for."""
        chosen = reports.get(self.config.estimator)
        if chosen is not None:
            return self.config.estimator, chosen
        if ESTIMATORS[self.config.estimator].steers:
            return None
        ekf = reports.get("paper-ekf")
        return None if ekf is None else ("paper-ekf", ekf)

    def _summary(self, state: SeekState, tracker: SeekTracker) -> SeekResult:
        """The result of the pairs so far (see the module notes)."""
        reports = {n: e.estimate() for n, e in tracker.estimators.items()}
        ekf = tracker.estimators.get("paper-ekf")
        shown = self._reported(reports)
        nis, dof = (ekf.nis(), ekf.nis_dof()) if ekf is not None else ([], 1)
        fields = seek_summary(shown, reports.get("paper-ekf"), reports.get("batch-gn"), nis, dof)
        if shown is not None and shown[0] != "paper-ekf":
            fields.update(self.diagnosed(tracker.estimators[shown[0]].diagnostics(), fields.get("warning"), state.t0_s))
        elif shown is not None and state.sweep_fit is None:  # a sweep prior settled the quadrant itself
            fields.update(self._mirror_check(tracker, fields.get("warning")))
        elif shown is None:
            fields.update(no_heading_fields(self.config.estimator))
        return SeekResult(pairs=state.pairs, elapsed_s=self.elapsed_s(state), sweep_prior=state.sweep_fit, **fields)

    def _mirror_check(self, tracker: SeekTracker, warning: str | None) -> dict[str, Any]:
        """:func:`mirror_check` of the tracker's batch refit."""
        batch = tracker.estimators.get("batch-gn")
        return mirror_check(batch if isinstance(batch, BatchGNEstimator) else None, warning)

    def diagnosed(self, diag: dict[str, Any], warning: str | None, t0_s: float = 0.0) -> dict[str, Any]:
        """An estimator's diagnostics in the result, with a warning line for an unsettled quadrant
        or a latitude the data contradict; the EKF checks' warnings concern the EKF only then."""
        out = {k: v for k, v in diag.items() if k in SeekResult.__dataclass_fields__}
        notes = []
        if diag.get("quadrant_ambiguous"):
            notes.append("the quadrant is not settled yet: the fit's other minimum lies almost as deep, and the "
                         "2-sigma spans both; run longer")
        lat, lat2 = diag.get("fitted_latitude_deg"), diag.get("fitted_latitude_two_sigma_deg")
        given = abs(self.config.latitude_deg)
        if lat is not None and lat2 is not None and abs(lat - given) > 1.5 * lat2 + 1.0:
            notes.append(f"the data put the latitude at {lat:.1f} +- {lat2:.1f} deg, not {given:g} deg: check the "
                         "latitude given, the gyro's scale factor and the stage's level")
        out["warning"] = "; ".join(notes) if notes else None
        left_out = [t - t0_s for t in diag.get("excluded_dwell_starts_s") or []]
        if "excluded_dwell_starts_s" in out:
            out["excluded_dwell_starts_s"] = left_out  # from the run's start
        steps = [t - t0_s for t in diag.get("bias_step_starts_s") or []]
        if left_out or steps:
            out["note"] = left_out_note([t / 3600.0 for t in left_out], [t / 3600.0 for t in steps])
        return out

    def status(self, state: SeekState) -> str:
        """The heading so far, and whether a target is held."""
        if state.pairs == 0:
            return "resolving the quadrant" if state.phase == "sweep" else ""
        tracker = self._tracker(state)
        shown = self._reported({n: tracker.estimators[n].estimate() for n in (self.config.estimator, "paper-ekf")
                                if n in tracker.estimators})
        if shown is None:
            return ""
        h, sd = _deg(shown[1])
        line = f"heading {h:.2f} +- {2 * sd:.2f} deg"
        if state.target_held:
            line += " (target held: the estimate fails a consistency check)"
        return line

    def result(self, state: SeekState) -> SeekResult:
        """The summary of every pair, or a note when none completed."""
        if state.pairs == 0 or state.tracker is None:
            return SeekResult(0, self.elapsed_s(state), note="no reversal pair completed", sweep_prior=state.sweep_fit)
        return self._summary(state, self._tracker(state))


def mirror_check(refit: BatchGNEstimator | None, warning: str | None) -> dict[str, Any]:
    """For the paper EKF's heading: whether the pairs themselves settle the quadrant.  Its loop
    holds the axis near its estimated east, and pairs at one direction fit the mirror heading as
    well as the truth, so the quadrant is then the stated prior's alone; its innovation test sees
    nothing of that before the later half of a run has pairs.  The batch fit of the same pairs
    (``refit``, None without one) gives the mirror and its chi-square gap (the default
    estimator's threshold, :data:`~gyrocompass.core.estimation.gls.QUADRANT_DELTA_CHI2`)."""
    rival = refit.mirror() if refit is not None else None
    ambiguous = rival is not None and rival[1] < QUADRANT_DELTA_CHI2
    out: dict[str, Any] = {"quadrant_ambiguous": ambiguous}
    if ambiguous:
        assert rival is not None
        note = (f"the pairs do not settle the quadrant: a heading of {math.degrees(rival[0]) % 360.0:.1f} deg fits "
                f"them almost as well (chi-square {rival[1]:.1f} worse), so the EKF's answer and its 2-sigma hold "
                "only if its prior had the right quadrant: start from a sweep (--prior sweep) or use the default "
                "estimator, which turns a quarter turn to settle it")
        out["warning"] = note if warning is None else f"{warning}; {note}"
    return out


def no_heading_fields(estimator: str) -> dict[str, Any]:
    """A seek's result fields while its steering estimator has no heading yet (one pair)."""
    return {"estimator": estimator, "quadrant_ambiguous": True,
            "warning": f"no heading yet: {estimator} needs pairs at two stage angles a quarter turn apart before it "
                       "can tell the quadrant; run at least 2 pairs"}


def east_stage_angle_deg(reference_deg, axis_heading_deg):
    """The stage angle that turns the sensing axis to east (the paper's loop, fig. 7): the axis at
    heading ``axis_heading_deg`` with the stage at ``reference_deg`` turns by the shortest way to
    90 deg; in [0, 360) deg (floats, or arrays over a batch of runs)."""
    return wrap_deg_360(reference_deg + wrap_deg_180(90.0 - axis_heading_deg))


def seek_summary(reported: tuple[str, HeadingReport] | None, ekf: HeadingReport | None, refit: HeadingReport | None,
                 nis: list[float], nis_dof: int) -> dict[str, Any]:
    """A seek's figures and its checks' warning, from the estimates after its last pair.

    Two checks put a one-line ``warning`` in the result, and hold a 2-sigma target:

    - the paper EKF's innovations (``nis``, one per pair) over the later half of the run lie above
      their chi-square band (:func:`~gyrocompass.core.estimation.consistency.nis_test`): the
      filter contradicts its own covariance, typically because a stated prior took west for
      east;
    - reporting the EKF, it lies more than its own 1-sigma from the batch refit of the same
      pairs: it still carries the bias of its first pairs (linearised far from the truth) and
      its 2-sigma is optimistic.

    Parameters
    ----------
    reported : (str, HeadingReport) or None
        The reported estimator's name and estimate.
    ekf, refit : HeadingReport or None
        The paper EKF's and the batch refit's estimates.
    nis : list of float
        The paper EKF's NIS, one per pair; ``nis_dof`` its degrees of freedom.
    """
    out: dict[str, Any] = {}
    if reported is not None:
        out.update(estimator=reported[0], heading_deg=reported[1].heading_deg,
                   heading_two_sigma_deg=reported[1].two_sigma_deg)
    test = nis_test(nis, nis_dof)
    warning = None
    if test is not None:
        out["ekf_mean_nis"], out["ekf_nis_bound"] = test.mean_nis, test.bound
        if not test.consistent:
            warning = (f"the EKF's innovations contradict its covariance (mean NIS {test.mean_nis:.1f} over the "
                       f"last {test.n_updates} pairs, above the 99.9 % bound {test.bound:.2f}): its heading and "
                       "2-sigma, and the batch refit from it, are not to be trusted; the stated prior may be in "
                       "the wrong quadrant: start from a sweep (--prior sweep)")
    if refit is not None and ekf is not None:
        eh, esd = _deg(ekf)
        out.update(ekf_heading_deg=eh, ekf_heading_two_sigma_deg=ekf.two_sigma_deg, batch_gn_heading_deg=refit.heading_deg,
                   batch_gn_heading_two_sigma_deg=refit.two_sigma_deg)
        bh = refit.heading_deg
        gap = float(wrap_deg_180(eh - bh))
        if reported is not None and reported[0] == "paper-ekf" and abs(gap) > esd and warning is None:
            warning = (f"the EKF's heading lies {gap:+.2f} deg from the batch fit of the same pairs, more than its "
                       f"1-sigma of {esd:.2f} deg: it still carries the bias of its first pairs and its "
                       "2-sigma is optimistic; prefer --estimator batch-gn, a sweep prior or a longer run")
    out["warning"] = warning
    return out
