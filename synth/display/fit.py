"""fit.png: a fit's convergence and its best fit against the target (``synth fit``)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from .common import figure


def plot_fit(rec, sim, best_so_far, objectives, result) -> Figure:
    """``synth fit``: the convergence (every evaluation's objective and the best so far), and the
    best fit against the target on the target's time axis (no re-alignment): voicing, F0 and
    intensity."""
    from matplotlib.patches import Rectangle

    fig = figure(10.0, 9.0, dpi=110)
    gs = fig.add_gridspec(4, 1, height_ratios=[1.2, 0.5, 1, 1])
    ax = fig.add_subplot(gs[0])
    k = np.arange(1, len(objectives) + 1)
    ax.semilogy(k, np.maximum(objectives, 1e-6), ".", ms=2.5, color="0.6", label="each evaluation")
    ax.semilogy(k, np.maximum(best_so_far, 1e-6), "k", lw=1.2, label="best so far")
    ax.set_xlabel("evaluation")
    ax.set_ylabel("objective")
    fitted = ", ".join(f"{n} = {p['value']:.4g}" for n, p in list(result["parameters"].items())[:4])
    more = f" (+{len(result['parameters']) - 4} more)" if len(result["parameters"]) > 4 else ""
    ax.set_title(f"{result['n_evaluations']} evaluations, seed {result['seed']}: {fitted}{more}", fontsize=8)
    ax.legend(fontsize=7, loc="upper right")
    axv = fig.add_subplot(gs[1])
    axf = fig.add_subplot(gs[2], sharex=axv)
    axi = fig.add_subplot(gs[3], sharex=axv)
    for row, (side, color, label) in enumerate(((rec, "k", "target"), (sim, "tab:blue", "best fit"))):
        for a, b in side.voiced_intervals_s:
            axv.add_patch(Rectangle((a, 1 - row - 0.4), b - a, 0.8, color=color, alpha=0.6, lw=0))
        axf.plot(side.frame_t_s, np.where(side.f0_Hz > 0, side.f0_Hz, np.nan), ".", ms=2, color=color, label=label)
        axi.plot(side.intensity_t_s, side.intensity_dB, color=color, lw=0.8, label=label)
    axv.set_yticks([1, 0], ["target", "best fit"])
    axv.set_ylim(-0.6, 1.6)
    axv.set_ylabel("voiced")
    axv.set_xlim(0, rec.duration_s)
    m = result["measures"]
    axv.set_title(f"voicing agreement {m['voicing_agreement']:.3f}", fontsize=8)
    axf.set_ylabel("F0 (Hz)")
    rmse = m["f0_rmse_cents"]
    axf.set_title("F0 RMSE " + ("n/a" if rmse is None else f"{rmse:.0f} cents"), fontsize=8)
    axf.legend(fontsize=7, loc="upper right")
    axi.set_ylabel("intensity (dB)")
    axi.set_xlabel("time on the target's axis (s)")
    axi.set_title(f"intensity r = {m['intensity_correlation']:.3f}"
                  + ("" if not result.get("absolute_level") else " (absolute level)"), fontsize=8)  # fmt: skip
    axi.legend(fontsize=7, loc="upper right")
    return fig
