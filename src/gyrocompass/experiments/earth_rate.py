"""``earth-rate`` (section 4.1, fig. 5 of Iozan et al. 2012): the Earth's rate from N, E, S, W dwells.

The stage turns 90 deg after every dwell, for hours: by default back and forth (N, E, S, W, then
W, S, E, N), so that a real stage's cables never wind up; ``turns = "one-way"`` keeps turning
clockwise as the paper's stage did (16 h of 5-min dwells: 48 turns).  The Earth-rate Kalman filter
(:mod:`gyrocompass.core.estimation.earth_rate_filter`) estimates ``Omega_e cos(lat)`` from the dwell
means at their known headings, with its 2-sigma over time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from gyrocompass.core.conventions import DEG_PER_RAD, RAD_PER_DEG, SECONDS_PER_HOUR, wrap_deg_360
from gyrocompass.core.physics.earth import horizontal_earth_rate_rad_s
from gyrocompass.core.estimation.earth_rate_filter import EarthRateKF, earth_rate_filter, earth_rate_tuning
from gyrocompass.core.estimation.measurements import Dwell
from gyrocompass.devices.interfaces import Rig
from gyrocompass.experiments.base import (EARTH_RATE, ConfigError, Experiment, ExperimentConfig, Figure, RunState,
                                          StepOutput, _finite)
from gyrocompass.experiments.measuring import StepRecorder, measure_at


@dataclass(frozen=True, kw_only=True)
class EarthRateConfig(ExperimentConfig):
    """The Earth-rate experiment.

    Attributes
    ----------
    known_heading_deg : float
        The known heading of the stage zero, deg: the dwells are at N, E, S, W from it.
    turns : str
        ``"back-and-forth"`` (the default: the stage never travels more than 270 deg from north)
        or ``"one-way"`` (clockwise for ever, as in section 4.1).
    """

    min_dwells = 4  # one set of N, E, S, W
    experiment = "earth-rate"

    known_heading_deg: float
    turns: str = "back-and-forth"

    def __post_init__(self) -> None:
        super().__post_init__()
        _finite("known_heading_deg", self.known_heading_deg, unit="deg")
        if self.turns not in TURNS:
            raise ConfigError("turns", self.turns, f"must be one of {', '.join(TURNS)}")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EarthRateConfig:
        """As written; a session recorded before ``turns`` existed turned one way."""
        if isinstance(d, dict) and "turns" not in d:
            d = {**d, "turns": "one-way"}
        out = super().from_dict(d)
        assert isinstance(out, EarthRateConfig)
        return out


TURNS = ("back-and-forth", "one-way")


@dataclass
class EarthRateState(RunState):
    """The dwell index and the filter."""

    k: int = 0
    kf: EarthRateKF | None = None


@dataclass(frozen=True)
class EarthRateResult:
    """The Earth-rate estimate against the theoretical ``Omega_e cos(lat)``."""

    earth_rate_deg_s: float
    earth_rate_two_sigma_deg_s: float
    theoretical_earth_rate_deg_s: float
    relative_error: float
    dwells: int
    elapsed_s: float
    protocol: str = "earth-rate"

    def as_dict(self) -> dict[str, Any]:
        """The result's JSON object."""
        return dict(self.__dict__)


def compass_angle_deg(k: int, turns: str = "one-way") -> float:
    """The k-th dwell's angle clockwise from north, deg, unwrapped: one-way 0, 90, 180, 270, 360,
    ...; back-and-forth 0, 90, 180, 270, 270, 180, 90, 0, 0, 90, ... (a set of four, then the
    same four the other way round)."""
    if turns == "one-way":
        return 90.0 * k
    i, j = k % 4, k // 4
    return 90.0 * (i if j % 2 == 0 else 3 - i)


def heading_of_dwell_deg(k: int, turns: str = "one-way") -> float:
    """The sensing axis' heading at the k-th dwell, deg in [0, 360)."""
    return compass_angle_deg(k, turns) % 360.0


