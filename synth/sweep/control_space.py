"""The control space: every corner and edge midpoint of [0, 1]^5 and a seeded random sample.

Users set any activation of the five muscles from 0 to 1 and any lung pressure; a run anywhere in
that space must end with finite signals, or stop with :class:`synth.exceptions.SimulationDiverged`
(the time, the quantity and a hint).  This module builds the runs and runs them, each in a worker
process under a time limit, so that a run that hangs or crashes its process is recorded as such
instead of stopping the map: the points (:func:`space_points`) held at lung pressures, vowels and
folds (:func:`constant_cases`) or stepped between corners (:func:`step_cases`), each run's row
with its status (:func:`run_case`, :func:`run_cases`): "ok", "diverged" (with the time and
quantity), "refused" (a configuration the model refuses), "error" (anything else), "timeout" or
"crashed" (its worker had to be killed, or died).

The fold is the glottis's rest length (``glottis.rest_length_m``: 1.6 cm by default, the
LeTalker male fold; 1.0 cm is Titze & Hunter's (2007) own).  Whether a run phonates is the
voice-control map's rule (:func:`synth.sweep.voicemap.phonates`).  benchmarks/bench_control_space.py
runs the whole space; tests/test_control_space.py a named subset; docs/control_space.md is the map.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass

import numpy as np

#: the five activations, in the order of the issue and of the map's points
ACTIVATIONS = ("PCA", "CT", "TA", "LCA", "IA")
#: lung pressures of the full space (Pa)
PRESSURES_PA = (0.0, 300.0, 1000.0, 2000.0, 3000.0)
VOWELS = ("i", "aa", "u")
#: glottis rest lengths (m): Titze & Hunter's 1.0 cm fold and the default 1.6 cm one
FOLDS_M = (0.010, 0.016)
DEFAULT_FOLD_M = 0.016
#: the seed of the random sample
SEED = 18
#: sample rates of the rate cases (Hz): the allowed range's ends and the common rates between
SAMPLE_RATES_HZ = (8000, 11025, 16000, 22050, 44100, 48000, 96000, 192000)
#: the seconds a run may take in its worker before it is killed and recorded as a timeout
LIMIT_S = 60.0
#: columns of a row, after the case's own
MEASURE_COLUMNS = ("status", "phonated", "n_voiced", "f0_Hz", "spl_dB", "max_abs_p_out_Pa", "max_glottal_area_m2",
                   "max_flow_m3_s", "diverged_t_s", "diverged_quantity", "message", "run_s")  # fmt: skip


@dataclass(frozen=True)
class Case:
    """One run of the map: a point of [0, 1]^5 (ACTIVATIONS order) held or stepped, a lung pressure
    (Pa), a vowel, a fold (glottis rest length, m), the run's length (s) and sample rate (Hz).
    ``step_to``: the point the activations move to from ``step_at_s`` over ``ramp_s`` (None: held);
    ``limit_s``: this run's time limit in :func:`run_cases`, if not the one given there."""

    kind: str
    point: tuple
    pressure_Pa: float
    vowel: str = "i"
    fold_m: float = DEFAULT_FOLD_M
    duration_s: float = 0.2
    sample_rate_Hz: int = 22050
    step_to: tuple | None = None
    step_at_s: float = 0.0
    ramp_s: float = 0.0
    limit_s: float | None = None  # the seconds this run may take (None: run_cases' limit_s)

    def config(self) -> dict:
        """The raw run configuration (synth.scenario.config.resolve's input)."""
        if self.step_to is None:
            act = {m: float(v) for m, v in zip(ACTIVATIONS, self.point)}
        else:
            t0, t1 = self.step_at_s, self.step_at_s + self.ramp_s
            act = {m: [[0.0, float(a)], [t0, float(a)], [t1, float(b)]] if a != b else float(a)
                   for m, a, b in zip(ACTIVATIONS, self.point, self.step_to)}  # fmt: skip
        return {"duration_s": self.duration_s, "sample_rate_Hz": self.sample_rate_Hz, "vowel": self.vowel,
                "lungs": {"pressure_Pa": float(self.pressure_Pa)}, "activation": act,
                "glottis": {"rest_length_m": float(self.fold_m)}}  # fmt: skip

    def columns(self) -> dict:
        """The case's columns of the map's table."""
        row = {"kind": self.kind, **{m: float(v) for m, v in zip(ACTIVATIONS, self.point)},
               "pressure_Pa": float(self.pressure_Pa), "vowel": self.vowel, "fold_m": float(self.fold_m),
               "duration_s": float(self.duration_s), "sample_rate_Hz": int(self.sample_rate_Hz)}  # fmt: skip
        target = self.step_to if self.step_to is not None else self.point
        row.update({f"{m}_to": float(v) for m, v in zip(ACTIVATIONS, target)})
        row["ramp_s"] = float(self.ramp_s)
        return row


