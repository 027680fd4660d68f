"""All plotting of the project (the only module that imports matplotlib).

Functions draw into a new figure and save it to a path; they never call ``show()`` and do not
touch pyplot's global state (the Agg canvas is used directly), so they are safe in scripts,
tests and notebooks alike.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

MUSCLE_COLOURS = {"PCA": "tab:red", "CT": "tab:orange", "TA": "tab:blue", "LCA": "tab:green", "IA": "tab:purple"}


def _figure(w: float, h: float) -> Figure:
    fig = Figure(figsize=(w, h), constrained_layout=True)
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, path: str | Path, dpi: int = 120) -> Path:
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    return path


# ----------------------------------------------------------------------------------------------
# posture
# ----------------------------------------------------------------------------------------------
def plot_posture(track, path: str | Path, title: str = "") -> Path:
    """Time courses of a posture run, laid out as TH2007 Fig. 5 (xi02 and psi02) plus strain,
    glottal angle and the activations."""
    t_ms = track.t_s * 1e3
    fig = _figure(7.5, 8.0)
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
    return save(fig, path)


def plot_figure4(cases, params, path: str | Path) -> Path:
    """TH2007 Fig. 4 drawn from the model: a top view for each case.

    ``cases`` is a list of (title, levels dict, state (22,), derived (N_DERIVED,)).
    """
    from posture import geometry

    n = len(cases)
    cols = 4
    rows = int(np.ceil(n / cols))
    fig = _figure(3.0 * cols, 3.3 * rows)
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
                if m == "CT":
                    d = np.array([0.0, -1.0])  # CT pulls the arytenoids backwards (TH2007 Fig. 4)
                else:
                    d = np.array([side * t.alpha, t.beta])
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
    return save(fig, path)


# ----------------------------------------------------------------------------------------------
# synthesis (TH2007 Fig. 7, with the EMG of Fig. 6 above it when there is one)
# ----------------------------------------------------------------------------------------------
def _envelope(t, y, max_points=20000):
    """Min/max decimation so that long signals plot fast and keep their peaks."""
    n = y.shape[0]
    if n <= max_points:
        return np.asarray(t), np.asarray(y)
    k = int(np.ceil(n / (max_points / 2)))
    m = n // k
    yy = np.asarray(y[: m * k]).reshape(m, k)
    tt = np.asarray(t[: m * k]).reshape(m, k)[:, 0]
    lo, hi = yy.min(axis=1), yy.max(axis=1)
    return np.repeat(tt, 2), np.stack([lo, hi], axis=1).ravel()


def plot_run(signals, model, path, extra=None):
    """Laid out as TH2007 Fig. 7: left, the area function, contact area ca, glottal area ga,
    flow ug and its derivative dug; right, Po, Pm, Pe, Pg, Ps.  ``extra`` (EMG front end) adds
    the EMG envelopes and activations above, as Fig. 6."""
    n_extra = 0 if extra is None else 2
    fig = _figure(11.0, 9.0 + 2.6 * n_extra / 2)
    gs = fig.add_gridspec(5 + n_extra, 2)
    t = signals["t_s"]
    if extra is not None:
        ax = fig.add_subplot(gs[0, :])
        for name, (te, env) in extra["envelopes"].items():
            ax.plot(te, env, label=name, color=MUSCLE_COLOURS.get(name, None), lw=0.9)
        ax.set_ylabel("EMG envelope\n(normalised)")
        ax.set_title(extra.get("title", "EMG"), fontsize=9)
        ax.legend(fontsize=7, ncol=6, loc="upper right")
        ax = fig.add_subplot(gs[1, :], sharex=ax)
        for m in ("PCA", "CT", "TA", "LCA", "IA"):
            ax.plot(*_envelope(t, signals[f"activation_{m}"]), label=m, color=MUSCLE_COLOURS[m], lw=0.9)
        ax.set_ylabel("activation")
        ax.set_ylim(-0.05, 1.05)
        ax.legend(fontsize=7, ncol=5, loc="upper right")
    # area function
    ax = fig.add_subplot(gs[n_extra, 0])
    a = model.supra.area_m2 * 1e4
    x = np.arange(a.size + 1) * model.supra.section_length_m * 100
    ax.stairs(a, x, fill=True, color="0.6")
    ax.set_xlabel("distance from glottis (cm)", fontsize=8)
    ax.set_ylabel("area (cm²)")
    ax.set_title(f"vocal tract /{model.config.get('vowel', '')}/", fontsize=9)
    left = [("contact_area_m2", 1e4, "ca (cm²)"), ("glottal_area_m2", 1e4, "ga (cm²)"),
            ("flow_m3_s", 1e3, "ug (L/s)"), ("dflow_m3_s2", 1.0, "dug (m³/s²)")]  # fmt: skip
    right = [("p_out_Pa", 1.0, "Po (Pa)"), ("p_mouth_Pa", 1.0, "Pm (Pa)"), ("p_epi_Pa", 1.0, "Pe (Pa)"),
             ("p_glottis_Pa", 1.0, "Pg (Pa)"), ("p_sub_Pa", 1.0, "Ps (Pa)")]  # fmt: skip
    axes = []
    for i, (key, scale, label) in enumerate(left):
        ax = fig.add_subplot(gs[n_extra + 1 + i, 0], sharex=axes[0] if axes else None)
        ax.plot(*_envelope(t, np.asarray(signals[key]) * scale), "k", lw=0.5)
        ax.set_ylabel(label, fontsize=8)
        axes.append(ax)
    for i, (key, scale, label) in enumerate(right):
        ax = fig.add_subplot(gs[n_extra + i, 1], sharex=axes[0])
        ax.plot(*_envelope(t, np.asarray(signals[key]) * scale), "k", lw=0.5)
        ax.set_ylabel(label, fontsize=8)
        axes.append(ax)
    axes[3].set_xlabel("time (s)")
    axes[-1].set_xlabel("time (s)")
    return save(fig, path, dpi=110)
