"""Predicted heading 2-sigma over time against the Cramer-Rao bound."""

from __future__ import annotations

import numpy as np


def plot_prediction(pred, path: str, *, title: str = "") -> None:
    """Write a PNG of a prediction's 2-sigma curves over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t_h = np.asarray(pred.times_s) / 3600.0
    fig, ax = plt.subplots(figsize=(7.5, 4.5), dpi=120)
    ax.semilogy(t_h, pred.heading_two_sigma_deg, lw=1.8, label=f"{pred.protocol} estimator 2-sigma")
    ax.semilogy(t_h, pred.cramer_rao_two_sigma_deg, "--", lw=1.4, label="Cramer-Rao bound 2-sigma")
    ax.semilogy(t_h, pred.allan_two_sigma_deg, ":", lw=1.2, label="Allan form sigma_A(T)/(A sqrt(2K)), x2")
    for target in (5, 2, 1):
        ax.axhline(target, color="0.6", lw=0.6)
    ax.set_xlabel("time (h)")
    ax.set_ylabel("heading 2-sigma (deg)")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
