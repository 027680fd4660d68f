"""The posture model's figures: step responses (TH2007 Fig. 5), the Fig. 4 gallery and the
phonation-threshold curve."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from .common import MUSCLE_COLOURS, figure


def plot_posture(track, title: str = "") -> Figure:
    """Time courses of a posture run, laid out as TH2007 Fig. 5 (xi02 and psi02) plus strain,
    glottal angle and the activations."""
    t_ms = track.t_s * 1e3
    fig = figure(7.5, 8.0)
    axs = fig.subplots(5, 1, sharex=True)
    axs[0].plot(t_ms, track.xi02_m * 1e3, "k")
    axs[0].axhline(0.0, color="0.7", lw=0.8)
    axs[0].set_ylabel("ξ02 (mm)\nx of vocal process")
    axs[1].plot(t_ms, track.psi02_m * 1e3, "k")
    axs[1].set_ylabel("ψ02 (mm)\ny of vocal process")
    axs[2].plot(t_ms, track.strain, "k", label="total")
    axs[2].plot(t_ms, track.strain_adductory, "--", label="adductory εa")
    axs[2].plot(t_ms, track.strain_rotational, ":", label="rotational εr")
    axs[2].plot(t_ms, track.strain_translational, "-.", label="translational εt")
    axs[2].set_ylabel("strain")
    axs[2].legend(fontsize=7, ncol=4, loc="best")
    axs[3].plot(t_ms, track.glottal_angle_deg, "k", label="glottal angle")
    ax3b = axs[3].twinx()
    ax3b.plot(t_ms, track.posterior_gap_m * 1e3, color="tab:gray", ls="--")
    ax3b.set_ylabel("posterior gap (mm)", color="tab:gray")
    axs[3].set_ylabel("angle (°)")
    from posture import MUSCLES

    for j, m in enumerate(MUSCLES):
        axs[4].plot(t_ms, track.activation[:, j], color=MUSCLE_COLOURS[m], label=m)
    axs[4].set_ylim(-0.05, 1.05)
    axs[4].set_ylabel("activation")
    axs[4].legend(fontsize=7, ncol=5)
    axs[4].set_xlabel("time (ms)")
    if title:
        fig.suptitle(title)
    return fig


def plot_threshold_curve(curve: dict, title: str = "") -> Figure:
    """Onset and offset phonation thresholds against the held vocal-process half-gap
    (synth.sweep.thresholds.threshold_curve), with the human range of Titze (1992) shaded."""
    fig = figure(5.5, 3.6)
    ax = fig.subplots()
    gap_mm = np.asarray(curve["xi02_m"]) * 1e3
    ax.axhspan(0.2, 0.5, color="0.9", lw=0, label="human threshold, 0.2-0.5 kPa (Titze 1992)")
    ax.plot(gap_mm, np.asarray(curve["onset_Pa"]) / 1e3, "o-", color="k", label="onset (pressure rising)")
    ax.plot(gap_mm, np.asarray(curve["offset_Pa"]) / 1e3, "s--", color="tab:gray", label="offset (pressure falling)")
    ax.set_xlabel("vocal-process half-gap ξ02 (mm)")
    ax.set_ylabel("lung pressure (kPa)")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=7, loc="upper left")
    if title:
        ax.set_title(title, fontsize=9)
    return fig


def plot_figure4(cases, params) -> Figure:
    """TH2007 Fig. 4 drawn from the model: a top view for each case.

    ``cases`` is a list of (title, levels dict, state (22,), derived (N_DERIVED,)).
    """
    from posture import geometry

    n = len(cases)
    cols = 4
    rows = int(np.ceil(n / cols))
    fig = figure(3.0 * cols, 3.3 * rows)
    axs = np.atleast_1d(fig.subplots(rows, cols)).ravel()
    thy = geometry.thyroid_outline(params) * 1e3
    for ax, (title, levels, state, derived) in zip(axs, cases):
        ax.plot(thy[:, 0], thy[:, 1], color="0.35", lw=2.0)
        for side in (+1, -1):
            ar = geometry.arytenoid_outline(params, state, side) * 1e3
            ax.fill(ar[:, 0], ar[:, 1], facecolor="0.85", edgecolor="0.3", lw=1.0)
        gl = geometry.glottis_outline(params, state, derived) * 1e3
        ax.fill(gl[:, 0], gl[:, 1], color="black")
        for m, a in levels.items():
            if a <= 0:
                continue
            t = params.tissue(m)
            for side in (+1, -1):
                p0 = geometry.attachment(params, state, m, side) * 1e3
                # CT pulls the arytenoids backwards (TH2007 Fig. 4); the others along their line
                d = np.array([0.0, -1.0] if m == "CT" else [side * t.alpha, t.beta])
                d = d / (np.hypot(*d) or 1.0) * 5.0 * a
                ax.annotate(
                    "", xy=p0 + d, xytext=p0,
                    arrowprops=dict(arrowstyle="-|>", color=MUSCLE_COLOURS[m], lw=1.6),
                )  # fmt: skip
        ax.set_title(title, fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlim(-20, 20)
        ax.set_ylim(-20, 26)
        ax.text(
            0.02, 0.02,
            f"ξ02 {derived[0] * 1e3:.1f} mm\nε {derived[2]:+.2f}\ngap {derived[7] * 1e3:.1f} mm",
            transform=ax.transAxes, fontsize=7, va="bottom",
        )  # fmt: skip
        ax.set_xticks([])
        ax.set_yticks([])
    for ax in axs[n:]:
        ax.set_axis_off()
    fig.suptitle("Top view: thyroid (outline), arytenoids (grey), glottis (black); anterior up")
    return fig

