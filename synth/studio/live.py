"""The incremental synthesizer behind ``synth studio``: one live larynx per client.

A :class:`LiveSynth` is a :class:`synth.engine.pipeline.Engine` stepped in short blocks (BLOCK_S,
20 ms) whose inputs are the page's sliders: held activations (CT, TA, LCA, PCA, IA, 0..1), a
held lung pressure (Pa) and a vowel.  A change takes effect at the next block boundary; the
posture state (Titze & Hunter 2007, integrated at the run's 4 kHz) and the kernel's state (masses,
tube waves, noise streams) carry over, exactly as in an offline run, which is the same Engine
stepped in 1-s blocks.  A vowel change re-prepares the tube: a new Engine for the new vowel starts
from the posture state the old one ended in (the tube's waves start at rest, a click at most).

Each block gives the page its audio (the radiated pressure at a fixed scale), the last block of
glottal area, flow and contact, the top view of the folds from the posture state (the geometry of
TH2007 Fig. 4, :mod:`posture.geometry`), the running F0 (autocorrelation of the glottal area over
the last 60 ms) and SPL (RMS of the radiated pressure over the last 100 ms, re 20 uPa, at the
model's microphone distance).

:class:`Recorder` turns the inputs block by block into ``[activation]`` and ``[lungs]``
breakpoints that ``synth run`` replays; :func:`settings_toml` writes the held inputs as a run
configuration (Save).  :func:`start_settings` is where every client's larynx starts (a modal voice
on /i/, the settings of examples/modal_i.toml), which the page shows before it connects, with
:func:`vowels` and the figure's :func:`muscle_colours`.
"""

from __future__ import annotations

import copy
import functools
import math
import tomllib

import numpy as np

import posture
from posture import geometry
from posture import kernels as PK
from posture.model import derived_from_states

from ..engine import kernels as SK
from ..engine import pipeline
from ..exceptions import InputError
from ..scenario import config as cfgmod

#: block length of the live engine (s): 80 posture steps of 0.25 ms, 882 samples at 44.1 kHz (each
#: block has a fixed cost of some 2 ms on top of its samples, mostly the calls into numba)
BLOCK_S = 0.02
#: the radiated pressure (Pa) that is full scale on the page (louder is limited there, and the
#: page says so): a loud modal voice at 30 cm peaks near 1 Pa
FULL_SCALE_PA = 2.0
#: the live engine's clock runs for this long before the engine is renewed (from its posture state)
SESSION_S = cfgmod.MAX_DURATION_S
MODAL = dict(cfgmod.MODAL_ACTIVATION)
DEFAULT_P_LUNG_PA = 800.0
#: the vowel every client starts on: with MODAL and DEFAULT_P_LUNG_PA, the settings of
#: examples/modal_i.toml, a modal voice (F0 near 200 Hz once the posture has settled, 0.3 s)
START_VOWEL = "i"
MAX_P_LUNG_PA = 2500.0  # the page's slider: 0..2.5 kPa
F0_WINDOW_S = 0.06
SPL_WINDOW_S = 0.1
TRACE_S = 0.05
TRACE_DECIMATE = 4  # traces at sr / 4 (11 kHz at 44.1 kHz)
_P_REF_PA = 20e-6


