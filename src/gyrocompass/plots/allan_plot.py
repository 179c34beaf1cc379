"""Allan deviation plot in the manner of fig. 1 of Iozan et al. 2012.

Log-log deviation with its confidence band for each input, the fitted five-term noise model, and
the observable Earth rate ``Omega_e cos(lat)`` (dashed) with a tenth of it (dotted), the yardstick
of section 3.1.
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from typing import IO

import numpy as np

from gyrocompass.core.allan.kinds import ANGLE_KINDS
from gyrocompass.core.allan.noise_terms import five_term_avar, gauss_markov_avar_shape
from gyrocompass.core.conventions import (
    deg_h_rth_to_deg_s_rts,
    deg_h_to_deg_s,
    deg_rth_to_deg_rts,
    SECONDS_PER_HOUR,
)
from gyrocompass.core.physics.earth import horizontal_earth_rate_deg_s


def _term_avars(taus: np.ndarray, fit: dict) -> dict[str, np.ndarray]:
    """Each fitted term's own Allan variance, (deg/s)^2, from the model's one formula
    (:func:`five_term_avar` with the other terms at zero, and the Gauss-Markov shape)."""
    coef = {"quantization_deg": fit["quantization_deg"].value,
            "arw_deg_rts": deg_rth_to_deg_rts(fit["arw_deg_rth"].value),
            "bias_instability_deg_s": deg_h_to_deg_s(fit["bias_instability_deg_h"].value),
            "rrw_deg_s_rts": deg_h_rth_to_deg_s_rts(fit["rrw_deg_h_rth"].value),
            "rate_ramp_deg_s2": fit["rate_ramp_deg_h2"].value / SECONDS_PER_HOUR**2}
    labels = {"quantization_deg": "quantisation", "arw_deg_rts": "ARW", "bias_instability_deg_s": "flicker",
              "rrw_deg_s_rts": "RRW", "rate_ramp_deg_s2": "ramp"}
    out = {labels[k]: five_term_avar(taus, **{name: (v if name == k else 0.0) for name, v in coef.items()})
           for k in coef}
    if "gm_bias_tau_s" in fit and fit["gm_bias_sd_deg_s"].value > 0:
        out["Gauss-Markov"] = fit["gm_bias_sd_deg_s"].value ** 2 * gauss_markov_avar_shape(taus, fit["gm_bias_tau_s"].value)
    return out


def _model_deg_s(taus: np.ndarray, fit: dict) -> np.ndarray:
    return np.sqrt(sum(_term_avars(taus, fit).values()))


def _draw_terms(ax, noise, taus) -> None:
    """Each fitted term's own Allan deviation, thin and grey, labelled where it matters most."""
    fine = np.logspace(np.log10(taus[0]), np.log10(taus[-1]), 200)
    terms = _term_avars(fine, noise.fit)
    total = np.sqrt(sum(terms.values()))
    for name, avar in terms.items():
        dev = np.sqrt(avar)
        if not np.any(dev > 0.05 * total):  # a term that never matters is not drawn
            continue
        ax.loglog(fine, dev, color="0.6", lw=0.7, ls="-")
        k = int(np.argmax(dev / total))
        ax.annotate(name, (fine[k], dev[k]), fontsize=7, color="0.4", xytext=(2, 2), textcoords="offset points")


