"""The one interface every heading estimator of a seek satisfies, and the loop that drives them.

An estimator is told, in this order and nothing else (eqs. (3)-(5) of Iozan et al. 2012):

1. :meth:`HeadingEstimator.start`: the prior on the heading of the stage zero and the stage angle
   the stage stands at;
2. for every reversal pair: :meth:`~HeadingEstimator.predict` with the rotation the stage made
   since the last pair (eq. 5, ``gamma_k``), then :meth:`~HeadingEstimator.update` with the
   differenced rate of the pair (eq. 3) measured at the pair's stage angle;
3. at any time :meth:`~HeadingEstimator.estimate`: the heading of the stage zero and its
   variance (None while it has no estimate).

Every estimator reports the heading of the stage zero (the sensing axis at stage angle 0), so
estimators of different kinds (a filter, a batch fit) compare directly.  Their states are plain
JSON values (:meth:`~HeadingEstimator.state_dict`), so a session checkpoints and resumes them,
and :class:`SeekTracker` is the single loop that both a live seek and a replay run.

Radians and rad/s throughout; conventions of :mod:`gyrocompass.core.conventions`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from collections.abc import Collection
from typing import Any, ClassVar

from gyrocompass.core.conventions import DEG_PER_RAD, RAD_PER_DEG, two_sigma_deg, wrap_deg_180
from gyrocompass.core.estimation.measurements import DifferencedRate
from gyrocompass.core.estimation.noise_model import FilterTuning, NoiseModel


@dataclass(frozen=True)
class HeadingReport:
    """What an estimator says of the heading of the stage zero.

    Attributes
    ----------
    heading_rad : float
        Heading of the sensing axis at stage angle 0, clockwise from true north, wrapped to
        [-pi, pi).
    var_rad2 : float
        Its variance as the estimator reports it.
    """

    heading_rad: float
    var_rad2: float

    @property
    def heading_deg(self) -> float:
        """The heading, deg, wrapped to [-180, 180)."""
        return float(wrap_deg_180(self.heading_rad * DEG_PER_RAD))

    @property
    def sd_deg(self) -> float:
        """Its reported 1-sigma, deg."""
        return math.sqrt(self.var_rad2) * DEG_PER_RAD

    @property
    def two_sigma_deg(self) -> float:
        """Its reported 2-sigma, deg: the bound every result quotes."""
        return two_sigma_deg(self.var_rad2)


class HeadingEstimator(ABC):
    """Base of the seek's heading estimators (see the module notes).

    Parameters
    ----------
    tuning : FilterTuning
        Noise of one differenced rate, of the temperature channel and of the stage, and the
        observable Earth rate, from the sensor's noise model
        (:func:`~gyrocompass.core.estimation.noise_model.paper_ekf_tuning`).
    model : NoiseModel, optional
        The sensor's whole noise model, for estimators that weigh dwells by it.
    stage_position_sd_deg : float
        The stage's random positioning error per move, deg.

    Attributes
    ----------
    name : str
        The registry name (``--estimator NAME``).
    steers : bool
        Whether the seek may turn the stage by this estimator's heading.  A batch refit that
        needs pairs at several angles before it has an answer does not steer; the seek then turns
        by the paper's EKF and reports this estimator.
    """

    name: ClassVar[str] = ""
    steers: ClassVar[bool] = True

    def __init__(self, tuning: FilterTuning, *, model: NoiseModel | None = None,
                 stage_position_sd_deg: float = 0.0) -> None:
        self.tuning = tuning
        self.model = model
        self.stage_position_sd_deg = stage_position_sd_deg

    @abstractmethod
    def start(self, heading_of_zero_rad: float, var_rad2: float, stage_angle_rad: float) -> None:
        """Begin from a prior on the heading of the stage zero.

        Parameters
        ----------
        heading_of_zero_rad : float
            Prior mean, rad.
        var_rad2 : float
            Prior variance, rad^2 (> 0).
        stage_angle_rad : float
            The stage angle now, rad, from which the rotations given to :meth:`predict` count.
        """

    @abstractmethod
    def predict(self, rotation_rad: float) -> None:
        """Propagate over a known rotation of the stage (eq. 5), rad."""

    @abstractmethod
    def update(self, pair: DifferencedRate) -> None:
        """Fuse one reversal pair (eq. 3) measured at ``pair.stage_angle_rad``."""

    @abstractmethod
    def estimate(self) -> HeadingReport | None:
        """The heading of the stage zero now, or None while there is none."""

    def axis_heading_rad(self, stage_angle_rad: float) -> float:
        """The heading of the sensing axis with the stage at ``stage_angle_rad`` (what a seek
        steers by), rad, not wrapped.

        Raises
        ------
        ValueError
            While the estimator has no estimate.
        """
        report = self.estimate()
        if report is None:
            raise ValueError(f"{self.name} has no heading yet")
        return report.heading_rad + stage_angle_rad

    def next_stage_angle_deg(self, reference_deg: float) -> float | None:
        """Where this estimator wants the next pair's omega+ dwell (deg), or None: at the estimated
        east, as the paper's loop.  ``reference_deg`` is the last pair's omega+ angle."""
        return None

    def diagnostics(self) -> dict[str, Any]:
        """What else the estimator can say of its estimate, for the result (plain values)."""
        return {}

    def nis(self) -> list[float]:
        """Normalised innovations squared, one per update (empty for an estimator without)."""
        return []

    def nis_dof(self) -> int:
        """Degrees of freedom of one update's NIS (measurements per update)."""
        return 1

    @abstractmethod
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue, as plain JSON values."""

    @abstractmethod
    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from a :meth:`state_dict`; raises ValueError when it is malformed."""


