"""Figures of a session, after the paper's figs. 5, 6 and 7, plus temperature and stage angle."""

from __future__ import annotations

import io

import numpy as np


def _fig():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _finish(fig, ax, *, xlabel: str, title: str, ylabel: str | None = None) -> bytes:
    """Labels, grid, legend, then the PNG (the common end of every session figure)."""
    ax.set_xlabel(xlabel)
    if ylabel is not None:
        ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return png_bytes(fig)


def png_bytes(fig) -> bytes:
    """A figure as PNG bytes (the figure is closed)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return buf.getvalue()


def _full_error_axis(ax, err_deg, two_sigma_deg) -> None:
    """An error axis that shows a whole run: linear within +-1 deg, logarithmic beyond, up to the
    largest error or bound (at most 180 deg), so the first hours' wide bounds are not cut off
    while the last hours' tenths of a degree stay readable."""
    vals = np.concatenate([np.abs(np.asarray(err_deg, float)), np.asarray(two_sigma_deg, float)])
    vals = vals[np.isfinite(vals)]
    top = min(180.0, max(2.0, float(vals.max()) * 1.2)) if vals.size else 10.0
    from matplotlib.ticker import FuncFormatter, SymmetricalLogLocator

    ax.set_yscale("symlog", linthresh=1.0, linscale=1.0)
    ax.set_ylim(-top, top)
    ax.yaxis.set_major_locator(SymmetricalLogLocator(base=10, linthresh=1.0, subs=[1.0, 3.0]))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))


def heading_figure(times_s, heading_deg, sd_deg, true_heading_deg=None) -> bytes:
    """Fig. 7: the heading estimate with its 2-sigma bounds (and the error where truth is known)."""
    plt = _fig()
    t = np.asarray(times_s) / 3600.0
    h = np.asarray(heading_deg)
    s = 2 * np.asarray(sd_deg)
    fig, ax = plt.subplots(figsize=(7.5, 4.2), dpi=110)
    if true_heading_deg is not None:
        err = (h - true_heading_deg + 180.0) % 360.0 - 180.0
        ax.plot(t, err, lw=1.6, label="estimation error")
        ax.fill_between(t, -s, s, alpha=0.2, label="2-sigma bounds")
        ax.axhline(0, color="k", lw=0.8)
        ax.set_ylabel("heading error (deg; log beyond +-1)")
        _full_error_axis(ax, err, s)
    else:
        ax.plot(t, h, lw=1.6, label="heading of the stage zero")
        ax.fill_between(t, h - s, h + s, alpha=0.2, label="2-sigma bounds")
        ax.set_ylabel("heading (deg)")
    return _finish(fig, ax, xlabel="time (h)", title="Heading estimate (fig. 7)")


def earth_rate_figure(times_s, rate_deg_s, sd_deg_s, theoretical_deg_s=None, *, label: str = "observable Earth rate",
                      reference_label: str = "theoretical", title: str = "Earth-rate estimation (fig. 5)") -> bytes:
    """Fig. 5: the Earth-rate estimate (or another rate an experiment estimates) with 2-sigma and
    the theoretical (reference) value where one is known."""
    plt = _fig()
    t = np.asarray(times_s) / 3600.0
    w = np.asarray(rate_deg_s) * 1e3
    s = 2 * np.asarray(sd_deg_s) * 1e3
    fig, ax = plt.subplots(figsize=(7.5, 4.2), dpi=110)
    ax.plot(t, w, lw=1.6, label="estimate")
    ax.fill_between(t, w - s, w + s, alpha=0.2, label="2-sigma")
    if theoretical_deg_s is not None:
        ref = theoretical_deg_s * 1e3
        ax.axhline(ref, color="k", ls="--", lw=1, label=f"{reference_label} {ref:.3f}")
        if ref > 0:
            ax.set_ylim(0, 2.5 * ref)
    return _finish(fig, ax, xlabel="time (h)", ylabel=f"{label} (1e-3 deg/s)", title=title)


def sweep_figure(positions_deg, delta_deg_s, heading_deg, amplitude_deg_s) -> bytes:
    """Fig. 6: differenced rates against stage angle, with the fitted sine."""
    plt = _fig()
    p = np.asarray(positions_deg)
    fig, ax = plt.subplots(figsize=(7.5, 4.2), dpi=110)
    ax.plot(p, np.asarray(delta_deg_s) * 1e3, "o", ms=4, label="differenced rate (eq. 3)")
    fine = np.linspace(p.min(), p.max(), 400)
    ax.plot(fine, amplitude_deg_s * 1e3 * np.cos(np.radians(heading_deg + fine)), lw=1.2, label="fitted sine")
    return _finish(fig, ax, xlabel="stage angle (deg)", ylabel="differenced rate (1e-3 deg/s)", title="Sweep (fig. 6)")


