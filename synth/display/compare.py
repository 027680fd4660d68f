"""compare.png: a simulated run beside a recording (``synth compare``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .common import envelope, figure

#: the colours of the labelled stops on compare.png's recorded side: the release of a found stop,
#: the interval of one without a burst (or without voicing)
STOP_FOUND_COLOUR, STOP_MISSED_COLOUR = "tab:purple", "tab:orange"


def plot_compare(sim, rec, res) -> Figure:
    """Simulated (left) and recorded (right): waveform, spectrogram, F0, intensity, voiced
    intervals shaded (the recording's labelled stops marked: a found stop's release, a stop with
    no burst or no voicing found shaded and named); then F0 and intensity overlaid on the recorded
    time axis after alignment (the lag, or the warping path); under --warp, the path itself
    (simulated against recorded time, with the lag's line for comparison) and its local rate."""
    warp = res.get("alignment") == "dtw" and res.get("dtw_path_s")
    fig = figure(12.0, 12.8 if warp else 10.0, dpi=110)
    gs = fig.add_gridspec(6 if warp else 5, 2, height_ratios=[1, 1.3, 1, 1, 1.2] + ([1.8] if warp else []))
    lag = res["lag_s"]
    stops = res.get("labelled_stops", {}).get("stops", [])
    for col, (side, label) in enumerate(((sim, "simulated"), (rec, "recorded"))):
        t0 = getattr(side, "t0_s", 0.0)
        t = t0 + np.arange(side.x.size) / side.sr_Hz
        ax0 = fig.add_subplot(gs[0, col])
        ax0.plot(*envelope(t, side.x / (np.max(np.abs(side.x)) or 1.0)), "k", lw=0.4)
        span = f" ({t0:g}-{t[-1] + 1 / side.sr_Hz:.3g} s)" if t0 else ""
        shown = side.name if len(side.name) <= 48 else f"...{side.name[-45:]}"
        ax0.set_title(f"{label}: {shown}{span}", fontsize=8)
        ax0.set_ylabel("waveform")
        ax1 = fig.add_subplot(gs[1, col], sharex=ax0)
        nper = int(0.02 * side.sr_Hz)
        ax1.specgram(side.x, NFFT=nper, Fs=side.sr_Hz, noverlap=nper // 2, cmap="Greys", scale="dB", xextent=(t[0], t[-1]))
        ax1.set_ylim(0, min(5000, side.sr_Hz / 2))
        ax1.set_ylabel("Hz")
        ax2 = fig.add_subplot(gs[2, col], sharex=ax0)
        f0 = np.where(side.f0_Hz > 0, side.f0_Hz, np.nan)
        ax2.plot(side.frame_t_s, f0, "b.", ms=1.5)
        ax2.set_ylabel("F0 (Hz)")
        ax3 = fig.add_subplot(gs[3, col], sharex=ax0)
        ax3.plot(side.intensity_t_s, side.intensity_dB, "r", lw=0.8)
        ax3.set_ylabel("intensity (dB)")
        for ax in (ax0, ax1, ax2, ax3):
            for a, b in side.voiced_intervals_s:
                ax.axvspan(a, b, color="tab:green", alpha=0.12, lw=0)
                ax.axvline(a, color="tab:green", lw=0.8)
                ax.axvline(b, color="tab:red", lw=0.8)
        if col == 1 and stops:
            for v in stops:
                a, b = v["interval_s"]
                if v["status"] == "found":
                    for ax in (ax0, ax1):
                        ax.axvline(v["release_s"], color=STOP_FOUND_COLOUR, lw=0.9, ls="--")
                else:
                    for ax in (ax0, ax1):
                        ax.axvspan(a, b, color=STOP_MISSED_COLOUR, alpha=0.35, lw=0)
                    ax0.text(0.5 * (a + b), 0.95, v["status"].replace(" found", ""), transform=ax0.get_xaxis_transform(),
                             ha="center", va="top", fontsize=6, color="k")  # fmt: skip
            st = res["labelled_stops"]
            ax0.set_title(f"{label}: {Path(side.name).name}{span}; labelled stops: {st['found']} of {st['total']} "
                          f"found (releases dashed, misses shaded)", fontsize=8)  # fmt: skip
        ax3.set_xlabel("time (s), own axis")
    path = np.asarray(res["dtw_path_s"]) if warp else None
    if path is not None:
        order = np.argsort(path[:, 0], kind="stable")
        ps, pr = path[order, 0], path[order, 1]

        def to_rec(ts):
            return np.interp(ts, ps, pr, left=np.nan, right=np.nan)
        how = "warped onto the recorded axis by the DTW path"
    else:
        def to_rec(ts):
            return np.asarray(ts) + lag
        how = f"shifted by lag {lag * 1e3:.1f} ms"
    ax = fig.add_subplot(gs[4, :])
    ax.plot(rec.frame_t_s, np.where(rec.f0_Hz > 0, rec.f0_Hz, np.nan), ".", ms=2, color="k", label="recorded F0")
    ax.plot(to_rec(sim.frame_t_s), np.where(sim.f0_Hz > 0, sim.f0_Hz, np.nan), ".", ms=2, color="tab:blue",
            label=f"simulated F0 ({how})")  # fmt: skip
    ax.set_ylabel("F0 (Hz)")
    ax.set_xlabel("time on the recorded axis (s)")
    axb = ax.twinx()
    axb.plot(rec.intensity_t_s, rec.intensity_dB, color="0.5", lw=0.7)
    axb.plot(to_rec(sim.intensity_t_s), sim.intensity_dB, color="tab:cyan", lw=0.7)
    axb.set_ylabel("intensity (dB)")
    ax.legend(fontsize=7, loc="upper left")
    rmse = res["f0_rmse_cents"]
    ax.set_title(
        f"voicing agreement {res['voicing_agreement']:.2f}; F0 RMSE {rmse:.0f} cents; intensity r = "
        f"{res['intensity_correlation']:.2f}; LSD {res['log_spectral_distance_dB']:.1f} dB"
        if rmse is not None else f"voicing agreement {res['voicing_agreement']:.2f}", fontsize=9,
    )  # fmt: skip
    if path is not None:
        d = res["durations_s"]
        axp = fig.add_subplot(gs[5, 0])
        for a, b in rec.voiced_intervals_s:
            axp.axvspan(a, b, color="tab:green", alpha=0.12, lw=0)
        for a, b in sim.voiced_intervals_s:
            axp.axhspan(a, b, color="tab:blue", alpha=0.10, lw=0)
        axp.plot(path[:, 1], path[:, 0], color="k", lw=1.0, label="DTW path")
        r0, r1 = float(np.min(path[:, 1])), float(np.max(path[:, 1]))
        lagged = f"the lag's alignment ({lag * 1e3:.0f} ms)"
        axp.plot([r0, r1], [r0 - lag, r1 - lag], color="tab:red", lw=0.8, ls="--", label=lagged)
        axp.set_xlim(r0, r1)
        axp.set_ylim(float(np.min(path[:, 0])), float(np.max(path[:, 0])))
        axp.set_xlabel("recorded time (s)")
        axp.set_ylabel("simulated time (s)")
        ratio = "n/a" if d["ratio"] is None else f"{d['ratio']:.2f}"
        axp.set_title(f"warping path; speech {d['simulated']:.2f} s simulated, {d['recorded']:.2f} s recorded "
                      f"(ratio {ratio})", fontsize=8, color="tab:red" if res.get("warnings") else "k")  # fmt: skip
        axp.legend(fontsize=7, loc="upper left")
        axr = fig.add_subplot(gs[5, 1])
        grid = np.arange(r0, r1, 0.01)
        if grid.size > 25:
            sim_at = np.interp(grid, path[:, 1], path[:, 0])
            k = 20  # the rate over 200 ms
            rate = (sim_at[k:] - sim_at[:-k]) / (grid[k:] - grid[:-k])
            axr.plot(0.5 * (grid[k:] + grid[:-k]), rate, color="k", lw=0.9)
        axr.axhline(1.0, color="tab:red", lw=0.8, ls="--")
        axr.set_yscale("log")
        axr.set_ylim(0.1, 10)
        axr.set_xlabel("recorded time (s)")
        axr.set_ylabel("simulated s per\nrecorded s (200 ms)")
        axr.set_title("the path's local rate (1: same tempo; above: the simulation is slower)", fontsize=8)
    return fig

