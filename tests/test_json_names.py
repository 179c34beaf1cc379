"""Every command's JSON keys are the README's, and follow its one naming rule."""

import json
import re
from pathlib import Path

import numpy as np

from gyrocompass.cli.main import main

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()
SECTION = README.split("## JSON outputs", 1)[1].split("\n## ", 1)[0]
UNITS = ("_deg", "_deg_s", "_s", "_h", "_hz", "_deg_h", "_deg_rth", "_deg_h_rth", "_deg_h2", "_c", "_sd",
         "_rth", "_ug", "_m_s", "_m_s2")
NESTED = ("noise", "verdict", "outliers", "time", "allan", "tilt", "verify", "candidates")


def _documented(command: str) -> set[str]:
    row = next(line for line in SECTION.splitlines() if line.startswith(f"| `{command}`"))
    return set(re.findall(r"`([a-z0-9_]+)`", row.split("|")[2]))


def _keys(doc: dict) -> set[str]:
    out = set()
    for k, v in doc.items():
        out.add(k)
        if k in NESTED and isinstance(v, dict):
            out |= _keys(v)
        if k in NESTED and isinstance(v, list):
            for item in v:
                out |= _keys(item) if isinstance(item, dict) else set()
    return out


def _check(keys: set[str], command: str, kinds=("oadev",)) -> None:
    documented = _documented(command)
    if command == "run characterize":  # its allan object is allan's
        documented |= _documented("allan")
    for kind in kinds:  # allan's D, D_ci, D_edf, D_n
        documented |= {kind, f"{kind}_ci", f"{kind}_edf", f"{kind}_n"}
    assert keys <= documented, sorted(keys - documented)
    for k in keys:
        if "sigma" in k:
            assert "_two_sigma" in k or k.startswith("two_sigma"), k


def test_every_commands_keys_are_documented_and_follow_the_rule(tmp_path, capsys):
    rng = np.random.default_rng(0)
    rec = tmp_path / "g.csv"
    rec.write_text("time_s,rate_deg_s\n" + "".join(f"{i / 100:.2f},{v:.6f}\n" for i, v in enumerate(0.01 * rng.normal(size=20_000))))

    def run(argv):
        assert main([*argv, "--json"]) == 0
        return json.loads(capsys.readouterr().out.strip().splitlines()[-1])

    (one,) = run(["allan", str(rec), "--latitude", "45", "--deviation", "oadev,mdev"])  # always a list
    _check(_keys(one), "allan", ("oadev", "mdev"))
    _check(_keys(run(["predict", "--latitude", "45", "--protocol", "earth-rate", "--duration", "2h"])), "predict")
    _check(_keys(run(["plan", "--latitude", "45", "--target-two-sigma", "5", "--budget", "2h", "--verify", "4"])), "plan")
    seek = run(["run", "seek", "--rate", "20", "--duration", "30min", "--dwell", "2min", "--session", str(tmp_path / "s")])
    _check(_keys(seek), "run seek")
    _check(_keys(run(["replay", str(tmp_path / "s")])), "run seek")
    _check(_keys(run(["run", "earth-rate", "--rate", "20", "--duration", "30min", "--dwell", "2min",
                      "--session", str(tmp_path / "e")])), "run earth-rate")
    _check(_keys(run(["run", "sweep", "--rate", "20", "--dwell", "1min", "--settle", "5s", "--duration", "2h",
                      "--session", str(tmp_path / "w")])), "run sweep")
    _check(_keys(run(["run", "indexing", "--rate", "20", "--duration", "40min", "--dwell", "2min",
                      "--session", str(tmp_path / "i")])), "run indexing")
    _check(_keys(run(["run", "characterize", "--rate", "20", "--duration", "20min",
                      "--session", str(tmp_path / "c")])), "run characterize")
    # and every key with a unit has it at its end (the rest: counts, flags, names, ratios)
    unitless = {"reaches_target", "input", "column", "units", "angle_units", "n_samples", "mean_rate", "confidence", "m", "noise_type_alpha",
                "readoff", "fit", "model", "can_gyrocompass", "status", "floor_fraction", "floor_reached", "reason",
                "reversal_pairs", "flagged", "count", "fraction", "first_indices", "stuck_samples", "stuck_fraction",
                "longest_identical_run", "longest_identical_run_start", "source", "uniform", "n_gaps",
                "max_jitter_fraction", "warnings", "notes", "sources", "sensor", "protocol", "session", "complete",
                "pairs", "dwells", "estimator", "quadrant_ambiguous", "variance_factor", "relative_error", "warning",
                "note", "sweep_prior", "ekf_mean_nis", "ekf_nis_bound", "allan", "noise", "verdict", "outliers", "time",
                "oadev", "oadev_ci", "oadev_edf", "oadev_n", "mdev", "mdev_ci", "mdev_edf", "mdev_n",
                "time_to_two_sigma_s", "cramer_rao_time_to_two_sigma_s", "tilt", "compensated", "n_dwells", "excluded_dwells",
                "candidates", "verify", "runs", "limited_by", "dead_time_factor", "flicker_factor", "quadrant_factor",
                "coverage_two_sigma", "positions", "off_east_factor", "runs_with_estimate", "engine"}
    for command in ("allan", "predict", "plan", "run seek", "run earth-rate", "run sweep", "run characterize",
                    "run indexing"):
        for k in _documented(command) - unitless:
            assert k.endswith(UNITS), (command, k)