def environment_figure(time_s, temperature_c, stage_angle_deg) -> bytes:
    """Temperature and stage angle over time (PNG bytes)."""
    plt = _fig()
    t = np.asarray(time_s) / 3600.0
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7.5, 4.8), dpi=110, sharex=True)
    a1.plot(t, temperature_c, lw=0.8)
    a1.set_ylabel("temperature (degC)")
    a1.grid(alpha=0.3)
    a2.plot(t, stage_angle_deg, lw=0.8, drawstyle="steps-post")
    a2.set_ylabel("stage angle (deg)")
    a2.set_xlabel("time (h)")
    a2.grid(alpha=0.3)
    fig.tight_layout()
    return png_bytes(fig)


def dwell_means_figure(times_s, means_deg_s, stage_angles_deg) -> bytes:
    """Every dwell's mean rate against time, coloured by the stage angle (PNG bytes)."""
    plt = _fig()
    t = np.asarray(times_s) / 3600.0
    m = np.asarray(means_deg_s) * 1e3
    a = np.mod(np.asarray(stage_angles_deg), 360.0)
    fig, ax = plt.subplots(figsize=(7.5, 4.2), dpi=110)
    sc = ax.scatter(t, m, c=a, cmap="twilight", vmin=0, vmax=360, s=14, label="dwell mean")
    fig.colorbar(sc, ax=ax, label="stage angle (deg)")
    return _finish(fig, ax, xlabel="time (h)", ylabel="dwell mean rate (1e-3 deg/s)", title="Dwell means")


def raw_rate_figure(times_s, min_deg_s, max_deg_s, mean_deg_s) -> bytes:
    """The recorded rate per time column: the band from its least to its largest sample and its
    mean (PNG bytes)."""
    plt = _fig()
    fig, ax = plt.subplots(figsize=(7.5, 3.6), dpi=110)
    t = np.asarray(times_s) / 3600.0
    ax.fill_between(t, min_deg_s, max_deg_s, step="mid", alpha=0.35, lw=0, label="least to largest sample")
    ax.plot(t, mean_deg_s, lw=0.8, color="k", label="mean per column")
    return _finish(fig, ax, xlabel="time (h)", ylabel="rate (deg/s)", title="Raw rate (min/max per column)")


def estimators_figure(by_estimator: dict, true_heading_deg=None) -> bytes:
    """Every estimator's heading of the stage zero over time (the live one and the refits), with
    its 2-sigma band; against the simulated truth where it is known (PNG bytes).

    ``by_estimator`` maps a name to its times (s), headings (deg) and 1-sigma (deg)."""
    plt = _fig()
    fig, ax = plt.subplots(figsize=(7.5, 4.2), dpi=110)
    drawn, bands = [np.zeros(0)], [np.zeros(0)]
    for name, (times_s, h, sd) in by_estimator.items():
        t = np.asarray(times_s) / 3600.0
        h, s = np.asarray(h, float), 2 * np.asarray(sd, float)
        if true_heading_deg is not None:
            h = (h - true_heading_deg + 180.0) % 360.0 - 180.0
        line, = ax.plot(t, h, lw=1.4, label=name)
        ax.fill_between(t, h - s, h + s, color=line.get_color(), alpha=0.12)
        drawn.append(h)
        bands.append(s)
    if true_heading_deg is not None:
        ax.axhline(0, color="k", lw=0.8)
        _full_error_axis(ax, np.concatenate(drawn), np.concatenate(bands))
    return _finish(fig, ax, xlabel="time (h)",
                   ylabel="error vs the simulated truth (deg; log beyond +-1)" if true_heading_deg is not None
                   else "heading (deg)",
                   title="Each estimator, with its 2-sigma")


def innovation_figure(times_s, nis, bound: float) -> bytes:
    """The paper EKF's normalised innovation squared per pair, its running mean and the bound a
    consistent filter stays under (PNG bytes)."""
    plt = _fig()
    t = np.asarray(times_s) / 3600.0
    v = np.asarray(nis, float)
    fig, ax = plt.subplots(figsize=(7.5, 3.6), dpi=110)
    ax.semilogy(t, v, ".", ms=4, label="NIS of each pair")
    ax.semilogy(t, np.cumsum(v) / np.arange(1, v.size + 1), lw=1.2, label="running mean (1 for a consistent filter)")
    ax.axhline(bound, color="k", ls="--", lw=0.9, label=f"99.9 % bound of one pair's NIS ({bound:.1f})")
    return _finish(fig, ax, xlabel="time (h)", ylabel="NIS", title="Paper EKF innovations")