def corners() -> list:
    """The 32 corners of [0, 1]^5 (ACTIVATIONS order)."""
    return [tuple(float(v) for v in c) for c in itertools.product((0, 1), repeat=5)]


def edge_midpoints() -> list:
    """The 80 midpoints of the cube's edges: one activation at 0.5, the other four at 0 or 1."""
    return [r[:k] + (0.5,) + r[k:] for k in range(5) for r in itertools.product((0.0, 1.0), repeat=4)]


def random_points(n: int, seed: int = SEED) -> list:
    """``n`` points drawn uniformly from [0, 1]^5 with ``seed`` (numpy's default generator)."""
    rng = np.random.default_rng(seed)
    return [tuple(float(v) for v in row) for row in rng.uniform(0.0, 1.0, size=(n, 5))]


def space_points(n_random: int = 500, seed: int = SEED) -> list:
    """[(label, point)]: the corners, the edge midpoints, then the random sample."""
    return ([("corner", p) for p in corners()] + [("edge", p) for p in edge_midpoints()]
            + [("random", p) for p in random_points(n_random, seed)])  # fmt: skip


def constant_cases(points, pressures_Pa=PRESSURES_PA, vowels=VOWELS, folds_m=FOLDS_M, **run) -> list:
    """Every point held at every pressure, vowel and fold (``run``: duration_s, sample_rate_Hz)."""
    return [Case(label, p, pr, v, f, **run) for (label, p), pr, v, f in
            itertools.product(points, pressures_Pa, vowels, folds_m)]  # fmt: skip


def step_cases(pressure_Pa: float, *, ramp_s: float = 0.01, vowel: str = "i", fold_m: float = DEFAULT_FOLD_M,
               duration_s: float = 0.2, sample_rate_Hz: int = 22050, every_edge: bool = True) -> list:
    """Steps between corners halfway through the run, each over ``ramp_s``: along every edge of
    the cube (one activation jumps 0 -> 1 or 1 -> 0: 160 steps) when ``every_edge``, and from
    every corner to the opposite one (all five jump at once: 32 steps)."""
    at = 0.5 * duration_s
    out = []
    for c in corners():
        edges = [("step", c[:k] + (1.0 - c[k],) + c[k + 1:]) for k in range(5)] if every_edge else []
        for kind, t in edges + [("step_all", tuple(1.0 - v for v in c))]:
            out.append(Case(kind, c, pressure_Pa, vowel, fold_m, duration_s, sample_rate_Hz, step_to=t, step_at_s=at,
                            ramp_s=ramp_s))  # fmt: skip
    return out


def _finite_signals(signals: dict):
    """The first signal (and its first index) that is not finite, or None."""
    for k, x in signals.items():
        ok = np.isfinite(x)
        if not ok.all():
            return k, int(np.argmin(ok))
    return None


def run_case(case: Case) -> dict:
    """One run (in this process): the case's columns and MEASURE_COLUMNS; never raises."""
    from ..engine import pipeline
    from ..exceptions import InputError, SimulationDiverged
    from ..measures import analysis
    from ..scenario import config as cfgmod
    from .voicemap import MAX_STRETCHES, phonates

    row = _row(case)
    t0 = time.perf_counter()
    try:
        res = pipeline.synthesize(cfgmod.resolve(case.config(), origin=f"control-space {case.kind} run"))
        bad = _finite_signals(res.signals)
        if bad is not None:  # the engine's own checks let a non-finite value through: a bug
            key, i = bad
            row.update(status="error", message=f"{key} is not finite at t={res.signals['t_s'][i]:.5f} s")
        else:
            s = res.signals
            m = analysis.run_measures(s, max_syllables=MAX_STRETCHES)
            k = min(m["n_voiced"], MAX_STRETCHES)
            on, off = (m[f"onset_{k}_s"], m[f"offset_{k}_s"]) if k else (math.nan, math.nan)
            phon = phonates(m["n_voiced"], on, off, case.duration_s)
            row.update(status="ok", phonated=phon, n_voiced=m["n_voiced"],
                       f0_Hz=m["f0_pout_Hz"] if phon else math.nan, spl_dB=m["spl_dB"] if phon else math.nan,
                       max_abs_p_out_Pa=float(np.max(np.abs(s["p_out_Pa"]))),
                       max_glottal_area_m2=float(np.max(s["glottal_area_m2"])),
                       max_flow_m3_s=float(np.max(s["flow_m3_s"])))  # fmt: skip
    except SimulationDiverged as exc:
        row.update(status="diverged", diverged_t_s=exc.t_s, diverged_quantity=exc.quantity, message=str(exc))
    except InputError as exc:
        row.update(status="refused", message=str(exc))
    except Exception as exc:  # noqa: BLE001 -- a bug: recorded with its type, never a traceback that stops the map
        row.update(status="error", message=f"{type(exc).__name__}: {exc}")
    row["run_s"] = time.perf_counter() - t0
    return row


