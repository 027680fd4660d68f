"""events.TextGrid: a scored run's events (voicing, closures, releases, VOT) as a Praat TextGrid,
from the contact outline kept during the run (synth.results.taps.ContactOutlineTap)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: a scored run's events file
EVENTS_FILE = "events.TextGrid"


def events_textgrid(model, t_s, contact_m2, stops: list[dict]):
    """The events of a scored run as a corpora.textgrid.TextGrid over [0, duration]:

    * "voicing" (intervals): "V" over each voiced stretch of the contact area
      (analysis.voiced_stretches);
    * "closure" (intervals): "closure" over each full closure of the score, closing_s to
      release_s;
    * "release" (points): "release" at each release_s;
    * "vot" (intervals): per stop, release_s to voicing_onset_s labelled with the VOT in ms
      ("62.3"); for voicing lead (negative VOT) voicing_onset_s to release_s, labelled with the
      negative value; none where the VOT is undefined (no voicing after the release) or where
      it would overlap the previous stop's.

    ``stops`` are analysis.stop_measures of the score's stops."""
    from corpora.textgrid import IntervalTier, PointTier, TextGrid, tiled

    from ..measures import analysis

    dur = model.n_samples / model.sr_Hz
    voiced = [(s.onset_s, s.offset_s, "V") for s in analysis.voiced_stretches(t_s, contact_m2)]
    closures = [(s["closing_s"], s["release_s"], "closure") for s in stops]
    releases = [(s["release_s"], "release") for s in stops if 0.0 <= s["release_s"] <= dur]
    vot, end = [], 0.0
    for s in stops:
        v = s["vot_s"]
        if not np.isfinite(v) or v == 0.0:
            continue
        a, b = sorted((s["release_s"], s["voicing_onset_s"]))
        if a < end:  # overlaps the previous stop's VOT (no voicing between two releases)
            continue
        vot.append((a, b, f"{v * 1e3:.1f}"))
        end = b
    return TextGrid(0.0, dur, (IntervalTier("voicing", tiled(voiced, 0.0, dur)),
                               IntervalTier("closure", tiled(closures, 0.0, dur)),
                               PointTier("release", releases),
                               IntervalTier("vot", tiled(vot, 0.0, dur))))  # fmt: skip


def write(done, path: Path) -> dict:
    """events.TextGrid of a finished scored run (:func:`events_textgrid`) from its contact outline
    (the "outline" tap, taps.ContactOutlineTap); run.json's "stops": the per-stop measures
    (analysis.stop_measures; an undefined value as None)."""
    from corpora.textgrid import write_textgrid

    from ..measures import analysis

    t_s, contact_m2 = done.taps["outline"]
    stops = analysis.stop_measures(t_s, contact_m2, done.model.score.stops())
    write_textgrid(path, events_textgrid(done.model, t_s, contact_m2, stops))
    return {"stops": [{k: float(v) if np.isfinite(v) else None for k, v in s.items()} for s in stops]}
