"""The run figure's trace rasteriser (synth.display._draw)."""

from __future__ import annotations

import numpy as np
import pytest

from synth import display


def _axes():
    fig = display._figure(4.0, 2.0, constrained=False)
    return fig.add_axes((0.1, 0.1, 0.8, 0.8))


def _lit(ax):
    (raster,) = [a for a in ax.get_children() if isinstance(a, display._Raster)]
    return raster.get_array()[..., 3] > 0  # (rows, columns), row 0 at the top


def test_a_constant_trace_is_one_pixel_row_from_its_first_to_its_last_sample():
    ax = _axes()
    t = np.linspace(0.0, 1.0, 5000)
    display._draw(ax, [(t, np.full_like(t, 0.5), 1.0, "k", 0.5, None)], 100, xlim=(-0.5, 1.5), ylim=(0.0, 1.0))
    lit = _lit(ax)
    H, W = lit.shape
    assert (H, W) == (160, 320)  # the axes' own pixels at 100 dpi
    cols = np.flatnonzero(lit.any(axis=0))
    assert cols[0] == W // 4 and cols[-1] == 3 * W // 4  # t = 0 .. 1 of -0.5 .. 1.5
    assert np.all(lit[:, cols].sum(axis=0) == 1) and np.all(np.flatnonzero(lit.any(axis=1)) == [H // 2])


def test_an_envelope_fills_between_its_minimum_and_maximum_and_joins_its_columns():
    ax = _axes()
    t = np.repeat(np.linspace(0.0, 1.0, 200), 2)
    y = np.tile([-0.5, 0.5], 200)  # a band from -0.5 to 0.5 ...
    y[200:] += 2.0  # ... that jumps up by 2 halfway
    display._draw(ax, [(t, y, 1.0, "k", 0.5, "band")], 100, xlim=(0.0, 1.0), ylim=(-1.0, 3.0))
    lit = _lit(ax)
    H, W = lit.shape
    rows = lambda c: np.flatnonzero(lit[:, c])
    assert rows(W // 4)[0] == 5 * H // 8 and rows(W // 4)[-1] == 7 * H // 8  # y from 0.5 down to -0.5
    jump = [c for c in range(1, W) if rows(c).size and rows(c - 1).size and rows(c)[0] < rows(c - 1)[0] - 5]
    assert len(jump) == 1 and rows(jump[0])[-1] >= rows(jump[0] - 1)[0]  # the jump is drawn, not a gap
    assert [h.get_label() for h in ax.get_legend_handles_labels()[0]] == ["band"]


@pytest.mark.parametrize("case", ["static", "emg", "scored", "no-time-key"])
def test_the_run_figure_drawn_in_two_phases_is_the_one_pass_drawing_pixel_for_pixel(case, tmp_path):
    """RunFigure draws what the model decides first and the signals' part on top; drawn again in
    one pass (matplotlib's own order over the same artists), the canvas is the same, and save()
    writes the canvas as drawn (the PNG that savefig writes of a redrawn figure)."""
    from matplotlib.image import imread

    from synth.engine import pipeline
    from synth.scenario import config

    raw = {"duration_s": 0.2, "activation": {"CT": 0.1, "TA": 0.25, "LCA": 0.5, "IA": 0.5}}
    if case == "scored":
        raw.update(vowel="aa", constriction=[{"place": "labial", "closing_s": 0.05, "release_s": 0.12,
                                              "area_m2": 0.0}])  # fmt: skip
    res = pipeline.synthesize(config.resolve(raw))
    tr = display.traces(res.signals)
    if case == "no-time-key":  # the time axis then comes from the traces themselves
        del tr["t_s"]
    extra = None
    if case == "emg":
        te = np.linspace(0.0, 0.2, 400)
        extra = {"title": "EMG", "envelopes": {m: (te, 0.5 + 0.4 * np.sin(2 * np.pi * (k + 1) * te / 0.2))
                                               for k, m in enumerate(("CT", "TA", "LCA"))}}  # fmt: skip
    fig = display.plot_run(tr, res.model, extra=extra)
    two_phases = np.array(fig.canvas.buffer_rgba())
    assert (two_phases[..., :3] < 128).any()  # something dark drawn
    display.save(fig, tmp_path / "as_drawn.png")  # written from the canvas, not drawn again
    fig.canvas.draw()
    assert np.array_equal(two_phases, np.array(fig.canvas.buffer_rgba()))
    fig.stale = True  # changed: save() draws it again, in one pass
    display.save(fig, tmp_path / "redrawn.png")
    assert np.array_equal(imread(tmp_path / "as_drawn.png"), imread(tmp_path / "redrawn.png"))
    if case == "no-time-key":
        ax = fig.axes[-1]  # Ps: its time axis spans the traces' times
        t = np.asarray(tr["p_sub_Pa"][0])
        assert ax.get_xlim() == display._padded(float(t[0]), float(t[-1]))


def _ink(fig):
    """The canvas's dark pixels: (row0, row1, col0, col1) of them, and the mask."""
    fig.canvas.draw()
    dark = np.asarray(fig.canvas.buffer_rgba())[..., :3].min(axis=2) < 128
    r, c = np.nonzero(dark)
    return (r.min(), r.max(), c.min(), c.max()), dark


def _near(mask):
    """The pixels within one of ``mask``'s (each way)."""
    out = mask.copy()
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            out |= np.roll(np.roll(mask, dr, axis=0), dc, axis=1)
    return out


@pytest.mark.parametrize("text, ha, va, rotation", [
    ("0.25", "right", "center", 0), ("−1200", "right", "center", 0), ("45", "center", "top", 0),
    ("1e-05", "left", "baseline", 0), ("Pg (Pa)", "center", "bottom", 90), ("dug (m³/s²)", "center", "bottom", 90),
    ("ga (cm²)", "left", "top", 90),
])  # fmt: skip
def test_a_stamped_text_is_where_and_as_large_as_matplotlibs_text(text, ha, va, rotation):
    """_Stamps places a text as matplotlib's Text does (the "lp" line box aligned at the anchor,
    turned about it): the same ink within a pixel each way, about as much of it, and the same
    shapes."""
    boxes = []
    for stamped in (False, True):
        fig = display._figure(2.0, 2.0, constrained=False, dpi=110)
        xy = (0.437, 0.512)  # (figure fraction: the anchor off the pixel grid)
        if stamped:
            stamps = display._Stamps()
            stamps.add(fig.transFigure, xy, text, 8, ha=ha, va=va, rotation=rotation)
            stamps.set_figure(fig)
            fig.add_artist(stamps)
        else:
            fig.text(*xy, text, fontsize=8, ha=ha, va=va, rotation=rotation, rotation_mode="anchor")
        boxes.append(_ink(fig))
    (mpl_box, mpl), (ours_box, ours) = boxes
    assert np.abs(np.subtract(mpl_box, ours_box)).max() <= 1, (mpl_box, ours_box)
    assert abs(int(ours.sum()) - int(mpl.sum())) <= 0.15 * mpl.sum()  # as bold
    # the same glyphs the same way round: nearly every dark pixel beside one of the other's
    assert (ours & _near(mpl)).sum() >= 0.9 * ours.sum() and (mpl & _near(ours)).sum() >= 0.9 * mpl.sum()


def test_stamps_refuse_what_they_cannot_lay_out():
    stamps = display._Stamps()
    for text, rotation in (("two\nlines", 0), ("$x^2$", 0), ("x", 45)):
        with pytest.raises(ValueError, match="_Stamps"):
            stamps.add(None, (0, 0), text, 8, rotation=rotation)
