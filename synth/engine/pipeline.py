"""The synthesis pipeline: posture (control rate) -> audio-rate glottis and tract -> signals.

The run is processed in blocks of about a second by an :class:`~synth.engine.engine.Engine`:
the posture model is integrated over the block (from the state the last block ended in), its
track becomes the control-rate drive of the coupled numba kernel (:mod:`synth.engine.kernels`),
and the block's signals go to a *sink* (memory for the Python API, signals.npz for ``synth
run``), so memory stays bounded however long the run.  ``run(..., threads=2)`` (``synth run``'s
default on two cores) pipelines the loop, to the same bytes (:func:`run`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

import posture

from . import kernels as SK
from ..exceptions import InputError, translating
from .engine import BLOCK_S, Engine
from .model import Model, build_model, signal_keys
from .progress import Progress
from .sinks import BlockTimes, MemorySink, Sink


class RunCancelled(Exception):
    """A run stopped by its cancel flag (the cancel argument of :func:`run`): nobody wants its result any more."""


def _check_cancel(cancel) -> None:
    if cancel is not None and cancel.is_set():
        raise RunCancelled("the run was cancelled")


@translating
def run(model: Model, sink, *, progress: bool | None = None, block_s: float = BLOCK_S,
        keep_posture: bool = False, threads: int = 1, cancel=None, warm=None, engine=None) -> dict:
    """Synthesize the whole run into ``sink`` (an :class:`Engine` stepped to the end); returns
    :meth:`Engine.summary`.  Memory stays bounded: only a few blocks are held at a time.

    ``threads = 1`` (the default: the Python API, a sweep's workers) writes each block between
    two blocks; ``threads = 2`` pipelines the run on an executor of two threads, made here and
    joined before this returns or raises: the next block is prepared (:meth:`Engine.prepare`) and
    the last one emitted (:meth:`Engine.emit`, one at a time, from one of two output buffers)
    while the kernel computes this one on the calling thread, each call in the serial loop's
    order, hence the same outputs; an error of either task is raised here, the same exception
    object.  The summary's timing (s) then has ``posture_s`` on the executor, and adds
    ``write_s`` (the emits), ``wait_prepare_s`` (the kernel waiting for a prepared block) and
    ``run_s`` (the loop's wall time); ``io_s`` is the kernel's wait for an emit.

    ``cancel`` (a threading.Event, or anything with ``is_set()``): looked at before each block;
    once set, the run stops there with :class:`RunCancelled` (synth studio: a request whose client
    has gone).  ``warm``: a callable run once on the executor while the kernel runs (threads = 2;
    synth.scenario.writing imports the figure's module with it); its error is left to whoever
    needs what it prepared.  ``engine``: an :class:`Engine` of ``model`` made already, with its
    own block size and posture keeping (``block_s`` and ``keep_posture`` are then not used;
    synth.scenario.writing makes it before the sink opens signals.npz)."""
    if threads not in (1, 2):
        raise InputError(f"threads = {threads!r} is outside the allowed values 1 (serial) and 2 (pipelined)")
    if engine is None:
        engine = Engine(model, block_s=block_s, keep_posture=keep_posture)
    if threads == 1:
        with Progress(model.duration_s, "synthesis", enabled=progress) as bar:
            while not engine.done:
                _check_cancel(cancel)
                bar.update(engine.step(sink) / model.sr_Hz)
        return engine.summary()
    if not isinstance(sink, Sink):
        raise InputError(f"Engine.step: the sink ({type(sink).__name__}) has no write(i0, t_s, out) method")
    from concurrent.futures import ThreadPoolExecutor

    c0 = time.perf_counter()
    wait = {"prepare": 0.0, "emit": 0.0}
    write_s, times = [], BlockTimes()
    ex = ThreadPoolExecutor(max_workers=2, thread_name_prefix="synth-run")
    ahead = writing = None
    try:
        ahead = ex.submit(engine.prepare, 0, 0)
        if warm is not None:
            ex.submit(warm)
        bufs, k = [None, None], 0
        with Progress(model.duration_s, "synthesis", enabled=progress) as bar:
            while not engine.done:
                _check_cancel(cancel)
                c = time.perf_counter()
                block = ahead.result()
                wait["prepare"] += time.perf_counter() - c
                ahead = ex.submit(engine.prepare, k + 1, block[2]) if block[2] < engine.n_total else None
                n = block[2] - block[1]
                if bufs[k % 2] is None or bufs[k % 2].shape[1] < n:  # (the emit of block k - 2 is done)
                    bufs[k % 2] = np.empty((SK.N_OUT, n))
                buf = bufs[k % 2]
                engine.compute(block, buf)
                c = time.perf_counter()
                if writing is not None:
                    write_s.append(writing.result())
                wait["emit"] += time.perf_counter() - c
                writing = ex.submit(engine.emit, block, buf, sink, times)
                bar.update(n / model.sr_Hz)
                k += 1
            write_s.append(writing.result())
            writing = None
    except BaseException:
        engine.failed, engine.failed_at_s = "the run stopped", engine.t_s
        for f in (ahead, writing):
            if f is not None:
                f.cancel()
        raise
    finally:
        _shutdown(ex)
    summary = engine.summary()
    summary["timing"]["io_s"] += wait["emit"]
    summary["timing"].update(write_s=sum(write_s), wait_prepare_s=wait["prepare"], run_s=time.perf_counter() - c0)
    return summary


def _shutdown(ex) -> None:
    """Join the executor's threads, however often a Ctrl-C interrupts (the task still running is
    a block's: it finishes, then the Ctrl-C is raised), so that no thread outlives the run."""
    pending = None
    while True:
        try:
            ex.shutdown(wait=True, cancel_futures=True)
            break
        except BaseException as exc:  # noqa: BLE001 -- raised once the threads have ended
            pending = pending or exc
    if pending is not None:
        raise pending


@dataclass
class SynthesisResult:
    """Signals at the audio rate (``signals`` keyed as signals.npz) and the model that made them."""

    sr_Hz: int
    signals: dict
    model: Model
    posture_t_s: np.ndarray
    posture_state: np.ndarray
    timing: dict

    def __getitem__(self, key):
        return self.signals[key]


def synthesize(cfg: dict, *, activation: posture.Activation | None = None, progress: bool | None = False,
               signals=None) -> SynthesisResult:
    """Run a (resolved) configuration in memory.  See :func:`synth.scenario.config.resolve`.
    ``signals``: the keys to keep (default: all of SIGNAL_KEYS)."""
    return synthesize_model(build_model(cfg, activation), progress=progress, signals=signals)


def synthesize_model(model: Model, *, progress: bool | None = False, signals=None) -> SynthesisResult:
    """Run a built Model in memory (see :func:`synthesize`)."""
    sink = MemorySink(model.n_samples, signals, available=signal_keys(model))
    summary = run(model, sink, progress=progress, keep_posture=True)
    return SynthesisResult(model.sr_Hz, sink.arrays, model, summary["posture_t_s"], summary["posture_state"],
                           summary["timing"])  # fmt: skip
