"""figure.png of a run folder, in the two phases of synth.display.RunFigure: what the model, the
time axis and the EMG decide (drawn first), then what the signals decide (drawn on top).

A pipelined run (``threads = 2``) has the figure drawn by a process of its own, the *figure
worker*: the first phase while the synthesis runs, at a lower priority (:data:`NICE`), so that
it takes the second core's spare time beside the kernel, the posture and the signals' writer
without holding the interpreter's lock that they need; when the run is done the worker gets
the signals' envelopes through a pipe, draws the second phase and writes the PNG while the main
process writes audio.wav.  matplotlib is imported there, not in the main process.

The worker is forked once and serves every later run of the process (a fork per run made the
main process copy, page by page, the memory it went on writing, which cost the synthesis more
than the figure saved); ``synth run`` starts it before its imports (:func:`prestart`), while the
process is small and has no thread.  It is forked only from a process without other threads
(:data:`PROCESS`), on Linux; it ends when the main process does (the end of its pipe), and is
killed on any error of a run.  The serial run (``threads = 1``), and a run that cannot fork,
draws the same two phases in turn after the run, in the process itself, from the same data: the
same pixels.

The worker writes only figure.png, into the run's temporary folder; its error (a full disk,
say) comes back through the pipe and is raised by the main process as the serial run raises it.
It ignores Ctrl-C, which stops the main process.
"""

from __future__ import annotations

import errno
import os
import pickle
import signal
import struct
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: times of a scored run's area image (the articulation panels of the run figure)
ART_TIMES = 500

#: the figure worker, for a pipelined run: "auto" (forked where the platform forks, Linux, from a
#: process with no other thread, which could hold a lock the child would need), True (forked
#: wherever the platform forks), False (never: every figure drawn in the process itself)
PROCESS = "auto"

#: niceness of the worker's first phase (meant for the second core's spare time): 10 leaves it a
#: tenth of a core that the run's threads want, and all of an idle one; its second phase, which
#: the run waits for, runs at the process's own priority
NICE = 10


@dataclass(frozen=True)
class RunFigureModel:
    """What the run figure reads of a model (synth.engine.pipeline.Model): small, and sent to
    the figure worker as it is.  ``stops`` (closing_s, release_s) of a scored run's score, None
    unscored; ``art_areas_m2`` (ART_TIMES, sections) its supraglottal areas at ``art_t_s``."""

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


def _phase_one(fm, times, extra):
    from .. import display

    fig = display.RunFigure(fm, display.run_xlim(times), extra)
    fig.draw_static()
    return fig


def _phase_two(fig, tr, path) -> None:
    from .. import display

    display.save(fig.finish(tr), path)


# -- the worker ---------------------------------------------------------------------------------
_WORKER = None  # (pid, to the worker, from the worker) of this process's worker


def forks(threads: int) -> bool:
    """Whether a run on ``threads`` has its figure drawn by the worker (:data:`PROCESS`)."""
    if threads == 1 or not PROCESS or not hasattr(os, "fork") or not sys.platform.startswith("linux"):
        return False
    if _alive():
        return True
    return PROCESS is True or threading.active_count() == 1


def prestart(threads: int | None = None) -> None:
    """Start the worker now if a run on ``threads`` (None: 2 on two cores or more) would use one:
    ``synth run``, before the imports of the run, while the process is small."""
    if threads is None:
        threads = 2 if (os.cpu_count() or 1) >= 2 else 1
    try:
        if forks(threads):
            _worker()
    except OSError:  # (no fork: the run draws its figure itself)
        pass


def stop_worker() -> None:
    """End this process's worker, if any (a later pipelined run forks a new one)."""
    global _WORKER
    if _WORKER is None:
        return
    (pid, to_w, from_w), _WORKER = _WORKER, None
    for fd in (to_w, from_w):
        try:
            os.close(fd)
        except OSError:
            pass
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    try:
        os.waitpid(pid, 0)
    except ChildProcessError:
        pass


def _alive() -> bool:
    global _WORKER
    if _WORKER is None:
        return False
    try:
        pid, _ = os.waitpid(_WORKER[0], os.WNOHANG)
    except ChildProcessError:
        pid = _WORKER[0]
    if pid == 0:
        return True
    for fd in _WORKER[1:]:
        os.close(fd)
    _WORKER = None
    return False


def _worker():
    """This process's worker (forked now if it has none, or if it has ended)."""
    global _WORKER
    if _alive():
        return _WORKER
    down_r, down_w = os.pipe()  # jobs and envelopes, to the worker
    up_r, up_w = os.pipe()  # outcomes, from the worker
    pid = os.fork()
    if pid == 0:  # the worker: never returns
        try:
            # no descriptor of the main process kept open here: a run folder's lock (an flock,
            # held while any copy of its descriptor is open), signals.npz, the pipes of an
            # ended worker
            keep = sorted((down_r, up_w))
            os.closerange(3, keep[0])
            os.closerange(keep[0] + 1, keep[1])
            os.closerange(keep[1] + 1, _max_fd())
            _serve(down_r, up_w)
        finally:
            os._exit(0)
    os.close(down_r)
    os.close(up_w)
    _WORKER = (pid, down_w, up_r)
    return _WORKER


