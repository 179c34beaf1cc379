"""The Python interface in one import: configurations, rigs, experiments, the runner and sinks.

Run a seek on a simulated rig with nothing written to disk::

    from gyrocompass import api
    spec = api.load_sensor("scc1300-d02")
    rig = api.build_rig(api.SimRigConfig(sensor=spec, truth=api.Truth(latitude_deg=61.449, heading_of_zero_deg=0.0), seed=1))
    outcome = api.run_experiment(api.Seek(api.SeekConfig(latitude_deg=61.449, sensor=spec)), rig, [api.NullSink()])
    print(outcome.typed.heading_deg, outcome.typed.heading_two_sigma_deg)

Record a session instead with :func:`run_session` (a directory) and read it back with
:func:`replay_session`.
"""

from gyrocompass.analysis.replay import replay_session
from gyrocompass.analysis.scoring import score
from gyrocompass.core.estimation.heading import HeadingEstimator, HeadingReport
from gyrocompass.core.estimation.estimator_registry import ESTIMATORS, register_estimator
from gyrocompass.devices.rig_kinds import build_rig
from gyrocompass.devices.sim.sim_rig import SimRigConfig
from gyrocompass.devices.sim.stage import StageSpec
from gyrocompass.devices.sim.world import Truth
from gyrocompass.experiments.characterize import Characterize, CharacterizeConfig
from gyrocompass.experiments.earth_rate import EarthRate, EarthRateConfig
from gyrocompass.experiments.registry import EXPERIMENTS
from gyrocompass.experiments.seek import Seek, SeekConfig, SeekResult
from gyrocompass.experiments.sweep import Sweep, SweepConfig
from gyrocompass.io.sensor_files import load_sensor
from gyrocompass.sessions.runner import RunOutcome, resume_session, run_experiment, run_session
from gyrocompass.sessions.sinks import CallbackSink, NullSink

__all__ = [
    "replay_session", "score", "HeadingEstimator", "HeadingReport", "ESTIMATORS", "register_estimator", "build_rig",
    "SimRigConfig", "StageSpec", "Truth", "Characterize", "CharacterizeConfig", "EarthRate", "EarthRateConfig",
    "EXPERIMENTS", "Seek", "SeekConfig", "SeekResult", "Sweep", "SweepConfig", "load_sensor", "RunOutcome",
    "resume_session", "run_experiment", "run_session", "CallbackSink", "NullSink",
]
