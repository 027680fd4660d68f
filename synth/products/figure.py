"""figure.png: the run figure (synth.display.run.plot_run), drawn after the run from the signals'
min/max envelopes (the "envelopes" tap) and, for an EMG run, the envelopes stored in emg.npz.
:func:`redraw` draws it again from a run folder alone (``synth figure OUT``): the same bytes."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import png

#: the EMG run's stored inputs (synth.scenario.sources.STORED_RECORDING)
EMG_FILE = "emg.npz"


def extra(config: dict, folder: Path) -> dict | None:
    """The EMG panels of a run folder: its emg.npz's envelopes, titled by the EMG file that
    run.json's config names; None for a run without EMG."""
    emg = config.get("emg")
    if not isinstance(emg, dict) or not (Path(folder) / EMG_FILE).is_file():
        return None
    with np.load(Path(folder) / EMG_FILE) as z:
        t = z["t_s"]
        envelopes = {k[len("envelope_"):]: (t, z[k]) for k in z.files if k.startswith("envelope_")}
    name = emg.get("file", "")
    title = "EMG: " + ("recording in memory" if name == EMG_FILE else Path(name).name)
    if emg.get("bundled_reconstruction"):
        title += " (RECONSTRUCTED from TH2007 Fig. 6, not a recording)"
    return {"envelopes": envelopes, "title": title}


def write(done, path: Path) -> dict:
    """figure.png of a finished run."""
    from ..display.run import plot_run

    png.save(plot_run(done.taps["envelopes"], done.model, extra(done.config, done.folder)), path)
    return {}


def envelopes(signals: Path, model) -> dict:
    """The "envelopes" tap's result, computed again from a finished signals.npz: the same bins of
    the same float32 values."""
    from ..engine.model import signal_keys
    from ..results.npzread import read_chunks
    from ..results.taps import EnvelopeTap

    keys = signal_keys(model)
    tap = EnvelopeTap(model.n_samples, model.sr_Hz, keys)
    i0 = 0
    for rows in zip(*(read_chunks(signals, k) for k in keys[1:])):
        x = np.stack(rows)
        tap.write(i0, rows[0], None, x)
        i0 += x.shape[1]
    return tap.result()


def redraw(folder, model, config: dict) -> Path:
    """Draw ``folder``'s figure.png again from its signals.npz and emg.npz (``model``: the run's
    Model, built from run.json; ``config``: run.json's config), written atomically."""
    from ..display.run import plot_run

    folder = Path(folder)
    tmp = folder / ".figure.png.tmp"
    fig = plot_run(envelopes(folder / "signals.npz", model), model, extra(config, folder))
    try:
        png.save(fig, tmp)
        os.replace(tmp, folder / "figure.png")
    finally:
        tmp.unlink(missing_ok=True)
    return folder / "figure.png"
