"""The outputs of a scored run (a time-varying tract): events.TextGrid, the stops in run.json,
the articulation signals in signals.npz and the tract panels of figure.png; a static run has none
of them."""

from __future__ import annotations

import json

import numpy as np
import pytest
from matplotlib.image import imread

import figures
from corpora.textgrid import IntervalTier, PointTier, read_textgrid
from synth import display
from synth.engine.model import SIGNAL_KEYS, signal_row
from synth.measures import analysis
from synth.products import png
from synth.results.taps import ContactOutlineTap
from synth.scenario import config, writing

CLOSING_S, RELEASE_S = 0.2, 0.3
LARYNX = "[activation]\nCT = 0.1\nTA = 0.25\nLCA = 0.5\nIA = 0.5\nPCA = 0.0\n"
SCORED = (f'duration_s = 0.5\nvowel = "aa"\n{LARYNX}[[constriction]]\nplace = "labial"\n'
          f"closing_s = {CLOSING_S}\nrelease_s = {RELEASE_S}\narea_m2 = 0.0\n")  # fmt: skip
STATIC = f'duration_s = 0.2\nvowel = "aa"\n{LARYNX}'


def _write(tmp, name, text):
    path = tmp / f"{name}.toml"
    path.write_text(text)
    cfg = config.load(path)
    saved = {}
    real = png.save
    with pytest.MonkeyPatch.context() as mp:  # keep the Figure that write_run saves
        mp.setattr(png, "save", lambda fig, p, *a, **k: (saved.setdefault(name, fig), real(fig, p, *a, **k))[1])
        res = writing.write_run(tmp / name, cfg, progress=False)
    return tmp / name, res["model"], saved[name]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("articulation")
    return {"scored": _write(tmp, "scored", SCORED), "static": _write(tmp, "static", STATIC)}


def _labelled(tier):
    return [iv for iv in tier.intervals if iv[2]]


def test_the_score_is_the_runs(runs):
    _, model, _ = runs["scored"]
    assert model.score is not None and model.score.stops() == [(CLOSING_S, RELEASE_S)]
    assert runs["static"][1].score is None


def test_events_textgrid_has_the_four_tiers_at_the_scores_times(runs):
    out, model, _ = runs["scored"]
    tg = read_textgrid(out / "events.TextGrid")
    assert (tg.xmin_s, tg.xmax_s) == (0.0, pytest.approx(0.5))
    assert [t.name for t in tg.tiers] == ["voicing", "closure", "release", "vot"]
    assert [type(t) for t in tg.tiers] == [IntervalTier, IntervalTier, PointTier, IntervalTier]
    assert _labelled(tg.tier("closure")) == [(CLOSING_S, RELEASE_S, "closure")]
    assert tg.tier("release").points == ((RELEASE_S, "release"),)
    stop = json.loads((out / "run.json").read_text())["stops"][0]
    (vot,) = _labelled(tg.tier("vot"))
    assert vot[0] == RELEASE_S and vot[1] == pytest.approx(stop["voicing_onset_s"], abs=1e-12)
    assert vot[2] == f"{stop['vot_s'] * 1e3:.1f}"
    # modal folds and a labial closure: a short-lag stop, voicing resumes within 30 ms
    assert 0.0 < stop["vot_s"] < 0.03 and float(vot[2]) == pytest.approx(stop["vot_s"] * 1e3, abs=0.05)


def test_voicing_tier_is_the_voiced_stretches_of_the_written_contact(runs):
    out, _, _ = runs["scored"]
    d = np.load(out / "signals.npz")
    want = [(s.onset_s, s.offset_s, "V") for s in analysis.voiced_stretches(d["t_s"], d["contact_area_m2"])]
    got = _labelled(read_textgrid(out / "events.TextGrid").tier("voicing"))
    assert got == [(pytest.approx(a, abs=1e-12), pytest.approx(b, abs=1e-12), v) for a, b, v in want]
    # voicing before the closure, stopped by it, and again after the release
    assert len(got) == 2 and got[0][0] < CLOSING_S < got[0][1] < RELEASE_S <= got[1][0]


