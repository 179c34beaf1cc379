"""A small campaign run and summarised in memory (no results directory): what ``plan --verify``
measures its winner with.  The same runs (:func:`~.runs.iter_specs`), the same engine (the batched one
of :mod:`~.batched` for the seek with ``best``), the same chunks and the same summary
(:class:`~.summary.CampaignSummary`, each chunk reduced where it ran) as ``gyrocompass montecarlo``."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from typing import Any


from gyrocompass.campaigns.results_dir import run_chunk_tables
from gyrocompass.campaigns.batched import chunk_runs, run_chunk_batched, unsupported
from gyrocompass.campaigns.runs import campaign, iter_specs, spec_chunks, warm_worker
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
    first = next(iter_specs(experiment, config, rig, 1, root_seed=seed, initial_offset_deg=initial_offset_deg))
    batched = unsupported([first]) is None  # the seek with best: the batched engine, the same runs
    size = chunk_runs(runs) if batched else max(1, min(50, runs // (4 * workers)))
    chunks = spec_chunks(experiment, config, rig, runs, size, root_seed=seed, initial_offset_deg=initial_offset_deg)
    acc = CampaignSummary(experiment, kind.quantity)
    with ProcessPoolExecutor(max_workers=workers, initializer=warm_worker) as ex:
        campaign(None, ex, chunks=chunks, task=run_chunk_batched if batched else run_chunk_tables,
                 on_chunk=lambda k, chunk: acc.merge(chunk.summary))
    out = acc.result()
    out["engine"] = "batched" if batched else "per-run"
    return out