def check_inputs(levels: dict | None = None, p_lung_Pa=None, vowel=None) -> None:
    """The page's inputs, validated by the configuration's own rules (synth.scenario.config), so a
    bad one gets the message ``synth run`` gives for the same key in a TOML file."""
    raw = {}
    if levels is not None:
        if not isinstance(levels, dict):
            raise InputError("activation: expected a table of muscles")
        for k, v in levels.items():  # held levels: a number each (the configuration's breakpoints are for synth run)
            if str(k).upper() in posture.MUSCLES and not _is_number(v):
                raise InputError(f"activation.{str(k).upper()} = {_short(v)}: expected a level, a number 0..1")
        raw["activation"] = levels
    if p_lung_Pa is not None:
        if not _is_number(p_lung_Pa):
            raise InputError(f"lungs.pressure_Pa = {_short(p_lung_Pa)}: expected a pressure, a number (Pa)")
        raw["lungs"] = {"pressure_Pa": p_lung_Pa}
    if vowel is not None:
        if not isinstance(vowel, str):
            raise InputError(f"vowel = {vowel!r}: expected a preset name")
        raw["vowel"] = vowel
    cfgmod.resolve(raw)
    if p_lung_Pa is not None and p_lung_Pa > MAX_P_LUNG_PA:
        raise InputError(
            f"lungs.pressure_Pa = {p_lung_Pa!r} Pa is outside the studio's range [0, {MAX_P_LUNG_PA:g}] Pa"
        )


def start_settings() -> dict:
    """The held inputs every client's larynx starts with (:meth:`LiveSynth.settings`' form)."""
    levels = {m: float(MODAL[m]) for m in posture.MUSCLES}
    return {"vowel": START_VOWEL, "p_lung_Pa": DEFAULT_P_LUNG_PA, "levels": levels}


def vowels() -> list:
    """The vowel menu: the tract's presets (not the schedules' building blocks, whose names have
    an underscore)."""
    import tract

    return [v for v in tract.available() if "_" not in v]


@functools.cache
def muscle_colours() -> dict:
    """The muscles' colours of the project's figures (synth.colours.MUSCLE_COLOURS, the
    activation panel of figure.png), as CSS hex colours, in posture.MUSCLES order."""
    from ..colours import MUSCLE_COLOURS

    return {m: MUSCLE_COLOURS[m] for m in posture.MUSCLES}


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _short(v, limit: int = 40) -> str:
    r = repr(v)
    return r if len(r) <= limit else r[: limit - 3] + "..."


def _model(vowel: str, sr_Hz: int, seed: int):
    raw = {"duration_s": SESSION_S, "sample_rate_Hz": sr_Hz, "seed": seed, "vowel": vowel,
           "lungs": {"pressure_Pa": DEFAULT_P_LUNG_PA, "onset_s": 0.0}}  # fmt: skip
    return pipeline.build_model(cfgmod.resolve(raw))


class _LiveSink:
    """Keeps the rows the page needs from each block, and a ring of the last 100 ms for F0 and SPL."""

    ROWS = {"p_out": SK.O_POUT, "area": SK.O_AREA, "flow": SK.O_FLOW, "contact": SK.O_CONTACT}

    def __init__(self, sr_Hz: int):
        self.sr = sr_Hz
        self.n_ring = int(round(max(F0_WINDOW_S, SPL_WINDOW_S, TRACE_S) * sr_Hz))
        self.ring = np.zeros((len(self.ROWS), self.n_ring))
        self.filled = 0
        self.block = {}
        self.activation = np.zeros(5)
        self.posture = np.zeros(3)

    def snapshot(self) -> tuple:
        # (the block, the activation and the posture are replaced, never written: kept by reference)
        return self.ring.copy(), self.filled, self.block, self.activation, self.posture

    def restore(self, snap: tuple) -> None:
        ring, self.filled, self.block, self.activation, self.posture = snap
        np.copyto(self.ring, ring)

    def write(self, i0: int, t_s: np.ndarray, out: np.ndarray) -> None:
        n = t_s.size
        self.block = {k: out[r, :n].copy() for k, r in self.ROWS.items()}
        m = min(n, self.n_ring)
        self.ring[:, :-m] = self.ring[:, m:]
        self.ring[:, -m:] = out[list(self.ROWS.values()), n - m : n]
        self.filled = min(self.n_ring, self.filled + m)
        rows = {"CT": SK.O_CT, "TA": SK.O_TA, "LCA": SK.O_LCA, "PCA": SK.O_PCA, "IA": SK.O_IA}
        self.activation = out[[rows[m] for m in posture.MUSCLES], n - 1].copy()  # in posture.MUSCLES order
        self.posture = out[[SK.O_XI02, SK.O_STRAIN, SK.O_ANGLE], n - 1].copy()


