"""The Engine: a model's synthesis stepped block by block (the posture over the block, its track
as the control-rate drive of the coupled kernel, the block's signals into a sink), and the
state the coupled kernel carries from block to block (:class:`KernelState`)."""

from __future__ import annotations

import math
import time

import numpy as np

import posture
import posture.kernels
import tract
import tract.kernels as TK

from . import folds
from . import kernels as SK
from ..exceptions import InputError, SimulationDiverged, translating
from .model import Model
from .noise import NoiseSource
from .sinks import BlockTimes, Sink

#: the quantity that went non-finite in the audio-rate kernel, and what to try: the folds, the flow
#: and the tubes are stepped once per sample, so a higher sample rate integrates them more finely
_HIGHER_SR = "try a higher sample_rate_Hz (up to 192000) or "
_DIVERGED = {
    SK.STATUS_GLOTTIS: (
        "vocal-fold mass displacement",
        _HIGHER_SR + "glottis.mechanics_stages = 4 (RK4 for the fold masses)",
    ),
    SK.STATUS_FLOW: ("glottal flow", _HIGHER_SR + "a lower lung pressure"),
    SK.STATUS_TRACT: ("radiated pressure", _HIGHER_SR + "a lower lung pressure"),
}
BLOCK_S = 1.0
_PT_ROWS = np.array([r for r, _ in SK.PASS_THROUGH], dtype=np.int64)
_PT_COLS = np.array([c for _, c in SK.PASS_THROUGH], dtype=np.int64)


def _posture_initial_state(model: Model) -> np.ndarray:
    y = posture.cadaveric_state(model.posture_params)
    if model.posture_start == "settled":
        a0 = posture.Activation(np.zeros(1), model.activation.values[:1])
        y = posture.simulate(a0, 1.0, model.posture_params, dt_s=model.posture_dt_s, initial_state=y).final_state
    return y


def _drive(track: posture.PostureTrack, model: Model, p_lung_Pa: np.ndarray | None = None) -> np.ndarray:
    """The posture track as the kernel's control-rate drive (rows: posture steps), with the lung
    pressure at the track's times (``p_lung_Pa``; default the model's).  The kernel interpolates
    it linearly to the audio rate, for the glottis and for the output signals."""
    d = np.empty((track.t_s.size, SK.N_DRIVE))
    act = track.activation
    d[:, SK.DR_XI02] = track.xi02_m if model.hold_xi02_m is None else model.hold_xi02_m
    d[:, SK.DR_STRAIN] = track.strain
    d[:, SK.DR_SMUC] = track.stress_Pa("MUC")
    d[:, SK.DR_SLIG] = track.stress_Pa("LIG")
    d[:, SK.DR_STA] = track.stress_Pa("TA")
    d[:, SK.DR_APGO] = track.posterior_area_m2
    d[:, SK.DR_PLUNG] = model.lung_pressure_Pa(track.t_s) if p_lung_Pa is None else p_lung_Pa
    d[:, SK.DR_PSI02] = track.psi02_m
    d[:, SK.DR_ANGLE] = glottal_angle_deg(d[:, SK.DR_XI02], model.glottis_params.rest_length_m)
    for col, m in ((SK.DR_CT, "CT"), (SK.DR_TA, "TA"), (SK.DR_LCA, "LCA"), (SK.DR_PCA, "PCA"), (SK.DR_IA, "IA")):
        d[:, col] = act[:, posture.MUSCLES.index(m)]
    return d


def glottal_angle_deg(xi02_m, rest_length_m: float) -> np.ndarray:
    """The glottal angle, one definition for signals.npz and posture.npz: 2 atan(xi02 / L) from
    the membranous opening at the vocal processes (xi02, 0 when they touch) and the fold's rest
    length L (the glottis model's ``rest_length_m``), as TH2007 relate their 60-80 degrees to a
    glottal length of 1.0 cm."""
    return np.degrees(2.0 * np.arctan2(np.maximum(np.asarray(xi02_m, dtype=np.float64), 0.0), rest_length_m))


