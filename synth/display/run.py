"""The run figure (figure.png of ``synth run``), laid out as TH2007 Fig. 7, with the EMG of Fig. 6
above it when there is one, drawn in plain matplotlib after the run from the signals' min/max
envelopes (synth.results.taps.EnvelopeTap)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator, NullLocator

from .common import MUSCLE_COLOURS, envelope, figure, padded

#: resolution of the run figure
RUN_DPI = 110
#: the scored run's articulation panels: rows, height of each (inches), times of the area image,
#: right edge (figure fraction; the twin axis and the colour bar sit beyond it), colours
ART_ROWS = 2
ART_ROW_IN = 1.8
ART_TIMES = 500
ART_RIGHT = 0.905
CLOSURE_COLOUR = "0.85"
RELEASE_COLOUR = "tab:red"
PLACE_COLOUR = "tab:blue"
#: bins drawn across a signal panel (about its width in pixels); twice that across the full width
PANEL_COLUMNS = 500
#: the run figure's signal panels: (key, scale, label), left column under the area function, right column
RUN_LEFT = (("contact_area_m2", 1e4, "ca (cm²)"), ("glottal_area_m2", 1e4, "ga (cm²)"),
            ("flow_m3_s", 1e3, "ug (L/s)"), ("dflow_m3_s2", 1.0, "dug (m³/s²)"))  # fmt: skip
RUN_RIGHT = (("p_out_Pa", 1.0, "Po (Pa)"), ("p_mouth_Pa", 1.0, "Pm (Pa)"), ("p_epi_Pa", 1.0, "Pe (Pa)"),
             ("p_glottis_Pa", 1.0, "Pg (Pa)"), ("p_sub_Pa", 1.0, "Ps (Pa)"))  # fmt: skip


def traces(signals) -> dict:
    """{key: (t, y)} min/max-decimated traces of full signals, for :func:`plot_run`."""
    t = np.asarray(signals["t_s"])
    return {k: envelope(t, np.asarray(v)) for k, v in signals.items()}


def run_xlim(t_s) -> tuple | None:
    """The run figure's time axis for traces at times ``t_s`` (matplotlib's 5 % margins)."""
    t_s = np.asarray(t_s)
    return padded(float(t_s[0]), float(t_s[-1])) if t_s.size else None


@dataclass(frozen=True)
class RunFigureModel:
    """What the run figure reads of a model (synth.engine.model.Model).  ``stops``
    (closing_s, release_s) of a scored run's score, None unscored; ``art_areas_m2`` (ART_TIMES,
    sections) its supraglottal areas at ``art_t_s``."""

    n_samples: int
    sr_Hz: float
    vowel: str
    supra_area_m2: np.ndarray
    section_length_m: float
    stops: tuple | None = None
    art_t_s: np.ndarray | None = None
    art_areas_m2: np.ndarray | None = None


def figure_model(model) -> RunFigureModel:
    """The RunFigureModel of a Model (a RunFigureModel as it is)."""
    if isinstance(model, RunFigureModel):
        return model
    stops = t = areas = None
    if getattr(model, "score", None) is not None:
        stops = tuple(tuple(s) for s in model.score.stops())
        t = np.linspace(0.0, model.n_samples / model.sr_Hz, ART_TIMES)
        areas = np.asarray(model.tube_areas(t), dtype=np.float64)
    return RunFigureModel(int(model.n_samples), float(model.sr_Hz), str(model.config.get("vowel", "")),
                          np.asarray(model.supra.area_m2, dtype=np.float64), float(model.supra.section_length_m),
                          stops, t, areas)  # fmt: skip


def _trace(ax, tr, key, scale=1.0, colour="k", lw=0.5, label=None, columns=PANEL_COLUMNS) -> None:
    """One trace of ``tr`` ({key: (t, y)}) as one line: a min/max envelope (each time twice, its
    minimum then its maximum) is first merged to at most ``columns`` bins (about one per pixel
    column of the panel: the same picture, fewer vertices to stroke)."""
    t, y = np.asarray(tr[key][0], dtype=np.float64), np.asarray(tr[key][1], dtype=np.float64) * scale
    if t.size >= 4 and t.size % 2 == 0 and np.array_equal(t[0::2], t[1::2]) and t.size > 2 * columns:
        at = np.arange(0, t.size // 2, int(np.ceil(t.size / 2 / columns)))
        lo, hi = np.minimum.reduceat(y[0::2], at), np.maximum.reduceat(y[1::2], at)
        t, y = np.repeat(t[0::2][at], 2), np.stack([lo, hi], axis=1).ravel()
    ax.plot(t, y, color=colour, lw=lw, label=label)


def plot_run(tr, model, extra=None) -> Figure:
    """Laid out as TH2007 Fig. 7: left, the area function, contact area ca, glottal area ga,
    flow ug and its derivative dug; right, Po, Pm, Pe, Pg, Ps.  ``extra`` adds the EMG
    envelopes (``extra["envelopes"]``: {muscle: (t, envelope)}) and the activations above, as
    Fig. 6, or the activations alone (a fit's laryngeal score); ``extra["title"]`` names them.
    A scored run (``model.score``) adds the tract over time.  ``tr``: {key: (t, y)} traces,
    already decimated (:func:`traces`, or EnvelopeTap.result); ``model``: a Model or a
    RunFigureModel.  Time ticks are labelled under the bottom panel of each column only, value
    axes carry four ticks: the figure draws few texts."""
    model = figure_model(model)
    if "t_s" in tr:
        xlim = run_xlim(tr["t_s"][0])
    else:  # the time axis spans the traces
        spans = [np.asarray(t) for t, _ in tr.values() if np.asarray(t).size]
        xlim = padded(min(float(t[0]) for t in spans), max(float(t[-1]) for t in spans)) if spans else None
    envelopes = extra is not None and "envelopes" in extra
    n_extra = 0 if extra is None else 2 if envelopes else 1
    scored = model.stops is not None
    n_art = ART_ROWS if scored else 0
    h = 9.0 + 2.6 * n_extra / 2 + ART_ROW_IN * n_art
    fig = figure(11.0, h, constrained=False, dpi=RUN_DPI)  # a fixed layout: constrained layout costs a second draw
    gs = fig.add_gridspec(5 + n_extra + n_art, 2, left=0.085, right=0.985, top=1 - 0.35 / h, bottom=0.5 / h,
                          hspace=0.45, wspace=0.22)  # fmt: skip
    if envelopes:
        ax = fig.add_subplot(gs[0, :])
        if xlim is not None:
            ax.set_xlim(*xlim)
        for name, (te, env) in extra["envelopes"].items():
            ax.plot(*envelope(te, env, 4 * PANEL_COLUMNS), color=MUSCLE_COLOURS.get(name, "k"), lw=0.9, label=name)
        ax.set_ylabel("EMG envelope\n(normalised)")
        ax.set_title(extra.get("title", "EMG"), fontsize=9)
        ax.legend(fontsize=7, ncol=6, loc="upper right")
        ax.xaxis.set_major_locator(NullLocator())
    if extra is not None:
        ax = fig.add_subplot(gs[n_extra - 1, :])
        if xlim is not None:
            ax.set_xlim(*xlim)
        if not envelopes:
            ax.set_title(extra.get("title", "activations"), fontsize=9)
        for m, colour in MUSCLE_COLOURS.items():
            _trace(ax, tr, f"activation_{m}", colour=colour, lw=0.9, label=m, columns=2 * PANEL_COLUMNS)
        ax.set_ylim(-0.05, 1.05)
        ax.set_ylabel("activation")
        ax.legend(fontsize=7, ncol=5, loc="upper right")
    if scored:
        _articulation_panels(fig, gs, n_extra, model, xlim, tr)
    n_extra += n_art  # the panels below move down by the articulation's rows
    ax = fig.add_subplot(gs[n_extra, 0])  # the area function
    a = model.supra_area_m2 * 1e4
    ax.stairs(a, np.arange(a.size + 1) * model.section_length_m * 100, fill=True, color="0.6")
    ax.set_xlabel("distance from glottis (cm)", fontsize=8)
    ax.set_ylabel("area (cm²)")
    ax.set_title("vocal tract at 0 s (scored)" if scored else f"vocal tract /{model.vowel}/", fontsize=9)
    ax.yaxis.set_major_locator(MaxNLocator(4))
    ax.tick_params(labelsize=7)
    for col, panels in ((0, RUN_LEFT), (1, RUN_RIGHT)):
        first = n_extra + 1 if col == 0 else n_extra
        for i, (key, scale, label) in enumerate(panels):
            ax = fig.add_subplot(gs[first + i, col])
            if xlim is not None:
                ax.set_xlim(*xlim)
            _trace(ax, tr, key, scale)
            ax.set_ylabel(label, fontsize=8)
            ax.yaxis.set_label_coords(-0.115, 0.5)  # beside the widest tick label, without measuring them
            ax.yaxis.set_major_locator(MaxNLocator(4))
            ax.tick_params(labelsize=7)
            if i < len(panels) - 1:  # time ticks under the bottom panel of each column only: few Tick objects
                ax.xaxis.set_major_locator(NullLocator())
        ax.set_xlabel("time (s)")
    return fig


def _articulation_panels(fig, gs, row, model, xlim, tr) -> None:
    """A scored run's tract over time, in two full-width rows from gridspec row ``row``: the
    narrowest supraglottal area (log cm²: the traces' ``min_tract_area_m2`` where ``tr`` has it,
    else from ``model.art_areas_m2``) with the place of the narrowest section (distance from the
    glottis, twin axis), and the area function as an image (time by distance from the glottis,
    colour log10 cm²), from ``model.art_areas_m2`` (ART_TIMES times).  Closures
    (closing_s..release_s of ``model.stops``) are shaded, releases drawn as vertical lines.
    ``model``: a RunFigureModel."""
    from matplotlib.colors import Normalize

    dur = model.n_samples / model.sr_Hz
    t = model.art_t_s
    areas = model.art_areas_m2 * 1e4  # cm²
    dz_cm = model.section_length_m * 100
    n_sec = areas.shape[1]
    from tract.articulation import narrowest

    place_cm = (narrowest(areas)[1] + 0.5) * dz_cm
    stops = list(model.stops)
    xlim = xlim or padded(0.0, dur)

    def box(r):  # the row's box, narrowed on the right for the twin axis and the colour bar
        b = gs[r, :].get_position(fig)
        return [b.x0, b.y0, ART_RIGHT - b.x0, b.height]

    ax = fig.add_axes(box(row))
    for a, b in stops:
        ax.axvspan(a, b, color=CLOSURE_COLOUR, lw=0, zorder=0)
        ax.axvline(b, color=RELEASE_COLOUR, lw=1.0, zorder=1)
    ax.set_yscale("log")
    ax.yaxis.set_minor_locator(NullLocator())  # minor ticks: a third of this panel's drawing time
    ax.set_xlim(*xlim)
    ax.set_ylabel("narrowest\narea (cm²)", fontsize=8)
    ax.tick_params(labelsize=7, labelbottom=False)
    title = "tract over time: narrowest area (black), its place (blue)"
    title += "; closures shaded, releases red" if stops else ""
    # a text, not set_title: a title is placed by the twin's tight bounding box (half a second)
    ax.text(0.5, 1.0 + 5.0 / (72.0 * fig.get_figheight() * ax.get_position().height), title, transform=ax.transAxes,
            ha="center", va="bottom", fontsize=9)  # fmt: skip
    twin = ax.twinx()
    twin.plot(t, place_cm, ".", color=PLACE_COLOUR, ms=1.6, label="place of the narrowest section")
    twin.set_ylim(-0.04 * n_sec * dz_cm, 1.04 * n_sec * dz_cm)  # the lips' section clear of the frame
    twin.set_ylabel("its place (cm\nfrom glottis)", fontsize=8, color=PLACE_COLOUR)
    twin.tick_params(labelsize=7, colors=PLACE_COLOUR)
    twin.yaxis.set_major_locator(MaxNLocator(4))
    twin.set_xlim(*xlim)
    ax2 = fig.add_axes(box(row + 1), sharex=ax)
    logs = np.log10(areas)
    lo, hi = float(np.floor(logs.min())), float(np.ceil(logs.max()))
    im = ax2.imshow(logs.T, origin="lower", aspect="auto", interpolation="nearest", cmap="viridis",
                    norm=Normalize(lo, hi if hi > lo else lo + 1.0),
                    extent=(0.0, dur, 0.0, n_sec * dz_cm))  # fmt: skip
    for a, b in stops:
        ax2.axvline(a, color="w", lw=0.9, ls="--")
        ax2.axvline(b, color=RELEASE_COLOUR, lw=1.2)
    ax2.set_xlim(*xlim)
    ax2.set_ylabel("distance from\nglottis (cm)", fontsize=8)
    ax2.set_xlabel("time (s)", fontsize=8, labelpad=1)
    ax2.tick_params(labelsize=7)
    b = ax2.get_position()
    cax = fig.add_axes([ART_RIGHT + 0.012, b.y0, 0.008, b.height])
    fig.colorbar(im, cax=cax)
    cax.tick_params(labelsize=7)
    cax.set_ylabel("log10 area (cm²)", fontsize=7)
    # the narrowest area's line in the first panel, drawn last
    if "min_tract_area_m2" in tr:
        tm, am = tr["min_tract_area_m2"]
        tm, am = np.asarray(tm, dtype=np.float64), np.asarray(am, dtype=np.float64) * 1e4
    else:
        tm, am = model.art_t_s, model.art_areas_m2.min(axis=1) * 1e4
    am = np.where(am > 0, am, np.nan)
    ax.plot(tm, am, color="k", lw=0.9, label="narrowest area", zorder=3)

