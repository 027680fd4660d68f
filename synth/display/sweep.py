"""measures_vs_factors.png: a sweep's measures against its factors (``synth sweep``)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from .common import figure

SWEEP_MEASURES = (
    ("mean onset from TA/LCA peak (ms)", "onset_{}_from_adductor_peak_s", 1e3),
    ("mean offset from PCA peak (ms)", "offset_{}_from_pca_peak_s", 1e3),
    ("mean devoiced interval (ms)", "devoiced_{}_s", 1e3),
    ("first onset from acoustic onset (ms)", "onset_1_from_acoustic_s", 1e3),
    ("voiced stretches", "n_voiced", 1.0),
    ("F0 (Hz)", "f0_Hz", 1.0),
    ("SPL at the microphone (dB)", "spl_dB", 1.0),
    ("max glottal angle (deg)", "max_glottal_angle_deg", 1.0),
    ("contact quotient (35 %)", "contact_quotient_35pct", 1.0),
    ("peak flow (L/s)", "peak_flow_m3_s", 1e3),
    ("MFDR (L/s^2)", "mfdr_m3_s2", 1e3),
)
#: the rows a sweep of a score with stops adds (results.csv's vot_N_s, closure_voicing_N_s)
STOP_MEASURES = (
    ("mean VOT (ms)", "vot_{}_s", 1e3),
    ("mean closure voicing (ms)", "closure_voicing_{}_s", 1e3),
)
#: the sweep figure's line colours, one per level (or band) of a column's colour factor: tab10
#: without its brown and grey, whose every channel is dark (the frames are black)
SWEEP_LINE_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:pink", "tab:olive",
                      "tab:cyan")  # fmt: skip
#: a factor with more distinct values than this (a random design's {min, max} range) is cut into
#: SWEEP_X_BINS bins of equal counts along x, and into len(SWEEP_LINE_COLOURS) // 3 bands as a colour
SWEEP_MAX_LEVELS = 12
SWEEP_X_BINS = 8
#: the most colours a column's lines take (its colour factor's levels; more are cut into bands)
SWEEP_MAX_COLOURS = 6


def _sweep_groups(v, n_max: int):
    """(group index per run, group labels, group x value or None) of factor values ``v`` (strings
    as results.csv has them): each level its own group (numbers in order, text levels sorted),
    or, with more than ``n_max`` distinct numbers, ``n_max`` bands of equal counts."""
    try:
        num = np.array([float(x) for x in v])
    except ValueError:
        levels = sorted(set(v))
        return np.array([levels.index(x) for x in v]), levels, None
    levels = np.unique(num)
    if levels.size <= n_max:
        return np.searchsorted(levels, num), [f"{x:g}" for x in levels], levels
    edges = np.quantile(num, np.linspace(0, 1, n_max + 1))
    idx = np.clip(np.searchsorted(edges, num, side="right") - 1, 0, n_max - 1)
    used = np.unique(idx)
    idx = np.searchsorted(used, idx)
    labels = [f"{num[idx == k].min():.3g}-{num[idx == k].max():.3g}" for k in range(used.size)]
    return idx, labels, np.array([num[idx == k].mean() for k in range(used.size)])


def _to_box(v, start: float, lo: float, hi: float, size: float):
    """Data ``v`` in [lo, hi] mapped to a panel's box from ``start`` over ``size`` (figure fraction)."""
    return start + (np.asarray(v) - lo) / (hi - lo) * size


def sweep_panels(rows, exp) -> dict:
    """What the sweep figure draws, from results.csv's ok rows: {"factors": the factors that vary,
    "measures": [(label, key, scale, values)] of the measures that have values and are not
    constant, "dropped": [(label, why)]} (shown under the figure's title, never as empty or
    constant panels)."""
    ms = exp["measures"]["max_syllables"]

    def value(r, key, scale):
        if "{}" in key:
            vals = [float(r[key.format(k)]) for k in range(1, max(ms, 64) + 1) if r.get(key.format(k), "") not in ("",)]
            return np.mean(vals) * scale if vals else np.nan
        v = r.get(key, "")
        return float(v) * scale if v not in ("", "true", "false") else (1.0 if v == "true" else np.nan)

    factors = [f for f in sorted(exp["factors"]) if len({r[f"factor:{f}"] for r in rows}) > 1]
    measures, dropped = [], []
    for label, key, scale in SWEEP_MEASURES + (STOP_MEASURES if rows and "vot_1_s" in rows[0] else ()):
        y = np.array([value(r, key, scale) for r in rows], dtype=float)
        fin = y[np.isfinite(y)]
        if fin.size == 0:
            dropped.append((label, "no values"))
        elif np.ptp(fin) <= 1e-9 * max(1.0, float(np.abs(fin).max())):
            dropped.append((label, f"{fin[0]:.4g} in every run"))
        else:
            measures.append((label, key, scale, y))
    return {"factors": factors, "measures": measures, "dropped": dropped}


