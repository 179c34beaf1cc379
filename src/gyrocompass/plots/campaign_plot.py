"""A campaign's figure: error percentiles and the reported 2-sigma over time, per estimator, with
the Cramer-Rao 2-sigma of the same schedule."""

from __future__ import annotations

from typing import Any

import numpy as np


def plot_campaign(summary: dict[str, Any], path: str, *, crb: tuple[list[float], list[float]] | None = None,
                  title: str = "") -> None:
    """Write a PNG: per estimator (one colour) the median and 95th percentile of ``|error|`` and
    the median reported 2-sigma against hours; the Cramer-Rao 2-sigma (times s, values) in black."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    unit = str(summary.get("unit", ""))
    quantity = str(summary.get("quantity", "estimate"))
    fig, ax = plt.subplots(figsize=(8, 5))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (name, entry) in enumerate(summary["estimators"].items()):
        s = entry["over_time"]
        t = np.array(s["t_s"]) / 3600.0
        c = colours[i % len(colours)]
        ax.plot(t, s["abs_error_p95"], color=c, lw=1.8, label=f"{name}: 95th percentile of |error|")
        ax.plot(t, s["abs_error_p50"], color=c, lw=1.0, ls=":", label=f"{name}: median |error|")
        ax.plot(t, s["two_sigma_median"], color=c, lw=1.0, ls="--", label=f"{name}: median reported 2-sigma")
    if crb is not None:
        ax.plot(np.array(crb[0]) / 3600.0, crb[1], color="black", lw=1.2, label="Cramer-Rao 2-sigma")
    ax.set_yscale("log")
    ax.set_xlabel("time (h)")
    ax.set_ylabel(f"error of the {quantity} and 2-sigma ({unit})")
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title(title or f"{summary['runs']} runs")
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
