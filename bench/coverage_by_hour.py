"""Coverage of the reported 2-sigma at every hour, for every heading protocol: the sensor file
right and 30 % off both ways, in a quiet lab and in one with spikes and bias steps.

    python bench/coverage_by_hour.py [--runs 1000] [--hours 4] [--out docs/coverage-by-hour.md]

Each row is one ``gyrocompass montecarlo`` command on the paper's sensor at the paper's latitude
(the campaigns' lab of docs/north-finding.md, true headings uniform), its coverage read hour by
hour from the per-step results it stores (the share of runs whose true error lies inside their
2-sigma then, with the exact binomial 95 % interval of the worst hour).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from north_finding import RIG, mis_specified
from scipy import stats

from gyrocompass.campaigns.results_dir import CampaignDir
from gyrocompass.campaigns.summary import at_hours, over_time

PROTOCOLS = {"seek": ["--protocol", "seek", "--estimator", "best"], "indexing": ["--protocol", "indexing"],
             "carousel": ["--protocol", "carousel"]}
FILES = {"right": None, "noise +30 %": 1.3, "noise -30 %": 0.7}
DISTURBED = "[spikes]\nper_hour = 0.5\nsteps_per_hour = 0.5\nstep_deg_s = 0.005\n"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--hours", type=int, default=4)
    ap.add_argument("--out", default="docs/coverage-by-hour.md")
    ap.add_argument("--only", default=None, metavar="PROTOCOL:FILE:LAB",
                    help="one row alone (e.g. 'seek:noise +30 %%:spikes and steps'), printed, no page written")
    a = ap.parse_args()
    only = tuple(a.only.split(":")) if a.only else None
    hours = list(range(1, a.hours + 1))
    lines = [HEAD.format(runs=a.runs, hours=a.hours, disturbed=DISTURBED.strip()),
             "| protocol | sensor file | lab | " + " | ".join(f"{h} h" for h in hours)
             + " | worst hour [95 % interval] | within 93-97 % | command |",
             "|---|---|---|" + "---|" * len(hours) + "---|---|---|"]
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)
        labs = {"quiet": tmp / "quiet.toml", "spikes and steps": tmp / "disturbed.toml"}
        labs["quiet"].write_text(RIG)
        labs["spikes and steps"].write_text(RIG + DISTURBED)
        for protocol, extra in PROTOCOLS.items():
            for label, scale in FILES.items():
                for lab, path in labs.items():
                    if only is not None and only != (protocol, label, lab):
                        continue
                    args = ["--runs", str(a.runs), "--rig", "LAB.toml", "--duration", f"{a.hours}h",
                            "--initial-offset", "random", "--seed", "2026", *extra]
                    real = [x.replace("LAB.toml", str(path)) for x in args]
                    if scale is not None:
                        told = mis_specified(tmp, "scc1300-d02", scale, 1.0)
                        args += ["--filter-sensor", f"scc1300-d02-{'hi' if scale > 1 else 'lo'}.toml"]
                        real += ["--filter-sensor", str(told)]
                    out = tmp / f"{protocol}-{label}-{lab}".replace(" ", "_").replace("%", "")
                    res = subprocess.run([sys.executable, "-m", "gyrocompass", "montecarlo", *real, "--out", str(out),
                                          "--json"], capture_output=True, text=True)
                    if res.returncode:
                        raise SystemExit(res.stderr)
                    summary = json.loads(res.stdout)
                    name = next(iter(summary["estimators"]))
                    steps, _ = CampaignDir(out).read()
                    by_hour = at_hours(over_time(steps, name, summary["runs"]), hours)
                    cover = [h["coverage_two_sigma"] for h in by_hour]
                    known = [c for c in cover if c is not None]
                    worst = min(known, key=lambda c: -abs(c - 0.9545)) if known else None
                    if worst is None:
                        span = "-"
                    else:
                        ci = stats.binomtest(round(worst * summary["runs"]), summary["runs"]).proportion_ci(0.95)
                        span = f"{100 * worst:.1f} % [{100 * ci.low:.1f}, {100 * ci.high:.1f}]"
                    within = "yes" if known and all(0.93 <= c <= 0.97 for c in known) else "no"
                    cells = " | ".join("-" if c is None else f"{100 * c:.1f} %" for c in cover)
                    lines.append(f"| {protocol} | {label} | {lab} | {cells} | {span} | {within} | "
                                 f"`gyrocompass montecarlo {' '.join(args)} --out DIR` |")
                    print(lines[-1], file=sys.stderr)
    if only is not None:
        return 0
    lines.append(TAIL)
    Path(a.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {a.out}")
    return 0


HEAD = """# Coverage of the 2-sigma at every hour, every protocol

Made with `python bench/coverage_by_hour.py --runs {runs} --hours {hours}`: the SCC1300-D02 at
61.449 deg on the campaigns' lab of `docs/north-finding.md` (tilted stage, backlash), {runs} runs
a row, true headings uniform over 360 deg, the same seeds for every row.  "Sensor file" is what
the estimator is told (`--filter-sensor`: the preset's noise figures scaled, the simulated gyro
unchanged); "spikes and steps" adds to the lab

```toml
{disturbed}
```

(four 1 deg/s x 2 s spikes and four bias steps of 0.005 deg/s per 8 h on average).  Each hour's
figure is the share of runs whose true error then lies inside their reported 2-sigma; "worst
hour" is the one farthest from 95.45 %, with its exact binomial 95 % interval.
"""

TAIL = """
A file that says the gyro is noisier than it is (+30 %) widens the 2-sigma and a quieter one
(-30 %) narrows it only as far as the residuals allow: `best` scales its 2-sigma by the
residuals' own variance factor (the file worth one pseudo-degree of freedom), so either way the
coverage is set by the data.
"""


if __name__ == "__main__":
    sys.exit(main())