def running_f0_Hz(area_m2: np.ndarray, contact_m2: np.ndarray, sr_Hz: float) -> float | None:
    """F0 from the normalised autocorrelation of the glottal area (lags 50-1000 Hz), or None when the
    folds do not touch (no contact of 1 mm^2, the project's voicing criterion) or the area is not
    periodic (peak below 0.5)."""
    if area_m2.size < 8 or float(np.max(contact_m2)) < 1e-6:
        return None
    x = area_m2 - area_m2.mean()
    e = float(np.dot(x, x))
    if e <= 0.0:
        return None
    n = x.size
    spec = np.fft.rfft(x, 1 << int(2 * n - 1).bit_length())
    ac = np.fft.irfft(spec * np.conj(spec))[:n] / e  # zero-padded: the linear autocorrelation
    lo, hi = int(sr_Hz / 1000.0), min(n - 2, int(sr_Hz / 50.0))
    if hi <= lo + 2:
        return None
    seg = ac[lo:hi]
    # the first peak above 0.5 after the autocorrelation's first dip (avoids sub-harmonics)
    below = np.flatnonzero(seg < 0.0)
    if below.size == 0:
        return None
    start = int(below[0])
    k = start + int(np.argmax(seg[start:]))
    if seg[k] < 0.5:
        return None
    cand = np.flatnonzero(seg[start:] > 0.9 * seg[k])
    k = start + int(cand[0])
    while k + 1 < seg.size and seg[k + 1] > seg[k]:
        k += 1
    j = lo + k  # 0 < j < n - 1: seg[0] > 0 (no dip at lag 0) and hi <= n - 2
    a, b, c = ac[j - 1], ac[j], ac[j + 1]  # parabolic refinement
    d = a - 2 * b + c
    off = 0.5 * (a - c) / d if d != 0 else 0.0
    return float(sr_Hz / (j + off))


def spl_dB(p_Pa: np.ndarray) -> float | None:
    """Sound pressure level (dB re 20 uPa) of ``p_Pa``; None for silence."""
    rms = math.sqrt(float(np.mean(np.square(p_Pa)))) if p_Pa.size else 0.0
    return 20.0 * math.log10(rms / _P_REF_PA) if rms > 0 else None


def top_view(params: posture.PostureParams, state: np.ndarray) -> dict:
    """The folds from above (mm, anterior up, as TH2007 Fig. 4 and ``synth posture --figure4``):
    the arytenoids, the vocal processes, the glottis, the thyroid outline."""
    derived = derived_from_states(params, state[None, :])[0]
    mm = lambda a: np.round(np.asarray(a) * 1e3, 3).tolist()  # noqa: E731
    vp = geometry.glottis_outline(params, state, derived)[1]
    return {
        "thyroid": mm(geometry.thyroid_outline(params, 40)),
        "arytenoids": [mm(geometry.arytenoid_outline(params, state, s)) for s in (+1, -1)],
        "glottis": mm(geometry.glottis_outline(params, state, derived)),
        "vocal_processes": [mm(vp), mm([-vp[0], vp[1]])],
        "xi02_mm": round(float(derived[PK.D_XI02]) * 1e3, 3),
        "strain": round(float(derived[PK.D_EPS]), 4),
        "gap_mm": round(float(derived[PK.D_POST_GAP]) * 1e3, 3),
    }