def _worker(conn, warm: Case | None) -> None:
    """A worker process: warm up (numba's cached kernels loaded, outside any run's time limit),
    then run the cases it is sent, one at a time, until it is sent None or its parent goes."""
    try:
        if warm is not None:
            run_case(warm)
        conn.send(("ready", None))
        while True:
            msg = conn.recv()
            if msg is None:
                return
            i, case = msg
            conn.send((i, run_case(case)))
    except (EOFError, BrokenPipeError, KeyboardInterrupt):  # the parent has gone (or was interrupted)
        return


def _row(case: Case, status: str = "", message: str = "", run_s="") -> dict:
    """The case's columns and MEASURE_COLUMNS, blank but for those given."""
    return {**case.columns(), **{k: "" for k in MEASURE_COLUMNS}, "status": status, "message": message, "run_s": run_s}


class _Worker:
    """One worker process and its end of the pipe; ``busy``: (case index, start time) or None."""

    def __init__(self, ctx, warm: Case):
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker, args=(child, warm), daemon=True)
        self.proc.start()
        child.close()
        self.started = time.monotonic()
        self.ready = False
        self.busy = None

    def send(self, i: int, case: Case) -> None:
        self.conn.send((i, case))
        self.busy = (i, time.monotonic())

    def stop(self, *, kill: bool) -> None:
        if not kill:
            try:
                self.conn.send(None)
            except OSError:
                kill = True
        if kill:
            self.proc.kill()
        self.proc.join(10)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join()
        self.conn.close()


def run_cases(cases, *, workers: int = 1, limit_s: float = LIMIT_S, start_limit_s: float = 600.0,
              progress=None) -> list:
    """Run ``cases`` in ``workers`` worker processes, each run under ``limit_s`` seconds; the rows in
    the order of ``cases``.  A run past its limit is killed with its worker (status "timeout"); a
    worker that dies gives "crashed"; either way a fresh worker takes the next run.  A worker
    that cannot start (within ``start_limit_s``) is a SynthError.  ``progress``: called with the
    number of rows done after each."""
    import multiprocessing as mp
    from multiprocessing.connection import wait

    from ..exceptions import SynthError

    cases = list(cases)
    ctx = mp.get_context("spawn")  # a clean interpreter: no threads or locks inherited
    warm = Case("warm-up", (0.0, 0.0, 0.0, 0.5, 0.5), 800.0, duration_s=0.01, sample_rate_Hz=8000)
    todo = list(range(len(cases)))[::-1]
    rows = [None] * len(cases)
    pool = []
    n_done = 0

    def finish(i, row):
        nonlocal n_done
        rows[i] = row
        n_done += 1
        if progress is not None:
            progress(n_done)

    def replace(w):  # a fresh worker, if there are runs left to give it
        w.stop(kill=True)
        if todo:
            pool[pool.index(w)] = _Worker(ctx, warm)
        else:
            pool.remove(w)

    try:
        pool.extend(_Worker(ctx, warm) for _ in range(max(1, min(workers, len(cases)))))
        while n_done < len(cases):
            for w in pool:
                if w.ready and w.busy is None and todo:
                    i = todo.pop()
                    w.send(i, cases[i])
            ready = wait([w.conn for w in pool], timeout=0.2)
            now = time.monotonic()
            for w in list(pool):
                if w.conn in ready:
                    try:
                        i, row = w.conn.recv()
                    except (EOFError, OSError):  # the process died
                        if not w.ready:
                            raise SynthError(f"a control-space worker died while starting (exit code "
                                             f"{w.proc.exitcode})") from None  # fmt: skip
                        if w.busy is not None:
                            i, t = w.busy
                            w.proc.join(5)
                            finish(i, _row(cases[i], "crashed", f"the worker process died (exit code "
                                           f"{w.proc.exitcode})", now - t))  # fmt: skip
                        replace(w)
                        continue
                    if i == "ready":
                        w.ready = True
                    else:
                        w.busy = None
                        finish(i, row)
                elif w.busy is not None and now - w.busy[1] > (cases[w.busy[0]].limit_s or limit_s):
                    i, t = w.busy
                    lim = cases[i].limit_s or limit_s
                    finish(i, _row(cases[i], "timeout", f"still running after {lim:g} s; killed", now - t))
                    replace(w)
                elif not w.ready and now - w.started > start_limit_s:
                    raise SynthError(f"a control-space worker did not start within {start_limit_s:g} s")
    finally:
        for w in pool:
            w.stop(kill=not w.ready)
    return rows