def _max_fd() -> int:
    try:
        import resource

        soft = resource.getrlimit(resource.RLIMIT_NOFILE)[0]
        return soft if 0 < soft < (1 << 20) else (1 << 16)
    except (ImportError, OSError, ValueError):
        return 1 << 16


def _niced(fn, *args):
    """``fn(*args)`` on a thread of its own at niceness NICE (Linux sets it per thread); returns
    its value or raises its error.  The calling thread waits, so nothing else runs Python."""
    box = {}

    def target():
        try:
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), NICE)
        except (OSError, AttributeError):
            pass
        try:
            box["value"] = fn(*args)
        except BaseException as exc:  # noqa: BLE001 -- raised again below
            box["error"] = exc

    th = threading.Thread(target=target, name="synth-figure")
    th.start()
    th.join()
    if "error" in box:
        raise box["error"]
    return box["value"]


def _serve(down: int, up: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C stops the main process, which kills this one
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # (not the main process's handler)
    try:
        _niced(__import__, "synth.display")  # matplotlib, while the main process loads its own
    except BaseException:  # noqa: BLE001 -- the first job reports it
        pass
    while True:
        job = _recv(down)
        if job is None:  # the main process has ended
            return
        fm, times, extra, path = job
        error = fig = None
        try:
            fig = _niced(_phase_one, fm, times, extra)
        except BaseException as exc:  # noqa: BLE001 -- sent back with the envelopes' answer
            error = exc
        tr = _recv(down)
        if tr is None:
            return
        if error is None:
            try:
                _phase_two(fig, tr, path)
            except BaseException as exc:  # noqa: BLE001 -- sent back
                error = exc
        fig = tr = None
        try:
            out = pickle.dumps((error, _private_MB()))
        except Exception:  # noqa: BLE001 -- an error that does not pickle: its type and message
            out = pickle.dumps((RuntimeError(f"{type(error).__name__}: {error}"), _private_MB()))
        _send_bytes(up, out)


def _private_MB() -> float | None:
    """This process's private memory (MB, /proc/self/smaps_rollup), or None."""
    try:
        text = Path("/proc/self/smaps_rollup").read_text()
    except OSError:
        return None
    kB = sum(int(line.split()[1]) for line in text.splitlines() if line.startswith(("Private_Clean", "Private_Dirty")))
    return kB / 1024


def _send(fd: int, obj) -> None:
    _send_bytes(fd, pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL))


def _send_bytes(fd: int, data: bytes) -> None:
    view = memoryview(struct.pack("<Q", len(data)) + data)
    while view:
        n = os.write(fd, view)
        view = view[n:]


def _recv_exact(fd: int, n: int) -> bytes | None:
    parts, got = [], 0
    while got < n:
        b = os.read(fd, min(n - got, 1 << 20))
        if not b:
            return None
        parts.append(b)
        got += len(b)
    return b"".join(parts)


def _recv(fd: int):
    """The next message, or None at the end of the pipe."""
    head = _recv_exact(fd, 8)
    if head is None:
        return None
    data = _recv_exact(fd, struct.unpack("<Q", head)[0])
    return None if data is None else pickle.loads(data)


# -- one run's figure ---------------------------------------------------------------------------
class RunFigureJob:
    """figure.png of one run, at ``path``: started before the run (the worker's first phase, when
    ``fork``: :func:`forks`), :meth:`finish` with the envelopes (DiskSink.envelopes) after it,
    which raises the error that drawing or writing the figure raised; :meth:`abort` after an
    error of the run.  ``times``: the envelopes' times (DiskSink.figure_times, known before the
    run); ``model``: the run's Model."""

    def __init__(self, model, times, extra, path: Path, *, fork: bool = False):
        self.job = (figure_model(model), np.asarray(times), extra, Path(path))
        self.worker = None
        self.private_MB = None
        if fork:
            self.worker = _worker()
            try:
                _send(self.worker[1], self.job)
            except BaseException:
                self.abort()
                raise

    def finish(self, tr) -> None:
        if self.worker is None:
            _phase_two(_phase_one(*self.job[:3]), tr, self.job[3])
            return
        try:
            try:
                _send(self.worker[1], tr)
            except BrokenPipeError:  # the worker has ended: the answer says how
                pass
            outcome = _recv(self.worker[2])
        except BaseException:
            self.abort()
            raise
        self.worker = None
        if outcome is None:  # killed, say: an OSError, which the run reports naming the file
            stop_worker()
            raise OSError(errno.EIO, "the figure worker ended without drawing figure.png")
        error, self.private_MB = outcome
        if error is not None:
            raise error

    def abort(self) -> None:
        """After an error of the run: end the worker while it draws (idempotent)."""
        if self.worker is not None:
            self.worker = None
            stop_worker()