class LiveSynth:
    """One client's live larynx: held inputs, changed between blocks, the state carried over."""

    def __init__(
        self,
        *,
        vowel: str = START_VOWEL,
        levels: dict | None = None,
        p_lung_Pa: float = DEFAULT_P_LUNG_PA,
        sr_Hz: int = 44100,
        seed: int = 1,
        block_s: float = BLOCK_S,
    ):
        lv = {**MODAL, **(levels or {})}
        check_inputs(lv, p_lung_Pa, vowel)
        self.sr = int(sr_Hz)
        self.seed = seed
        self.block_s = block_s
        self.levels = {m: float(lv[m]) for m in posture.MUSCLES}
        self.p_lung_Pa = float(p_lung_Pa)
        self.vowel = vowel
        self.samples = self.blocks = 0  # samples and blocks synthesized in this session (all engines)
        self.table = None  # an EMG file's activation table (session clock), while it plays
        self.sink = _LiveSink(self.sr)
        #: the version of each input the engine holds (the server's numbering: see ``stream``)
        self.applied = {"levels": 0, "p_lung_Pa": 0, "vowel": 0, "table": 0}
        #: F0, SPL, traces and the top view come with every views_every-th block (60 ms)
        self.views_every = max(1, int(round(0.06 / block_s)))
        self._new_engine(None)

    # --- inputs ---------------------------------------------------------------------------------
    def set_levels(self, levels: dict) -> None:
        """Hold some muscles at new levels (0..1) from the next block on; stops an EMG playback."""
        lv = {**self.levels, **{str(k).upper(): v for k, v in levels.items()}}
        check_inputs(lv)
        self.levels = {m: float(lv[m]) for m in posture.MUSCLES}
        self.table = None
        self.engine.set_activation(posture.Activation.constant(**self.levels))

    def set_lung_pressure(self, p_Pa: float) -> None:
        check_inputs(p_lung_Pa=p_Pa)
        self.p_lung_Pa = float(p_Pa)
        self.engine.set_lung_pressure(self.p_lung_Pa)

    def set_vowel(self, vowel: str) -> None:
        check_inputs(vowel=vowel)
        if vowel != self.vowel:
            self.vowel = vowel
            self._new_engine(self.engine.posture_state)

    def play_table(self, act: posture.Activation) -> float:
        """Follow an activation table (an EMG file's, times from 0) from the next block on; the
        muscles then hold its last levels.  Returns the table's length (s)."""
        t0 = self.engine.t_s
        self.table = posture.Activation(act.t_s + t0, act.values)
        self.engine.set_activation(self.table)
        return float(act.t_s[-1] - act.t_s[0])

    @property
    def playing_table(self) -> bool:
        return self.table is not None and self.engine.t_s < float(self.table.t_s[-1])

    # --- rollback (the server's speculative queue) ------------------------------------------------
    def snapshot(self) -> tuple:
        """Everything a block changes (the engine's posture, kernel and noise states, the views'
        ring, the counters, the held inputs and what is applied of them): :meth:`restore` of it
        continues exactly as from here, as often as it is called.  The engine itself is kept by
        reference (a vowel change makes a new one; the old one is not stepped again)."""
        return (self.engine, self.engine.snapshot(), self.sink.snapshot(), self.samples, self.blocks, dict(self.levels),
                self.p_lung_Pa, self.vowel, self.table, self.model, dict(self.applied))  # fmt: skip

    def restore(self, snap: tuple) -> None:
        """Back to a :meth:`snapshot`."""
        (self.engine, engine, sink, self.samples, self.blocks, levels, self.p_lung_Pa, self.vowel, self.table,
         self.model, applied) = snap  # fmt: skip
        self.engine.restore(engine)
        self.sink.restore(sink)
        self.levels, self.applied = dict(levels), dict(applied)

    def restart(self) -> None:
        """A fresh larynx (from the cadaveric posture) with the held inputs: after a block that
        diverged, whose state is past repair."""
        self.table = None
        self._new_engine(None)

    def _new_engine(self, posture_state) -> None:
        self.model = _model(self.vowel, self.sr, self.seed)
        self.engine = pipeline.Engine(self.model, block_s=self.block_s)
        if posture_state is not None:
            self.engine.posture_state = np.array(posture_state)
        self.engine.set_activation(posture.Activation.constant(**self.levels))
        self.engine.set_lung_pressure(self.p_lung_Pa)

    # --- output ---------------------------------------------------------------------------------
    def step(self) -> dict:
        """Synthesize the next block: {'audio': float32 (n,), 'info': a JSON-able table}; every
        views_every-th block's info also has f0_Hz, spl_dB, traces and view."""
        if self.engine.done:
            self._new_engine(self.engine.posture_state)
        if self.table is not None and not self.playing_table:  # the file has ended: hold its last levels
            self.levels = {m: float(v) for m, v in zip(posture.MUSCLES, self.table.values[-1])}
            self.table = None
            self.engine.set_activation(posture.Activation.constant(**self.levels))
        t0 = self.engine.t_s
        n = self.engine.step(self.sink)
        self.samples += n
        self.blocks += 1
        s = self.sink
        info = {
            "t_s": t0,
            "n": n,
            "peak_Pa": float(np.max(np.abs(s.block["p_out"]))),
            "activation": dict(zip(posture.MUSCLES, np.round(s.activation, 4).tolist())),
            "playing_file": self.playing_table,
            "block_contact_max_mm2": float(np.max(s.block["contact"]) * 1e6),
        }
        if self.blocks % self.views_every == 0:  # what the page draws, at some 17 frames a second
            ring = s.ring[:, -s.filled :]
            n_f0 = int(F0_WINDOW_S * self.sr)
            n_tr = int(TRACE_S * self.sr)
            d = TRACE_DECIMATE
            info["f0_Hz"] = running_f0_Hz(ring[1, -n_f0:], ring[3, -n_f0:], self.sr)
            info["spl_dB"] = spl_dB(ring[0, -int(SPL_WINDOW_S * self.sr) :])
            info["traces"] = {
                "dt_s": d / self.sr,
                "area_mm2": np.round(ring[1, -n_tr::d] * 1e6, 4).tolist(),
                "flow_L_s": np.round(ring[2, -n_tr::d] * 1e3, 5).tolist(),
                "contact_mm2": np.round(ring[3, -n_tr::d] * 1e6, 4).tolist(),
            }
            info["view"] = self.view()
        audio = np.clip(s.block["p_out"] / FULL_SCALE_PA, -1.0, 1.0).astype(np.float32)
        return {"audio": audio, "info": info}

    def view(self) -> dict:
        """The folds from above at the end of the last block."""
        return top_view(self.model.posture_params, self.engine.posture_state)

    def settings(self) -> dict:
        return {"vowel": self.vowel, "p_lung_Pa": self.p_lung_Pa, "levels": dict(self.levels)}