def test_run_json_has_the_stop_measures(runs):
    out, _, _ = runs["scored"]
    d = np.load(out / "signals.npz")
    stops = json.loads((out / "run.json").read_text())["stops"]
    want = analysis.stop_measures(d["t_s"], d["contact_area_m2"], [(CLOSING_S, RELEASE_S)])
    assert len(stops) == 1
    assert set(stops[0]) == {"closing_s", "release_s", "vot_s", "voicing_onset_s", "closure_voicing_s"}
    assert stops[0] == {k: pytest.approx(v, abs=1e-12) for k, v in want[0].items()}
    assert (stops[0]["closing_s"], stops[0]["release_s"]) == (CLOSING_S, RELEASE_S)
    assert 0.01 < stops[0]["closure_voicing_s"] < RELEASE_S - CLOSING_S  # voicing dies out within the closure


def test_signals_have_the_narrowest_area_and_the_oral_pressure(runs):
    out, model, _ = runs["scored"]
    d = np.load(out / "signals.npz")
    assert tuple(d.files) == SIGNAL_KEYS + ("min_tract_area_m2", "p_oral_Pa")
    t, amin, p_oral = d["t_s"], d["min_tract_area_m2"], d["p_oral_Pa"]
    closed = (t > CLOSING_S + 0.02) & (t < RELEASE_S)
    open_ = (t > 0.05) & (t < CLOSING_S - 0.03)
    np.testing.assert_allclose(amin[closed], model.tract_params.min_area_m2, rtol=1e-6)
    assert amin[open_].min() > 1e-5  # /aa/'s narrowest, 0.15 cm²
    # pressure builds behind the closed lips
    assert p_oral[closed & (t > RELEASE_S - 0.05)].mean() > max(300.0, 2 * p_oral[open_].mean())


def test_contact_outline_gives_the_full_signals_episodes_across_chunks(runs, same_episodes):
    """The contact outline (synth.results.taps.ContactOutlineTap, cut chunk by chunk: chunks far
    shorter than a cycle's runs of samples, so that runs span chunks) has the full signal's contact
    episodes and peaks."""
    out, model, _ = runs["scored"]
    d = np.load(out / "signals.npz")
    t, c = d["t_s"], d["contact_area_m2"]
    keys = ("t_s", "contact_area_m2", "p_out_Pa")
    rows = np.zeros((max(signal_row(k) for k in keys[1:]) + 1, t.size))
    rows[signal_row("contact_area_m2")] = c
    for step in (37, 1000, 1 << 20):
        tap = ContactOutlineTap(keys, chunk=step)
        tap.write(0, t, rows, c[None, :].astype(np.float32))
        to, co = tap.result()
        assert to.size < t.size / 10
        same_episodes(to, co, t, c)


def test_figure_shows_the_tract_over_time(runs):
    out, model, fig = runs["scored"]
    _, _, static = runs["static"]
    assert len(fig.axes) == len(static.axes) + 4  # narrowest area, its place (twin), the image, its colour bar
    assert imread(str(out / "figure.png")).shape[0] > imread(str(runs["static"][0] / "figure.png")).shape[0]
    figures.assert_shows_its_data(out / "figure.png", fig, min_cover=0.8)
    image = fig.axes[2].get_images()[0].get_array()
    n_sec = model.supra.area_m2.size
    assert image.shape == (n_sec, display.ART_TIMES)  # distance from the glottis by time
    t = np.linspace(0.0, 0.5, display.ART_TIMES)
    lips_closed = (t > CLOSING_S + 0.02) & (t < RELEASE_S)
    np.testing.assert_allclose(image[-1, lips_closed], np.log10(model.tract_params.min_area_m2 * 1e4), atol=1e-9)
    # the place of the narrowest section: at the lips during the closure, in the pharynx for /aa/
    place = fig.axes[1].lines[0].get_ydata()
    lips_cm = (n_sec - 0.5) * model.supra.section_length_m * 100
    np.testing.assert_allclose(place[lips_closed], lips_cm)
    assert np.all(place[t < CLOSING_S - 0.03] < 8.0)


def test_narrowest_section_takes_the_one_farthest_from_the_glottis():
    a = np.array([[3.0, 1.0, 2.0, 1.0], [1.0, 2.0, 3.0, 4.0], [5.0, 5.0, 5.0, 5.0]])
    from tract.articulation import narrowest

    assert narrowest(a)[1].tolist() == [3, 0, 3]


def test_a_static_run_writes_no_events(runs):
    out, _, fig = runs["static"]
    assert not (out / "events.TextGrid").exists()
    assert "stops" not in json.loads((out / "run.json").read_text())
    assert tuple(np.load(out / "signals.npz").files) == SIGNAL_KEYS
    assert len(fig.axes) == 10