class SeekTracker:
    """The loop of a seek: every estimator sees the same rotations and pairs, in order.

    The live seek calls :meth:`add_pair` after every reversal pair; a replay calls it for every
    recorded pair, so both give the same estimates by construction.

    Parameters
    ----------
    estimators : dict of str to HeadingEstimator
        The estimators to run, by name.
    every_pair : collection of str, optional
        The estimators whose estimate :meth:`add_pair` returns (default: all); the others take
        every pair but are asked only when someone needs them (a batch fit's search is most of
        its cost).
    """

    def __init__(self, estimators: dict[str, HeadingEstimator], *, every_pair: Collection[str] | None = None) -> None:
        self.estimators = estimators
        self.every_pair = None if every_pair is None else frozenset(every_pair)
        self.reference_deg = 0.0

    def start(self, heading_of_zero_rad: float, var_rad2: float, stage_angle_deg: float) -> None:
        """Start every estimator from the same prior, the stage at ``stage_angle_deg``."""
        self.reference_deg = float(stage_angle_deg)
        for est in self.estimators.values():
            est.start(heading_of_zero_rad, var_rad2, stage_angle_deg * RAD_PER_DEG)

    def add_pair(self, pair: DifferencedRate, plus_stage_angle_deg: float) -> dict[str, HeadingReport | None]:
        """Predict with the rotation to the pair's omega+ angle (as read back), then update.

        Returns the estimates after the pair, by estimator name (those of ``every_pair``).
        """
        rotation_rad = float(wrap_deg_180(plus_stage_angle_deg - self.reference_deg)) * RAD_PER_DEG
        self.reference_deg = float(plus_stage_angle_deg)
        out: dict[str, HeadingReport | None] = {}
        for name, est in self.estimators.items():
            est.predict(rotation_rad)
            est.update(pair)
            if self.every_pair is None or name in self.every_pair:
                out[name] = est.estimate()
        return out

    def state_dict(self) -> dict[str, Any]:
        """The reference angle and every estimator's state."""
        return {"reference_deg": self.reference_deg,
                "estimators": {name: est.state_dict() for name, est in self.estimators.items()}}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state_dict` (the same estimator names)."""
        try:
            self.reference_deg = float(state["reference_deg"])
            saved = state["estimators"]
            if set(saved) != set(self.estimators):
                raise ValueError(f"estimators {sorted(saved)} saved, {sorted(self.estimators)} expected")
            for name, est in self.estimators.items():
                est.load_state_dict(saved[name])
        except (KeyError, TypeError) as exc:
            raise ValueError(f"malformed tracker state ({exc})") from None