def plot_allan(results: Sequence, path: str | IO[bytes], *, latitude_deg: float | None = None, title: str | None = None) -> None:
    """Write a PNG of the Allan deviations of one or more characterizations.

    Parameters
    ----------
    results : sequence of Characterization
        From :func:`gyrocompass.analysis.allan_analysis.characterize_recording`.
    path : str or binary file object
        Output file (any format matplotlib knows by the extension), or a file object for PNG.
    latitude_deg : float, optional
        Draw the observable Earth rate at this latitude.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    angle = any(k in ANGLE_KINDS for res in results for k in res.kinds)
    fitted = [res for res in results if res.noise is not None and res.noise.fit_residuals]
    fig, axes = plt.subplots(2 if fitted else 1, 2 if angle else 1, figsize=(13 if angle else 8.5, 8.0 if fitted else 6.2),
                             dpi=120, squeeze=False, gridspec_kw={"height_ratios": [3, 1]} if fitted else None)
    ax = axes[0][0]
    ax_angle = axes[0][1] if angle else None
    if fitted and angle:
        axes[1][1].axis("off")
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    styles = ["-", "--", "-.", ":", (0, (5, 1)), (0, (3, 1, 1, 1))]
    tmin, tmax = np.inf, 0.0
    level = None
    k = 0
    for i, res in enumerate(results):
        f = res.recording.to_deg_s
        taus = res.allan.taus_s
        level = res.allan.confidence
        label_base = f"{res.recording.path.split('/')[-1]} [{res.recording.column}]"
        for j, kind in enumerate(res.kinds):
            c = colours[k % len(colours)]  # a colour per curve, a line style per file
            k += 1
            dev = res.allan[kind]
            ok = np.isfinite(dev.value)
            target = ax_angle if (kind in ANGLE_KINDS and ax_angle is not None) else ax
            target.loglog(taus[ok], dev.value[ok] * f, ls=styles[i % len(styles)], color=c, lw=1.6,
                          label=f"{label_base} {kind.upper()}")
            band = ok & np.isfinite(dev.ci_low) & np.isfinite(dev.ci_high)
            target.fill_between(taus[band], dev.ci_low[band] * f, dev.ci_high[band] * f, color=c, alpha=0.18, lw=0)
        if res.noise is not None:
            fine = np.logspace(np.log10(taus[0]), np.log10(taus[-1]), 200)
            terms = {name: v.value for name, v in res.noise.fit.items()}  # the curve drawn is the fit
            gm_text = (f", Gauss-Markov {terms['gm_bias_sd_deg_s']:.3g} deg/s at {terms['gm_bias_tau_s']:.3g} s"
                       if "gm_bias_tau_s" in terms else "")
            ax.loglog(fine, _model_deg_s(fine, res.noise.fit), color="0.25", lw=0.9, ls=(0, (1, 1)),
                      label=textwrap.fill(
                          f"{label_base} fitted {res.noise.model} model: ARW {terms['arw_deg_rth']:.3g} deg/sqrt(h), "
                          f"BI {terms['bias_instability_deg_h']:.3g} deg/h, RRW {terms['rrw_deg_h_rth']:.3g} deg/h/sqrt(h)"
                          f"{gm_text}; within {res.noise.misfit_max:.1f} interval half-widths of the curve", 95))
        tmin, tmax = min(tmin, taus[0]), max(tmax, taus[-1])
    if len(results) == 1 and results[0].noise is not None:
        _draw_terms(ax, results[0].noise, results[0].allan.taus_s)
    if fitted:
        ar = axes[1][0]
        for res in fitted:
            ar.semilogx(res.noise.fit_taus_s, res.noise.fit_residuals, "o-", ms=3, lw=0.8,
                        label=f"{res.recording.path.split('/')[-1]} [{res.recording.column}]")
        ar.axhline(0, color="k", lw=0.8)
        for band in (-1, 1):
            ar.axhline(band, color="0.5", lw=0.6, ls=":")
        ar.set_xlabel("averaging time tau (s)")
        ar.set_ylabel("model - curve\n(interval half-widths)", fontsize=8)
        ar.grid(True, which="both", alpha=0.3)
    if latitude_deg is not None and np.isfinite(tmin):
        a = horizontal_earth_rate_deg_s(latitude_deg)
        ax.axhline(a, color="k", ls="--", lw=1.0, label=f"observable Earth rate at {latitude_deg:g} deg ({a:.3g} deg/s)")
        ax.axhline(a / 10, color="k", ls=":", lw=1.0, label="a tenth of it")
    shade = f"; shaded: {100 * level:.1f} % intervals" if level is not None else ""
    kinds_shown = sorted({kd.upper() for res in results for kd in res.kinds if kd not in ANGLE_KINDS})
    ax.set_xlabel("averaging time tau (s)")
    ax.set_ylabel(f"{', '.join(kinds_shown) or 'deviation'} (deg/s)")
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title(title or f"Allan-family deviations{shade}", fontsize=10)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=1, frameon=False)
    if ax_angle is not None:
        ax_angle.set_xlabel("averaging time tau (s)")
        ax_angle.set_ylabel("TDEV, tau MDEV / sqrt(3) (deg)")
        ax_angle.grid(True, which="both", alpha=0.3)
        ax_angle.set_title(f"time deviation (an angle){shade}", fontsize=10)
        ax_angle.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), frameon=False)
    fig.tight_layout()
    # a path (format from its extension) or a binary file object (PNG)
    if isinstance(path, str):
        fig.savefig(path)
    else:
        fig.savefig(path, format="png")
    plt.close(fig)
