"""The heading estimators by name: what ``--estimator NAME`` chooses, for ``run seek``, ``replay``
and Monte-Carlo campaigns alike.

Adding an estimator is one module with a :class:`~.heading.HeadingEstimator` subclass and one line
in :data:`ESTIMATORS` (or a call to :func:`register_estimator`).
"""

from __future__ import annotations

from gyrocompass.core.estimation.batch import BatchGNEstimator
from gyrocompass.core.estimation.gls import BestEstimator, GLSEstimator
from gyrocompass.core.estimation.heading import HeadingEstimator
from gyrocompass.core.estimation.noise_model import FilterTuning, NoiseModel
from gyrocompass.core.estimation.paper_ekf import PaperEKFEstimator
from gyrocompass.core.estimation.quadrant import SineFitEstimator

ESTIMATORS: dict[str, type[HeadingEstimator]] = {
    PaperEKFEstimator.name: PaperEKFEstimator,
    BatchGNEstimator.name: BatchGNEstimator,
    SineFitEstimator.name: SineFitEstimator,
    GLSEstimator.name: GLSEstimator,
    BestEstimator.name: BestEstimator,
}


def register_estimator(cls: type[HeadingEstimator]) -> type[HeadingEstimator]:
    """Add an estimator class under its ``name`` (usable as a decorator); returns the class.

    Raises
    ------
    ValueError
        If the name is empty or already taken by another class.
    """
    if not cls.name:
        raise ValueError(f"{cls.__name__} has no name")
    if ESTIMATORS.get(cls.name, cls) is not cls:
        raise ValueError(f"estimator name {cls.name!r} is taken by {ESTIMATORS[cls.name].__name__}")
    ESTIMATORS[cls.name] = cls
    return cls


def estimator_names() -> list[str]:
    """The registered names, in registration order."""
    return list(ESTIMATORS)


def make_estimator(name: str, tuning: FilterTuning, *, model: NoiseModel | None = None,
                   stage_position_sd_deg: float = 0.0) -> HeadingEstimator:
    """A new estimator by name, told the filter tuning, the sensor's noise model and the stage's
    positioning error.

    Raises
    ------
    ValueError
        For an unknown name (the message lists the known ones).
    """
    try:
        cls = ESTIMATORS[name]
    except KeyError:
        raise ValueError(f"estimator {name!r} is unknown; use {', '.join(ESTIMATORS)}") from None
    return cls(tuning, model=model, stage_position_sd_deg=stage_position_sd_deg)
