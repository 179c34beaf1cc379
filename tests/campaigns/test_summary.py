"""A campaign's summary adds up chunk by chunk: the same figures however the runs are split,
and quantiles over time within half a percent of numpy's exact ones, from histograms that hold
no run's rows."""

import json

import numpy as np
import pyarrow as pa
import pytest

from gyrocompass.campaigns.summary import CampaignSummary, summarize
from gyrocompass.experiments.base import HEADING

RUNS, STEPS = 400, 12


def _tables(rng, runs):
    """Steps and finals tables of ``runs`` made-up runs of two estimators (heavy-tailed errors)."""
    steps = {c: [] for c in ("run", "seed", "estimator", "step", "t_s", "estimate", "sd", "truth", "error")}
    finals = {c: [] for c in ("run", "seed", "estimator", "json")}
    for run in runs:
        for name, scale in (("a", 1.0), ("b", 3.0)):
            reached = STEPS - (run % 3)  # some runs stop early
            for k in range(reached):
                sd = scale * 10.0 / (k + 1) * (1 + 0.1 * rng.random())
                err = sd * rng.standard_t(4)
                for c, v in zip(steps, (run, run, name, k, 600.0 * (k + 1) + rng.random(), err, sd, 0.0, err)):
                    steps[c].append(v)
            doc = {"heading_deg": err, "true_heading_deg": 0.0, "heading_two_sigma_deg": 2 * sd, "elapsed_s": 600.0 * reached,
                   "warning": "x" if run % 7 == 0 else None}
            for c, v in zip(finals, (run, run, name, json.dumps(doc))):
                finals[c].append(v)
    return pa.table(steps), pa.table(finals)


def test_chunks_add_up_to_the_whole_and_quantiles_are_numpys():
    rng = np.random.default_rng(3)
    steps, finals = _tables(rng, range(RUNS))
    whole = summarize(steps, finals, "seek", HEADING)
    acc = CampaignSummary("seek", HEADING, ["a", "b"])
    for lo in range(RUNS - 1, -1, -37):  # uneven chunks, in reverse order
        part = CampaignSummary("seek", HEADING)
        keep = pa.compute.and_(pa.compute.greater_equal(steps["run"], max(lo - 36, 0)), pa.compute.less_equal(steps["run"], lo))
        fkeep = pa.compute.and_(pa.compute.greater_equal(finals["run"], max(lo - 36, 0)), pa.compute.less_equal(finals["run"], lo))
        part.add_tables(steps.filter(keep), finals.filter(fkeep))
        acc.merge(part)
    merged = acc.result()
    assert merged["runs"] == whole["runs"] == RUNS
    for name in ("a", "b"):
        w, m = whole["estimators"][name], merged["estimators"][name]
        for key, value in w.items():
            if key == "over_time":
                for col, values in value.items():
                    assert m[key][col] == pytest.approx(values, rel=1e-12), col
            elif isinstance(value, dict):  # the times to thresholds: sums of times, to rounding
                assert m[key] == {x: None if v is None else pytest.approx(v, rel=1e-12) for x, v in value.items()}
            else:
                assert m[key] == (pytest.approx(value, rel=1e-12) if isinstance(value, float) else value), key
        # the quantiles over time against numpy's exact percentiles of the same rows
        names = steps["estimator"].to_numpy(zero_copy_only=False)
        k = steps["step"].to_numpy()[names == name]
        err = np.abs(steps["error"].to_numpy()[names == name])
        sd = steps["sd"].to_numpy()[names == name]
        assert len(w["over_time"]["t_s"]) == STEPS - 1  # the last step, reached by a third of the runs, is left out
        for i in range(STEPS - 1):
            at = k == i
            assert w["over_time"]["abs_error_p50"][i] == pytest.approx(np.percentile(err[at], 50), rel=5e-3)
            assert w["over_time"]["abs_error_p95"][i] == pytest.approx(np.percentile(err[at], 95), rel=5e-3)
            assert w["over_time"]["two_sigma_median"][i] == pytest.approx(2 * np.median(sd[at]), rel=5e-3)
            assert w["over_time"]["coverage_two_sigma"][i] == pytest.approx(np.mean(err[at] <= 2 * sd[at]), abs=1e-12)
        # the end figures are exact
        fin = [json.loads(j) for j, e in zip(finals["json"].to_pylist(), finals["estimator"].to_pylist()) if e == name]
        e = np.array([f["heading_deg"] for f in fin])
        assert w["final_abs_error_p95_deg"] == pytest.approx(np.percentile(np.abs(e), 95), rel=1e-12)
        assert w["warned"] == pytest.approx(np.mean([bool(f["warning"]) for f in fin]))


def test_a_chunks_summary_is_the_size_of_its_rows_not_of_the_histograms():
    import pickle

    rng = np.random.default_rng(4)
    steps, finals = _tables(rng, range(50))
    part = CampaignSummary("seek", HEADING)
    part.add_tables(steps, finals)
    # what a worker sends back for 50 runs: a few integers a row, not 12 steps of ~10 000 bins
    assert len(pickle.dumps(part)) < 20 * steps.num_rows + 40_000
