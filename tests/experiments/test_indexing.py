"""``indexing``: N positions evenly round the circle in reversal pairs, the heading by ``best``.

The schedule is checked from the recorded stage angles; the estimate's honesty on dwell means
from a generator written here (the Earth rate at each dwell's true angle, a turn-on bias, white
noise of the gyro's angle random walk, optionally 30 % above what the estimator is told), fed
through the experiment's own estimation from uniformly random true headings.  With 600 runs, an
interval that covers 95.45 % has at least 557 inside with probability 0.998, one that covers 90 %
with probability 0.01 (binomial)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gyrocompass.cli.main import main
from gyrocompass.core.conventions import wrap_deg_180
from gyrocompass.core.estimation.measurements import Dwell
from gyrocompass.experiments.indexing import Indexing, IndexingConfig
from gyrocompass.io.sensor_files import load_sensor

LAT = 61.449
A_DEG_S = 360.0 / 86164.0905 * math.cos(math.radians(LAT))  # WGS84's sidereal day, a levelled axis at east
SPEC = load_sensor("scc1300-d02").with_changes(bias_instability_deg_h=0.0, rrw_deg_h_rth=0.0, temp_coeff_deg_s_per_c=0.0)
RUNS, NEED = 600, 557


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


@pytest.mark.parametrize("positions,angles", [(4, {0.0, 90.0, 180.0, 270.0}), (8, {45.0 * k for k in range(8)})])
def test_the_stage_visits_the_positions_in_reversal_pairs(tmp_path, capsys, positions, angles):
    session = tmp_path / "s"
    _json(capsys, ["run", "indexing", "--positions", str(positions), "--rate", "20", "--duration", "90min",
                   "--dwell", "1min", "--true-heading", "20", "--session", str(session), "--json"])
    records = [json.loads(line) for line in (session / "manifest.jsonl").read_text().splitlines()]
    dwells = [d for r in records if r["type"] == "step" for d in r["dwells"]]
    seen = [round(d["stage_angle_deg"] % 360.0, 3) for d in dwells]
    assert set(seen) == angles
    for plus, minus in zip(seen[0::2], seen[1::2]):  # each pair half a turn apart
        assert (minus - plus) % 360.0 == pytest.approx(180.0)
    # replay re-estimates the live result from the recorded samples
    replayed = _json(capsys, ["replay", str(session), "--json"])
    live = next(r for r in reversed(records) if r["type"] == "end")["result"]
    assert replayed["heading_deg"] == pytest.approx(live["heading_deg"], abs=1e-9)


def _run(truth_deg: float, rng, noise_scale: float, positions: int, pairs: int = 24) -> tuple[float, float]:
    exp = Indexing(IndexingConfig(latitude_deg=LAT, sensor=SPEC, dwell_s=300.0, settle_s=10.0, positions=positions,
                                  duration_s=pairs * 640.0))
    state = exp.initial_state(0.0)
    sd = SPEC.arw_deg_rth / 60.0 / math.sqrt(300.0) * noise_scale
    bias = float(rng.normal(0.0, 0.05))
    t = 0.0
    for k in range(2 * pairs):
        angle = exp.angle_deg(k)
        mean = A_DEG_S * math.cos(math.radians(truth_deg + angle)) + bias + sd * float(rng.standard_normal())
        exp.feed_dwell(state, Dwell(t + 20.0, t + 320.0, angle, mean, 25.0, 6000, 600), "minus" if k % 2 else "plus")
        t += 320.0
    res = exp.result(state)
    return float(wrap_deg_180(res.heading_deg - truth_deg)), res.heading_two_sigma_deg


@pytest.mark.slow
@pytest.mark.parametrize("noise_scale,positions", [(1.0, 4), (1.3, 8)])
def test_its_two_sigma_is_honest_from_any_heading(noise_scale, positions):
    rng = np.random.default_rng(int(10 * noise_scale) + positions)
    runs = np.array([_run(float(rng.uniform(-180, 180)), rng, noise_scale, positions) for _ in range(RUNS)])
    inside = int(np.sum(np.abs(runs[:, 0]) <= runs[:, 1]))
    assert inside >= NEED, inside
    # never confidently wrong: no run off by more than twice its 2-sigma and 10 deg
    assert not np.any((np.abs(runs[:, 0]) > 2 * runs[:, 1]) & (np.abs(runs[:, 0]) > 10.0))
    # white noise, all round the circle: the information is half the seek's at east, so the
    # 2-sigma after 24 pairs is sqrt(2) x 2 N / (A sqrt(T)) (T the dwell time), within 25 %
    t_s = 24 * 2 * 300.0
    white = math.degrees(2 * (SPEC.arw_deg_rth / 60.0) / (A_DEG_S * math.sqrt(t_s))) * noise_scale
    assert float(np.median(runs[:, 1])) == pytest.approx(math.sqrt(2) * white, rel=0.25)


@pytest.mark.parametrize("args,match", [
    (["run", "indexing", "--positions", "5"], "--positions"),
    (["run", "seek", "--positions", "8"], "--positions does not apply to seek"),
])
def test_bad_positions_are_one_line(tmp_path, capsys, args, match):
    assert main([*args, "--session", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1 and not (tmp_path / "s").exists()