class EarthRate(Experiment[EarthRateConfig, EarthRateState]):
    """Section 4.1: dwell at N, E, S, W in turn (turning 90 deg clockwise), for hours."""

    name = "earth-rate"
    config_type = EarthRateConfig
    default_duration_s = 16 * SECONDS_PER_HOUR
    quantity = EARTH_RATE
    needs_known_heading = True
    prediction_schedule = "four-position"

    @classmethod
    def replay_config(cls, config: EarthRateConfig, estimator: str | None) -> EarthRateConfig:
        """Its own Kalman filter only (``paper-ekf`` names it too): no heading estimator applies."""
        if estimator not in (None, "paper-ekf"):
            raise ValueError(f"the estimator {estimator!r} does not apply to an earth-rate session (it has its own filter)")
        return config

    def figures(self, estimates: list[dict[str, Any]], result: dict[str, Any], reference: float | None) -> list[Figure]:
        """Fig. 5: the Earth-rate estimate with 2-sigma and the theoretical value."""
        return [Figure(f.kind, "Observable Earth rate with 2-sigma and the theoretical value (fig. 5)", f.data)
                for f in super().figures(estimates, result, reference)]

    def __init__(self, config: EarthRateConfig) -> None:
        super().__init__(config)
        self._r, self._q = earth_rate_tuning(config.noise_model, config.dwell_s)

    def _filter(self, state: EarthRateState) -> EarthRateKF:
        if state.kf is None:
            state.kf = earth_rate_filter(self._r, self._q)
        return state.kf

    def initial_state(self, t0_s: float) -> EarthRateState:
        """No dwell yet."""
        return EarthRateState(t0_s=t0_s, now_s=t0_s)

    def state_to_dict(self, state: EarthRateState) -> dict[str, Any]:
        """Plain values."""
        return {**state.run_dict(), "k": state.k, "kf": None if state.kf is None else state.kf.state_dict()}

    def state_from_dict(self, d: dict[str, Any]) -> EarthRateState:
        """Read back, checked."""
        st = EarthRateState(**RunState.run_fields(d))
        k = d.get("k")
        if isinstance(k, bool) or not isinstance(k, int) or k < 0:
            raise ValueError(f"malformed earth-rate state (k={k!r})")
        st.k = k
        if d.get("kf") is not None:
            st.kf = earth_rate_filter(self._r, self._q)
            st.kf.load_state_dict(d["kf"])  # checks it
        return st

    def stage_angle_deg(self, state: EarthRateState) -> float:
        """The angle of the next dwell."""
        return self._angle(state.k)

    def _angle(self, k: int) -> float:
        # the stage angle is not wrapped back to [0, 360): one-way keeps turning clockwise
        return compass_angle_deg(k, self.config.turns) + float(wrap_deg_360(-self.config.known_heading_deg))

    def step(self, rig: Rig, state: EarthRateState) -> StepOutput:
        """One dwell at the next compass point."""
        c = self.config
        rec = StepRecorder(last_temperature_c=state.last_temperature_c)
        d = measure_at(rig, rec, self._angle(state.k), dwell_s=c.dwell_s, settle_s=c.settle_s)
        rec.dwells[-1].update(role="earth-rate", heading_deg=heading_of_dwell_deg(state.k, self.config.turns))
        estimate = self.feed_dwell(state, d, "earth-rate")
        state.last_temperature_c = rec.last_temperature_c
        self.tick(state, rig.clock.now_s())
        return StepOutput(rec.columns(), rec.moves, rec.dwells, estimate)

    def consume(self, state: EarthRateState, dwell: Dwell, role: str) -> dict[str, Any]:
        """Update the filter with the dwell at its compass point."""
        heading = heading_of_dwell_deg(state.k, self.config.turns)
        kf = self._filter(state)
        kf.update(dwell.rate_deg_s * RAD_PER_DEG, heading * RAD_PER_DEG)
        state.k += 1
        return {"t_s": dwell.t_end_s - state.t0_s, "heading_deg": heading,
                "earth_rate_deg_s": kf.earth_rate_rad_s * DEG_PER_RAD, "earth_rate_sd_deg_s": kf.earth_rate_sd_rad_s * DEG_PER_RAD}

    def status(self, state: EarthRateState) -> str:
        """The estimate so far."""
        if state.kf is None:
            return ""
        kf = self._filter(state)
        return f"Earth rate {kf.earth_rate_rad_s * DEG_PER_RAD:.4g} +- {2 * kf.earth_rate_sd_rad_s * DEG_PER_RAD:.2g} deg/s"

    def result(self, state: EarthRateState) -> EarthRateResult:
        """The filter's estimate against the theory."""
        theo = float(horizontal_earth_rate_rad_s(self.config.latitude_deg * RAD_PER_DEG)) * DEG_PER_RAD
        if state.kf is None:
            w, sd = math.nan, math.nan
        else:
            kf = self._filter(state)
            w, sd = kf.earth_rate_rad_s * DEG_PER_RAD, kf.earth_rate_sd_rad_s * DEG_PER_RAD
        return EarthRateResult(w, 2 * sd, theo, (w - theo) / theo, state.k, self.elapsed_s(state))