# --- Save and Record --------------------------------------------------------------------------
def _toml_value(v) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, int):
        return str(v).lower()  # (a bool: true, false)
    return repr(float(v))


def toml_text(cfg: dict, comment: str = "") -> str:
    """A run configuration (top keys and one level of tables) as TOML text."""
    lines = [f"# {c}" for c in comment.splitlines()] if comment else []
    lines += [f"{k} = {_toml_value(v)}" for k, v in cfg.items() if not isinstance(v, dict)]
    for k, v in cfg.items():
        if isinstance(v, dict):
            lines += ["", f"[{k}]"] + [f"{kk} = {_toml_value(vv)}" for kk, vv in v.items()]
    text = "\n".join(lines) + "\n"
    cfgmod.resolve(tomllib.loads(text))  # what Save writes, synth run accepts
    return text


def settings_config(settings: dict, duration_s: float = 1.0, sr_Hz: int = 44100, seed: int = 1) -> dict:
    """The held inputs as a run configuration: the posture starts settled under them (as the
    studio's larynx is after its first few hundred ms), the lung pressure a step (onset 0)."""
    return {
        "duration_s": float(duration_s), "sample_rate_Hz": int(sr_Hz), "seed": int(seed), "vowel": settings["vowel"],
        "lungs": {"pressure_Pa": float(settings["p_lung_Pa"]), "onset_s": 0.0},
        "activation": {m: float(settings["levels"][m]) for m in posture.MUSCLES},
        "posture": {"start": "settled"},
    }  # fmt: skip


