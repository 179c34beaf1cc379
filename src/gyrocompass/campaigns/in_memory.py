"""A small campaign run and summarised in memory (no results directory): what ``plan --verify``
measures its winner with.  The same runs (:func:`~.runs.make_specs`), the same chunks and the same
summary (:class:`~.summary.CampaignSummary`, each chunk reduced where it ran) as ``gyrocompass montecarlo``."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from typing import Any


from gyrocompass.campaigns.results_dir import run_chunk_tables
from gyrocompass.campaigns.runs import campaign, make_specs
from gyrocompass.campaigns.summary import CampaignSummary
from gyrocompass.devices.sim.sim_rig import SimRigConfig
from gyrocompass.experiments.base import ExperimentConfig
from gyrocompass.experiments.registry import experiment_class


def measure(experiment: str, config: ExperimentConfig, rig: SimRigConfig, runs: int, *, seed: int = 0,
            initial_offset_deg: float | None = None, workers: int = 2) -> dict[str, Any]:
    """The summary of ``runs`` simulated runs (uniform random starts where the truth is given from
    east, ``initial_offset_deg`` None), on a pool of ``workers`` processes."""
    kind = experiment_class(experiment)
    if kind.quantity is None:
        raise ValueError(f"{experiment} has no result to score")
    specs = make_specs(experiment, config, rig, runs, root_seed=seed, initial_offset_deg=initial_offset_deg)
    acc = CampaignSummary(experiment, kind.quantity)
    with ProcessPoolExecutor(max_workers=workers) as ex:
        campaign(specs, ex, chunk_size=max(1, min(50, runs // (4 * workers))), task=run_chunk_tables,
                 on_chunk=lambda k, chunk: acc.merge(chunk.summary))
    return acc.result()