class KernelState:
    """What the coupled kernel carries from block to block for one model (the vocal folds'
    state, tract waves, lip radiation, last pressures and flow), its constant arrays, and the
    kernel compiled for the model's vocal-fold model (synth.engine.folds)."""

    def __init__(self, model: Model):
        tp = model.tract_params
        sr = model.sr_Hz
        sup, sub = model.supra, model.sub
        fold = folds.get(model.glottis_model)
        self.run_block = folds.kernel_for(fold).run_block
        self.gc = fold.consts(model.glottis_params)
        self.gstate = np.zeros(fold.N_STATE)
        self.sup = SK.SupTube(sup.kernel_buffer(), sup.kin.copy(), sup.area_m2.copy(), np.zeros(2), sup.tc,
                              sup.is_kinetic.copy())  # fmt: skip
        self.sub = SK.SubTube(sub.kernel_buffer(), sub.area_m2.copy(), sub.area_m2.copy(), sub.tc,
                              sub.is_kinetic.copy())  # fmt: skip
        self.mem = np.zeros(SK.N_MEM)
        self.mem[SK.M_JDRIVE] = -1.0
        self.pre = np.zeros(SK.pre_size(fold))  # the folds' pre-pass (scratch, not carried)
        rad_R, rad_L, kappa = tract.model.lip_constants(sup, sr, tp)
        rho_c = tp.air_density_kg_m3 * tp.sound_speed_m_s
        z_lung = rho_c / sub.area_m2[-1]
        r_aw = tp.lower_airway_resistance_Pa_s_m3
        h_b0, h_b1, h_a1 = tract.model.head_filter(tp, sr)
        a = sup.area_m2
        narrow_last = int(a.size - 1 - np.argmin(a[::-1])) == a.size - 1
        f = float
        self.coupling = SK.Coupling(
            rho=f(tp.air_density_kg_m3), c=f(tp.sound_speed_m_s),
            mu=f(tp.air_viscosity_Pa_s) * (1.0 if tp.viscous_flow else 0.0),
            r_lung=f((r_aw - z_lung) / (r_aw + z_lung)), noise_gain=f(tp.noise_gain_Pa_s3_m4),
            mic_m=f(tp.mic_distance_m),
            sr=f(sr), sup_n=int(sup.n_sections), sub_n=int(sub.n_sections), n_kin=int(sup.n_kin),
            n_conus=int(tract.model.conus_sections(sub, tp)),
            lip_mode=int(TK.LIPS_RADIATION if tp.lip_radiation else TK.LIPS_OPEN),
            rad_R=f(rad_R), rad_L=f(rad_L), kappa=f(kappa),
            al_sup0=f(sup.alpha_first), al_sub0=f(sub.alpha_first), al_lip=f(sup.alpha_last), al_lung=f(sub.alpha_last),
            sup_mode=int(sup.mode), sub_mode=int(sub.mode), art=model.score is not None, a_floor=f(tp.min_area_m2),
            lip_noise=bool(sup.n_kin == 0 and narrow_last and tp.kinetic_losses),
            k_exit=f(tp.glottal_exit_loss_coefficient if tp.kinetic_losses else 1.0),
            h_b0=f(h_b0), h_b1=f(h_b1), h_a1=f(h_a1),
        )  # fmt: skip
        self.no_table = np.zeros((1, 1))

    def snapshot(self) -> tuple:
        """Copies of everything the kernel writes (the glottis state, every array of the two tubes,
        the memory); :meth:`restore` puts them back in place (the same arrays, so the tuples the
        kernel is called with stay valid), and may be called with one snapshot again and again."""
        copy = lambda t: type(t)(*(a.copy() if isinstance(a, np.ndarray) else a for a in t))  # noqa: E731
        return self.gstate.copy(), copy(self.sup), copy(self.sub), self.mem.copy()

    def restore(self, snap: tuple) -> None:
        gstate, sup, sub, mem = snap
        for dst, src in ((self.gstate, gstate), (self.mem, mem), *zip(self.sup, sup), *zip(self.sub, sub)):
            if isinstance(dst, np.ndarray):
                np.copyto(dst, src)

    def run(self, i0: int, n: int, drive: np.ndarray, drive_t0_s: float, drive_rate_Hz: float, noise: np.ndarray,
            out: np.ndarray, sup_table: np.ndarray | None = None):
        """Samples i0 .. i0 + n - 1 into out[:, :n] (out: (SK.N_OUT, >= n)); returns (status, k).
        ``sup_table`` (drive rows, sections): a scored run's supraglottal areas at the drive rows."""
        table = self.no_table if sup_table is None else sup_table
        return self.run_block(i0, n, drive, drive_t0_s, drive_rate_Hz, self.gc, self.gstate, self.sup, self.sub,
                              self.coupling, noise, self.mem, out, table, self.pre)  # fmt: skip