def settings_toml(settings: dict, duration_s: float = 1.0, sr_Hz: int = 44100) -> str:
    """Save: the held inputs as a TOML that ``synth run CONFIG.toml -o OUT`` reproduces."""
    return toml_text(
        settings_config(settings, duration_s, sr_Hz),
        "synth studio: the settings held on the page (synth run THIS.toml -o OUT)",
    )


class Recorder:
    """The inputs of a live session, block by block, as ``[activation]`` and ``[lungs]``
    breakpoints.  The engine holds each block's inputs and changes them at the block boundary;
    a change at t is written as the old value at t - dt and the new value at t (dt the posture
    step, 0.25 ms: a ramp over one RK4 step), so ``synth run`` drives the posture model as the
    studio did to within one step.  The vowel is the one held when recording started (a vowel
    change is a discontinuous tube in the studio, which a run's score would glide through)."""

    def __init__(self, settings: dict, t0_s: float, dt_s: float = posture.DEFAULT_DT_S):
        self.t0, self.dt = t0_s, dt_s
        self.vowel = settings["vowel"]
        self.tracks = {m: [[0.0, float(settings["levels"][m])]] for m in posture.MUSCLES}
        self.lungs = [[0.0, float(settings["p_lung_Pa"])]]
        self.t_end = 0.0
        self.closed_s = math.inf

    def block(self, t_s: float, levels: dict, p_lung_Pa: float, n_s: float) -> None:
        """The inputs held over the block starting at t_s (session clock) for n_s seconds."""
        t = round(t_s - self.t0, 9)
        if t >= self.closed_s:
            return
        for m in posture.MUSCLES:
            self._point(self.tracks[m], t, float(levels[m]))
        self._point(self.lungs, t, float(p_lung_Pa))
        self.t_end = max(self.t_end, t + n_s)

    def close(self, t_s: float) -> None:
        """The recording ends at t_s (session clock): what came after is forgotten, and so is any
        block that comes still."""
        self.truncate(t_s)
        self.closed_s = round(t_s - self.t0, 9)
        self.t_end = max(self.closed_s, 0.0)  # the blocks before the first recorded one held the first inputs

    def truncate(self, t_s: float) -> None:
        """Forget the blocks from t_s (session clock) on: the server computes them again (with a
        newer input) and records them again."""
        t = round(t_s - self.t0, 9)
        for tr in [*self.tracks.values(), self.lungs]:
            while len(tr) > 1 and tr[-1][0] > t - 0.5 * self.dt:
                tr.pop()
        self.t_end = min(self.t_end, max(t, 0.0))

    def _point(self, track: list, t: float, v: float) -> None:
        if t < 0.0:  # a block from before the recording started, computed again: what the recording starts with
            track[0][1] = v
            return
        if v == track[-1][1]:
            return
        if t - self.dt > track[-1][0]:
            track.append([round(t - self.dt, 9), track[-1][1]])
        track.append([t, v])

    def config(self, sr_Hz: int = 44100) -> dict:
        def sched(tr):
            return tr[0][1] if len(tr) == 1 else copy.deepcopy(tr)

        return {
            "duration_s": round(max(self.t_end, 0.01), 6), "sample_rate_Hz": int(sr_Hz), "seed": 1,
            "vowel": self.vowel,
            "lungs": {"pressure_Pa": sched(self.lungs), "onset_s": 0.0},
            "activation": {m: sched(self.tracks[m]) for m in posture.MUSCLES},
            "posture": {"start": "settled"},
        }  # fmt: skip

    def toml(self, sr_Hz: int = 44100) -> str:
        return toml_text(self.config(sr_Hz), "synth studio: a recorded slider trajectory (synth run THIS.toml -o OUT)")