def plot_sweep(table, exp) -> Figure:
    """Each measure against each factor that varies, from results.csv (one panel per pair, rows
    of measures, columns of factors): in a column, one line per level of another factor (the
    column's colour factor, named above it), each the mean over the runs at that level of both
    (so over the remaining factors), and the runs as grey dots.  Measures without values or
    constant over the runs, and factors with one level, get no panel (they are listed under the
    title); a sweep with no successful run, or nothing that varies, gets a figure that says so."""
    import csv

    from matplotlib.collections import LineCollection
    from matplotlib.colors import to_rgba

    with open(table, newline="", encoding="utf-8") as f:
        rows = [r for r in csv.DictReader(f) if r["status"] == "ok"]
    panels = sweep_panels(rows, exp)
    factors, measures = panels["factors"], panels["measures"]
    n_m, n_f = len(measures), len(factors)
    notes = "; ".join(f"{label}: {why}" for label, why in panels["dropped"])
    if not n_m or not n_f:
        fig = figure(8.0, 3.0, constrained=False, dpi=72)
        why = ("no run succeeded" if not rows else "no factor varies over the successful runs" if not n_f
               else "no measure varies over the runs")  # fmt: skip
        fig.text(0.5, 0.6, f"{len(rows)} successful runs: {why}; nothing to plot", ha="center", va="center")
        if notes:
            fig.text(0.5, 0.35, f"not drawn: {notes}", ha="center", va="center", fontsize=7, wrap=True)
        return fig

    def limits(v):
        v = v[np.isfinite(v)]
        lo, hi = float(v.min()), float(v.max())
        pad = 0.06 * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.05
        return lo - pad, hi + pad

    xs, xlevels = [], []  # per factor: (x of each run, x of each level or band, tick labels or None)
    for fac in factors:
        idx, labels, centres = _sweep_groups([r[f"factor:{fac}"] for r in rows], SWEEP_MAX_LEVELS)
        if centres is None:  # text levels: at 0, 1, 2, ... with their names
            xs.append(idx.astype(float))
            xlevels.append((np.arange(len(labels), dtype=float), idx, labels))
        else:
            raw = np.array([float(r[f"factor:{fac}"]) for r in rows])
            xs.append(raw)
            if len(labels) > SWEEP_MAX_LEVELS or not np.all(np.isin(raw, centres)):  # banded: x at each band's mean
                idx, _, centres = _sweep_groups([r[f"factor:{fac}"] for r in rows], SWEEP_X_BINS)
            xlevels.append((centres, idx, None))
    colour_of = {}  # factor j -> (colour factor, group index per run, labels)
    for j, fac in enumerate(factors):
        others = [k for k in range(n_f) if k != j]
        if others:
            k = max(others, key=lambda k: (min(len(set(xlevels[k][1])), SWEEP_MAX_COLOURS), -k))
            idx, labels, _ = _sweep_groups([r[f"factor:{factors[k]}"] for r in rows], SWEEP_MAX_COLOURS)
            colour_of[j] = (factors[k], idx, labels)
    # All panels are drawn into one full-figure axes in figure-fraction coordinates, each panel's
    # data mapped into its own box: a few collections and tick labels, not n_m x n_f matplotlib axes
    import textwrap

    W = max(3.2 * n_f + 1, 7.0)
    title = (f"{len(rows)} runs: each measure against each factor (lines: the mean at each level of the column's "
             f"factor and of the factor named above it; dots: the runs)" if n_f > 1 else
             f"{len(rows)} runs: each measure against {factors[0]} (the mean at each level; dots: the runs)")  # fmt: skip
    title = textwrap.wrap(title, int(W * 72 / (9 * 0.55)))
    notes = textwrap.wrap(f"not drawn (no panel): {notes}", int(W * 72 / (7 * 0.55))) if notes else []
    head_in = 0.15 + 0.17 * len(title) + 0.14 * len(notes) + 0.3  # the title, the notes, the colour factors
    H = 2.0 * n_m + 0.55 + head_in
    fig = figure(W, H, constrained=False, dpi=72)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0), xlim=(0, 1), ylim=(0, 1))
    ax.set_axis_off()
    left, right, gap = 0.1, 0.98, 0.012
    bottom, top = 0.55 / H, 1.0 - head_in / H  # under: the ticks and the factor names
    pw = (right - left - gap * (n_f - 1)) / n_f
    ph = (top - bottom - gap * (n_m - 1)) / n_m
    xlims = [(-0.5, len(t) - 0.5) if t is not None else limits(x) for x, (_, _, t) in zip(xs, xlevels)]
    ylims = [limits(m[3]) for m in measures]
    frames, dots, segs = [], ([], []), {}
    for i, (label, _, _, y) in enumerate(measures):
        y0 = top - (i + 1) * ph - i * gap
        ya, yb = ylims[i]
        for j in range(n_f):
            x0 = left + j * (pw + gap)
            xa, xb = xlims[j]

            ok = np.isfinite(y) & np.isfinite(xs[j])
            dots[0].append(_to_box(xs[j][ok], x0, xa, xb, pw))
            dots[1].append(_to_box(y[ok], y0, ya, yb, ph))
            frames.append([(x0, y0), (x0 + pw, y0), (x0 + pw, y0 + ph), (x0, y0 + ph), (x0, y0)])
            centres, xidx, _ = xlevels[j]
            gidx, glabels = (colour_of[j][1], colour_of[j][2]) if j in colour_of else (np.zeros(len(rows), int), [""])
            for g in range(len(glabels)):
                at = [(xidx == lv) & (gidx == g) & np.isfinite(y) for lv in range(len(centres))]
                pts = [(centres[lv], float(np.mean(y[m]))) for lv, m in enumerate(at) if np.any(m)]
                colour = SWEEP_LINE_COLOURS[g % len(SWEEP_LINE_COLOURS)]
                if pts:
                    px = _to_box([p[0] for p in pts], x0, xa, xb, pw)
                    py = _to_box([p[1] for p in pts], y0, ya, yb, ph)
                    segs.setdefault(colour, []).append(np.column_stack([px, py]))
        ax.text(0.012, y0 + ph / 2, label, rotation=90, ha="left", va="center", fontsize=7)
        for v in MaxNLocator(3).tick_values(ya, yb):
            if ya <= v <= yb:
                yy = _to_box(v, y0, ya, yb, ph)
                frames.append([(left - 0.004, yy), (left, yy)])
                ax.text(left - 0.006, yy, f"{v:g}", ha="right", va="center", fontsize=7)
    for j, fac in enumerate(factors):
        x0 = left + j * (pw + gap)
        xa, xb = xlims[j]
        centres, _, labels = xlevels[j]
        few = len(centres) <= 6 and len(set(np.round(centres, 12))) == len(centres)
        if labels is not None:  # text levels
            ticks = [(k, str(t)) for k, t in enumerate(labels)]
        elif few and xs[j].size and np.all(np.isin(xs[j], centres)):  # a few numeric levels: ticked at the levels
            ticks = [(v, f"{v:g}") for v in centres]
        else:
            ticks = [(v, f"{v:g}") for v in MaxNLocator(4).tick_values(xa, xb) if xa <= v <= xb]
        for v, text in ticks:
            xx = _to_box(v, x0, xa, xb, pw)
            frames.append([(xx, bottom - 0.003), (xx, bottom)])
            ax.text(xx, bottom - 0.005, text, ha="center", va="top", fontsize=7)
        ax.text(x0 + pw / 2, bottom - 0.25 / H, fac, ha="center", va="top", fontsize=8)
        if j in colour_of:  # the column's colour factor and its levels, in their colours, above the column
            cf, _, glabels = colour_of[j]
            cw = 7 * 0.62 / 72 / W  # the width of a character at 7 points (figure fraction, about)
            xx, yy = x0, top + 0.1 / H
            for g, text in enumerate([f"lines: {cf} ="] + list(glabels)):
                colour = "k" if g == 0 else SWEEP_LINE_COLOURS[(g - 1) % len(SWEEP_LINE_COLOURS)]
                ax.text(xx, yy, text, ha="left", va="bottom", fontsize=7, color=colour,
                        fontweight="normal" if g == 0 else "bold")  # fmt: skip
                xx += (len(text) + 1) * cw
    ax.add_collection(LineCollection(frames, colors="k", linewidths=0.6))
    grey = to_rgba("0.55", 0.45)
    ax.plot(np.concatenate(dots[0]), np.concatenate(dots[1]), "o", ms=2.2, color=grey, mec="none")
    for colour, lines in segs.items():
        ax.add_collection(LineCollection(lines, colors=colour, linewidths=1.3))
        marks = np.concatenate(lines)  # a marker at each level's mean
        ax.plot(marks[:, 0], marks[:, 1], "o", ms=3.2, color=colour, mec="none")
    fig.text(0.5, 1.0 - 0.12 / H, "\n".join(title), ha="center", va="top", fontsize=9)
    if notes:
        fig.text(0.5, 1.0 - (0.15 + 0.17 * len(title)) / H, "\n".join(notes), ha="center", va="top", fontsize=7)
    return fig

