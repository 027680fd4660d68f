"""A resolved run into its folder: the engine into the signals.npz sink with the taps beside it,
then the products (synth.products), then run.json, all in a temporary folder that only becomes
OUT once everything is written."""

from __future__ import annotations

import functools
import importlib

from .. import products
from ..engine.model import build_model, signal_keys
from ..engine.pipeline import Engine, run
from ..exceptions import InputError
from ..results.io import atomic_output_folder, write_json, writing
from ..results.provenance import provenance
from ..results.sink import NpzSink, write_stored
from ..results.taps import ContactOutlineTap, EnvelopeTap, Fanout, PeakTap


def run_threads(threads=None) -> int:
    """The threads a run folder is written with: ``threads`` (1 or 2), or None: 2 on a machine
    with two cores or more, 1 on one core."""
    import os

    if threads is None:
        return 2 if (os.cpu_count() or 1) >= 2 else 1
    if threads not in (1, 2):
        raise InputError(f"threads = {threads!r} is outside the allowed values 1 (serial) and 2 (pipelined)")
    return int(threads)


def write_run(out, cfg: dict, *, force: bool = False, progress: bool | None = None, activation=None,
              source=None, model=None, threads=None, figure: bool = True) -> dict:
    """Run a resolved configuration and write OUT.  ``source`` (a synth.scenario.sources.Resolved,
    or None) gives what the run's source stores beside the signals (the EMG front end's emg.npz)
    and adds to run.json, as values: the source is not called again; ``model`` is the model
    already built from ``cfg`` and ``activation``.  ``threads``
    (:func:`run_threads`): 2 pipelines the run (synth.engine.pipeline.run) and writes the
    products on two threads; the files are the same bytes either way, and an error is the same
    one line.  ``figure = False`` writes no figure.png."""
    threads = run_threads(threads)
    if model is None:
        model = build_model(cfg, activation)
    with atomic_output_folder(out, force) as tmp:
        engine = Engine(model)  # made (its state, noise and kernel) before the sink opens signals.npz
        with writing(out, "signals.npz"):  # a write that fails (a full disk) is one line naming OUT and the file
            sink = NpzSink(tmp / "signals.npz", model.n_samples, signal_keys(model))
            chosen = products.selected(model, figure=figure)
            need = {t for p in chosen for t in p.taps}
            taps = {"peak": PeakTap(), "outline": ContactOutlineTap(sink.keys) if "outline" in need else None,
                    "envelopes": EnvelopeTap(model.n_samples, model.sr_Hz, sink.keys) if "envelopes" in need else None}
            taps = {k: t for k, t in taps.items() if t is not None}
            # the run figure's module (and matplotlib) imported while the kernel runs, off the critical path
            # of a process's first run: it changes nothing but sys.modules
            warm = functools.partial(importlib.import_module, "synth.display.run") if "envelopes" in need else None
            try:
                summary = run(model, Fanout(sink, taps.values()), progress=progress, threads=threads, warm=warm,
                              engine=engine)
                sink.close()
            except BaseException:
                sink.abort()
                raise
        extra_provenance = {}
        if source is not None:
            with writing(out):  # the file named by the error, if it names one
                digests = write_stored(tmp, source.stored, source.texts)
            extra_provenance = {k: dict(v) for k, v in source.provenance.items()}
            for key, name in source.digests.items():  # the SHA-256 of the file as written
                extra_provenance[key]["sha256"] = digests[name]
        done = products.FinishedRun(model, cfg, tmp, {k: t.result() for k, t in taps.items()})
        adds = products.write_all(chosen, done, out, threads)
        prov = provenance(
            cfg,
            seed=model.seed,
            posture_params=model.posture_params,
            extra={
                **adds["audio.wav"],
                "glottis_parameters": model.glottis_params.to_dict(),
                "tract_parameters": model.tract_params.to_dict(),
                "tract_sections": {"supraglottal": int(model.supra.area_m2.size),
                                   "subglottal": int(model.sub.area_m2.size),
                                   "section_length_m": model.supra.section_length_m},
                **adds.get(products.events.EVENTS_FILE, {}),
                **extra_provenance,
            },
        )  # fmt: skip
        with writing(out, "run.json"):
            write_json(tmp / "run.json", prov)
    return {"model": model, "timing": summary["timing"], "full_scale_Pa": adds["audio.wav"]["audio"]["full_scale_Pa"]}