class Engine:
    """A model's synthesis, stepped block by block: the posture model over the block (from the
    state the last block ended in), its track as the control-rate drive of the coupled kernel,
    the block's signals into a sink.  Between blocks the inputs may change
    (:meth:`set_activation`, :meth:`set_lung_pressure`): the state carries over, so a live page or
    a time-varying input steps the same engine that :func:`run` loops over.

    The sink of each step keeps the :class:`Sink` contract.
    """

    @translating
    def __init__(self, model: Model, *, block_s: float = BLOCK_S, keep_posture: bool = False):
        sr = model.sr_Hz
        if model.n_samples < 2:
            raise InputError(f"duration_s={model.duration_s} s gives fewer than 2 samples at {sr} Hz")
        if not 0.0 < block_s <= 3600.0:
            raise InputError(f"block_s = {block_s!r} s is outside the allowed range (0, 3600] s")
        self.model = model
        self.n_total = model.n_samples
        self.steps_per_block = max(1, int(round(block_s / model.posture_dt_s)))
        self.block_T = self.steps_per_block * model.posture_dt_s
        self.keep_posture = keep_posture
        self.activation = model.activation
        self.lung_pressure_Pa = model.lung_pressure_Pa
        self.kernel = KernelState(model)
        self.noise = NoiseSource(model.seed, sr, model.tract_params.aspiration_band_Hz)
        self.posture_state = _posture_initial_state(model)
        self.blocks = 0
        self.i0 = 0
        self.timing = {"posture_s": 0.0, "audio_s": 0.0, "io_s": 0.0}
        self._decim = max(1, int(round(1e-3 / model.posture_dt_s)))
        self._post_t, self._post_rows = [], []
        self._out = None
        self._times = BlockTimes()  # the serial loop's block times
        self.failed = None  # the error a step stopped with: the state is then past repair
        self.failed_at_s = 0.0  # the start of the block it stopped in (s)

    @property
    def done(self) -> bool:
        return self.i0 >= self.n_total

    @property
    def t_s(self) -> float:
        """Time of the next sample to synthesize (s)."""
        return self.i0 / self.model.sr_Hz

    def set_activation(self, activation: posture.Activation) -> None:
        """Drive the posture model with ``activation`` (times on the run's clock) from the next
        block on; the posture state carries over (with ``posture.start = "settled"`` the first
        block starts settled under the model's own activation, whatever is set here)."""
        if not isinstance(activation, posture.Activation):
            raise InputError(f"set_activation: expected a posture.Activation, got {type(activation).__name__}")
        self.activation = activation

    def set_lung_pressure(self, pressure_Pa: float) -> None:
        """Hold the lung pressure at ``pressure_Pa`` (Pa, 0..20000) from the next block on.  It
        replaces the model's whole schedule, its onset ramp (``lungs.onset_s``) included: set
        before the first block, the run starts on a step of pressure."""
        p = float(pressure_Pa)
        if not (math.isfinite(p) and 0.0 <= p <= 20000.0):
            raise InputError(f"set_lung_pressure: {pressure_Pa!r} Pa is outside the allowed range [0, 20000] Pa")
        self.lung_pressure_Pa = lambda t_s: np.full(np.shape(t_s), p)

    @translating
    def step(self, sink) -> int:
        """Synthesize the next block into ``sink``; returns the number of samples written (0 when
        the run is done).  Raises SimulationDiverged with the time and quantity on a blow-up;
        after that (or any error inside a block) the engine refuses further steps."""
        if self.failed is not None:
            raise InputError(f"Engine.step: this engine stopped at t={self.failed_at_s:.5f} s ({self.failed}); "
                             "make a new one")
        if self.done:
            return 0
        if not isinstance(sink, Sink):
            raise InputError(f"Engine.step: the sink ({type(sink).__name__}) has no write(i0, t_s, out) method")
        start_s = self.t_s
        try:
            return self._step(sink)
        except BaseException as exc:  # (the block that failed starts at start_s, even past its compute)
            self.failed, self.failed_at_s = f"{type(exc).__name__}: {exc}", start_s
            raise

    def _step(self, sink) -> int:
        block = self.prepare(self.blocks, self.i0)
        n = block[2] - block[1]
        if self._out is None or self._out.shape[1] < n:  # one buffer for every block (no page faults per block)
            self._out = np.empty((SK.N_OUT, n))
        self.compute(block, self._out)
        self.timing["io_s"] += self.emit(block, self._out, sink, self._times)
        return n

    def prepare(self, k: int, i0: int) -> tuple:
        """What block ``k`` (from sample ``i0``) needs before the kernel: the posture over it (from
        the state the last prepared block ended in), its drive, a scored run's tube areas, the
        noise.  Blocks are prepared in order, each once; nothing here reads the kernel's state,
        so a pipelined run prepares the next block while the kernel runs this one."""
        model = self.model
        sr, dtp = model.sr_Hz, model.posture_dt_s
        t0 = k * self.block_T
        t1 = (k + 1) * self.block_T
        i1 = min(self.n_total, int(math.ceil(t1 * sr - 1e-9)))
        n_steps = self.steps_per_block
        if i1 >= self.n_total:  # last block: just long enough to cover the last sample
            n_steps = max(1, int(math.ceil(((self.n_total - 1) / sr - t0) / dtp - 1e-9)) + 1)
        c0 = time.perf_counter()
        track = posture.simulate(self.activation, n_steps * dtp, model.posture_params, dt_s=dtp,
                                 initial_state=self.posture_state, t0_s=t0)  # fmt: skip
        self.posture_state = track.final_state
        drive = np.ascontiguousarray(_drive(track, model, self.lung_pressure_Pa(track.t_s)))
        c1 = time.perf_counter()
        n = i1 - i0
        table = model.tube_areas(track.t_s) if model.score is not None else None
        noise = self.noise.draw(n)
        c2 = time.perf_counter()
        return t0, i0, i1, track, drive, table, noise, c1 - c0, c2 - c1

    def compute(self, block: tuple, buf: np.ndarray) -> int:
        """The kernel over a prepared block (:meth:`prepare`) into ``buf`` ((SK.N_OUT, >= n)),
        the block's signals but the posture-rate rows, which :meth:`emit` fills; returns n.
        A blow-up raises SimulationDiverged with its time and quantity."""
        t0, i0, i1, track, drive, table, noise, posture_s, extra_s = block
        sr, dtp = self.model.sr_Hz, self.model.posture_dt_s
        c1 = time.perf_counter()
        n = i1 - i0
        status, bad = self.kernel.run(i0, n, drive, t0, 1.0 / dtp, noise, buf, table)
        if status != SK.STATUS_OK:
            t_bad = (i0 + bad) / sr
            q, hint = _DIVERGED[status]
            raise SimulationDiverged(f"synthesis diverged: {q} became non-finite at t={t_bad:.5f} s",
                                     t_s=t_bad, quantity=q, hint=hint)  # fmt: skip
        c2 = time.perf_counter()
        if self.keep_posture:  # copies: a strided view would keep the block's whole full-rate track alive
            self._post_t.append(track.t_s[:-1:self._decim].copy())
            self._post_rows.append(track.state[:-1:self._decim].copy())
        self.timing["posture_s"] += posture_s
        self.timing["audio_s"] += extra_s + c2 - c1
        self.i0 = i1
        self.blocks += 1
        return n

    def emit(self, block: tuple, buf: np.ndarray, sink, times: BlockTimes) -> float:
        """A computed block (:meth:`compute`, in ``buf``) into ``sink``: the posture-rate rows
        (SK.PASS_THROUGH) interpolated from the block's drive, then ``sink.write`` with the
        block's times from ``times`` (one BlockTimes per thread that emits); returns the time it
        took (s).  Nothing here reads the engine's state, so a pipelined run emits a block while
        the kernel computes the next."""
        c = time.perf_counter()
        t0, i0, i1, _, drive, *_ = block
        m, n = self.model, i1 - i0
        SK.interpolate_drive(i0, n, drive, t0, 1.0 / m.posture_dt_s, float(m.sr_Hz), _PT_ROWS, _PT_COLS, buf)
        sink.write(i0, times(i0, n, m.sr_Hz), buf[:, :n])
        return time.perf_counter() - c

    def snapshot(self) -> tuple:
        """The state a block starts from (kernel, noise, posture, counters, inputs), for a live
        client that may compute the blocks from here again (synth.studio): :meth:`restore`
        continues exactly as from here.  Not for a pipelined run (its prepared block is ahead)."""
        return (self.kernel.snapshot(), self.noise.snapshot(), self.posture_state.copy(), self.blocks, self.i0,
                self.activation, self.lung_pressure_Pa, self.failed, dict(self.timing))  # fmt: skip

    def restore(self, snap: tuple) -> None:
        kernel, noise, posture_state, self.blocks, self.i0, self.activation, self.lung_pressure_Pa, self.failed, timing = snap
        self.kernel.restore(kernel)
        self.noise.restore(noise)
        self.posture_state = posture_state.copy()
        self.timing = dict(timing)

    def summary(self) -> dict:
        """Timing, and with ``keep_posture`` the posture state decimated to 1 kHz."""
        return {
            "posture_t_s": np.concatenate(self._post_t) if self._post_t else np.zeros(0),
            "posture_state": (np.concatenate(self._post_rows) if self._post_rows
                              else np.zeros((0, posture.kernels.N_STATE))),
            "timing": dict(self.timing),
        }  # fmt: skip
