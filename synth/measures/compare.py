"""Simulated against recorded microphone signals.

Voicing, F0 and intensity come from Praat (through parselmouth: Boersma's autocorrelation pitch
tracker and intensity analysis, the phonetics standard), not from a home-made tracker.

Both signals are brought to a common sample rate (the lower of the two) and aligned by the lag
that maximises the cross-correlation of their amplitude envelopes (30 Hz low-pass, 1 kHz,
parabolic interpolation of the peak).  The lag is defined so that recorded(t) matches
simulated(t - lag).  Optionally a dynamic-time-warping path over log band energies replaces the
single lag for the frame-by-frame measures.  The warping keeps to a Sakoe-Chiba band (Sakoe &
Chiba 1978): frame i of one side (10-ms frames) meets frame j of the other only where
|i - j| <= the sides' difference in frames plus DTW_BAND_FRACTION (10 %) of the longer side, at
least DTW_BAND_MIN_FRAMES (1 s).  Its memory is one byte a cell of the band (at most
MAX_DTW_CELLS, 100 MB) and two rows of the accumulated cost.  Where the unconstrained path keeps
inside the band, the path is that path, bit for bit (for sides of up to 1 s the band holds every
frame pair); it binds only where the sides drift apart by more than the band, e.g. two 2-minute
sides offset by more than 12 s, or two 10-s sides by more than 1 s.

Each side is refused from its header, before it is read, outside MIN_COMPARE_RATE_HZ to
MAX_COMPARE_RATE_HZ (1.2 to 384 kHz) or beyond MAX_COMPARE_S (120 s) or MAX_COMPARE_SAMPLES
(3 000 000 samples): the analyses are held in memory, and two sides at these limits stay under
1 GB.

Voiced intervals are runs of voiced Praat pitch frames, with gaps up to ``merge_gap_s`` closed and
runs shorter than ``min_voiced_s`` dropped; each is reported on its own file's time axis.

Each side also reports its stops' acoustic voice onset times as [release_s, voicing_onset_s]
pairs (``vot_intervals_s``, VOT = voicing_onset_s - release_s, Lisker & Abramson 1964), on its own
time axis, from :func:`synth.measures.vot.acoustic_vot` (the detector and its thresholds are
described there).
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numba import njit
from scipy import signal as sps

from ..exceptions import InputError, shown
from . import phonetable, vot
from .praat import PITCH_CEILING_HZ, PITCH_FLOOR_HZ, TIME_STEP_S, merged_runs, voiced_runs

MERGE_GAP_S = 0.03
MIN_VOICED_S = 0.03
ENVELOPE_RATE_HZ = 1000.0


@dataclass
class Side:
    """One signal and its analysis (times on the signal's own axis)."""

    name: str
    x: np.ndarray
    sr_Hz: float
    frame_t_s: np.ndarray
    f0_Hz: np.ndarray  # 0 where unvoiced
    intensity_t_s: np.ndarray
    intensity_dB: np.ndarray
    voiced_intervals_s: list
    ltas_f_Hz: np.ndarray
    ltas_dB: np.ndarray
    vot_intervals_s: list = field(default_factory=list)  # [(release_s, voicing_onset_s)] per stop
    t0_s: float = 0.0  # where x starts on its file's time axis (a --span's start)

    @property
    def duration_s(self) -> float:
        return self.x.size / self.sr_Hz

    @property
    def end_s(self) -> float:
        """Where x ends on its file's time axis."""
        return self.t0_s + self.duration_s

    def voiced_at(self, t_s) -> np.ndarray:
        t = np.asarray(t_s)
        v = np.zeros(t.shape, dtype=bool)
        for a, b in self.voiced_intervals_s:
            v |= (t >= a) & (t <= b)
        return v

    def summary(self) -> dict:
        f0 = self.f0_Hz[self.f0_Hz > 0]
        return {
            "file": self.name,
            "sample_rate_Hz": self.sr_Hz,
            "duration_s": self.duration_s,
            **({"span_s": [round(self.t0_s, 6), round(self.end_s, 6)]} if self.t0_s else {}),
            "voiced_intervals_s": [[round(a, 5), round(b, 5)] for a, b in self.voiced_intervals_s],
            "vot_intervals_s": [[round(a, 5), round(b, 5)] for a, b in self.vot_intervals_s],
            "f0_median_Hz": float(np.median(f0)) if f0.size else None,
            "intensity_max_dB": float(np.max(self.intensity_dB)) if self.intensity_dB.size else None,
        }


#: the longest side a comparison reads (s): a comparison's peak resident memory was measured as
#: about 330 MB, plus 0.67 MB a second and 66 bytes a sample of the two sides together (Praat's
#: 1-ms frames, the analyses, the figure): two sides at these limits took 0.82-0.85 GB
MAX_COMPARE_S = 120.0
#: the most samples a side may have (a channel's: 62.5 s at 48 kHz, 120 s at 25 kHz)
MAX_COMPARE_SAMPLES = 3_000_000
#: the most channels a recording may have (they are mixed down to one)
MAX_COMPARE_CHANNELS = 8
#: the lowest sample rate compared: the pitch tracker's ceiling (PITCH_CEILING_HZ) must lie
#: below the Nyquist frequency
MIN_COMPARE_RATE_HZ = 2 * PITCH_CEILING_HZ
#: the highest sample rate compared (the synthesizer's own rates go to 192 kHz)
MAX_COMPARE_RATE_HZ = 384_000.0


def _check_size(name, frames: int, sr: float, channels: int = 1) -> None:
    """Refuse a side before it is read: its rate outside [MIN_COMPARE_RATE_HZ,
    MAX_COMPARE_RATE_HZ], more than MAX_COMPARE_CHANNELS channels, or longer than MAX_COMPARE_S or
    MAX_COMPARE_SAMPLES."""
    if not (math.isfinite(sr) and MIN_COMPARE_RATE_HZ <= sr <= MAX_COMPARE_RATE_HZ):
        raise InputError(f"{name}: sample rate {sr:g} Hz: compare takes {MIN_COMPARE_RATE_HZ:g}-"
                         f"{MAX_COMPARE_RATE_HZ:g} Hz (the pitch ceiling, {PITCH_CEILING_HZ:g} Hz, must lie below "
                         f"half the rate)")  # fmt: skip
    if channels > MAX_COMPARE_CHANNELS:
        raise InputError(f"{name}: {channels} channels: compare takes at most {MAX_COMPARE_CHANNELS} (mixed down to one)")
    if frames > MAX_COMPARE_SAMPLES or frames > MAX_COMPARE_S * sr:
        raise InputError(f"{name}: too long to compare: {frames} samples at {sr:g} Hz ({frames / sr:.1f} s), over the "
                         f"limit of {MAX_COMPARE_S:g} s and {MAX_COMPARE_SAMPLES} samples a side (MAX_COMPARE_S, "
                         f"MAX_COMPARE_SAMPLES: the analyses are held in memory); compare shorter pieces")  # fmt: skip


def _npz_header(zf, member: str):
    """(shape, dtype, open member file positioned at the data) of a .npy inside an open zip,
    from its header alone."""
    readers = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}
    f = zf.open(member)
    try:
        version = np.lib.format.read_magic(f)
        if version not in readers:
            raise ValueError(f"{member}: .npy format version {version[0]}.{version[1]}")
        shape, _, dtype = readers[version](f)
    except BaseException:
        f.close()
        raise
    return shape, dtype, f


def _regular(path, what: str) -> None:
    """InputError unless ``path`` is a regular file (not a device, a FIFO, a socket or a
    folder): opened without blocking, so a FIFO with no writer cannot hang the command."""
    import corpora.files

    try:
        corpora.files.check_regular(path, max_bytes=None, what=what)
    except corpora.ParameterError as exc:
        raise InputError(str(exc)) from None


def _read_run_signals(folder: Path):
    """(p_out samples, rate) of a ``synth run`` folder's signals.npz, its size checked from the
    arrays' headers before p_out is read (t_s: only its first two values)."""
    import zipfile

    npz = folder / "signals.npz"
    bad = f"{npz}: not a synth run's signals.npz"
    _regular(npz, "signals.npz")
    try:
        with zipfile.ZipFile(npz) as zf:
            shape_t, dtype_t, ft = _npz_header(zf, "t_s.npy")
            with ft:
                if len(shape_t) != 1 or shape_t[0] < 2 or dtype_t.kind != "f":
                    raise InputError(f"{bad} (t_s must hold at least two times)")
                t01 = np.frombuffer(ft.read(2 * dtype_t.itemsize), dtype=dtype_t)
            dt = float(t01[1] - t01[0]) if t01.size == 2 else float("nan")
            sr = float(round(1.0 / dt)) if math.isfinite(dt) and dt > 0 else float("nan")
            shape, dtype, fp = _npz_header(zf, "p_out_Pa.npy")
            fp.close()
            if len(shape) != 1 or dtype.kind != "f":
                raise InputError(f"{bad} (p_out_Pa must be one column of numbers)")
            _check_size(npz, int(shape[0]), sr)
            with zf.open("p_out_Pa.npy") as fp:  # the size its header declares, now known to be bounded
                x = np.lib.format.read_array(fp, allow_pickle=False)
    except InputError:
        raise
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise InputError(f"{bad} ({' '.join(str(exc).split())[:120]})") from None
    if x.size != shape[0]:
        raise InputError(f"{bad} (p_out_Pa is cut short)")
    return np.asarray(x, dtype=np.float64), sr


def check_span(span_s, what: str = "--span") -> tuple[float, float] | None:
    """``span_s`` as (start, end) seconds, None for none; InputError unless 0 <= start < end,
    both finite."""
    if span_s is None:
        return None
    try:
        a, b = (float(v) for v in span_s)
    except (TypeError, ValueError):
        raise InputError(f"{what} {span_s!r}: give START END in seconds, e.g. 0.9 1.45") from None
    if not (math.isfinite(a) and math.isfinite(b) and 0.0 <= a < b):
        raise InputError(f"{what} {a:g} {b:g}: need 0 <= START < END (s of the recording)")
    return a, b


def _span_frames(name, span, frames: int, sr: float) -> tuple[int, int]:
    """The first frame and the frame count of ``span`` (s) in a side of ``frames`` at ``sr``."""
    a, b = span
    dur = frames / sr
    if b > dur + 0.5 / sr:
        raise InputError(f"{name}: --span {a:g} {b:g}: the recording is {dur:.3f} s long; the span must lie "
                         f"within 0-{dur:.3f} s")  # fmt: skip
    i0, i1 = round(a * sr), min(frames, round(b * sr))
    if i1 - i0 < 0.05 * sr:
        raise InputError(f"{name}: --span {a:g} {b:g}: {(i1 - i0) / sr * 1e3:.0f} ms; compare needs at least 50 ms")
    return i0, i1 - i0


def _cut(name, x, sr: float, span) -> tuple[np.ndarray, float, str, float]:
    """(samples, rate, name, start s) of the ``span`` (start, end; None: the whole) of ``x``."""
    if span is None:
        return x, sr, str(name), 0.0
    i0, n = _span_frames(name, span, len(x), sr)
    return np.asarray(x)[i0:i0 + n], sr, str(name), i0 / sr


def read_audio(path, span_s=None) -> tuple[np.ndarray, float, str]:
    """(mono samples, rate, name) from a WAV/FLAC/... file or a ``synth run`` output folder; a
    side outside the rates, channels and lengths of :func:`_check_size` is refused from its
    header, before it is read.  ``span_s`` (start, end) reads only that stretch of a file (its
    size checked, not the file's: a long corpus recording may be compared a piece at a time); its
    first sample is at round(start x rate) (:func:`read_span` also gives where it starts)."""
    return read_span(path, span_s)[:3]


def read_span(path, span_s=None) -> tuple[np.ndarray, float, str, float]:
    """:func:`read_audio`, and the time (s) of the first sample read on the file's axis."""
    import soundfile as sf

    span = check_span(span_s)
    p = Path(path)
    if p.is_dir():
        if (p / "signals.npz").exists():
            return _cut(p, *_read_run_signals(p), span)
        if (p / "audio.wav").exists():
            p = p / "audio.wav"
        else:
            raise InputError(f"{path}: a folder without signals.npz or audio.wav is not a synth run output")
    if not p.exists():
        raise InputError(f"{p}: no such file")
    _regular(p, "recording")
    i0 = 0
    try:
        with sf.SoundFile(str(p)) as f:
            frames, sr0 = int(f.frames), float(f.samplerate)
            if span is None:
                _check_size(p, frames, sr0, int(f.channels))
                x = f.read(dtype="float64", always_2d=True)
            else:
                i0, n = _span_frames(p, span, frames, sr0)
                _check_size(p, n, sr0, int(f.channels))
                f.seek(i0)
                x = f.read(n, dtype="float64", always_2d=True)
            sr = f.samplerate
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001 -- libsndfile refuses the file
        raise InputError(f"{p}: not a readable audio file ({' '.join(str(exc).split())[:120]})") from None
    if x.shape[0] < 0.05 * sr:
        raise InputError(f"{p}: too short to compare ({x.shape[0]} samples, need at least 50 ms)")
    x = x.mean(axis=1)
    if not np.all(np.isfinite(x)):
        raise InputError(f"{p}: contains NaN or Inf samples")
    if np.max(np.abs(x)) == 0:
        raise InputError(f"{p}: is silent (all samples zero){' in the span' if span else ''}")
    return x, float(sr), str(p), i0 / float(sr)


def analyse(x, sr_Hz, name="", *, time_step_s=TIME_STEP_S, pitch_floor_Hz=PITCH_FLOOR_HZ,
            pitch_ceiling_Hz=PITCH_CEILING_HZ, merge_gap_s=MERGE_GAP_S, min_voiced_s=MIN_VOICED_S,
            t0_s: float = 0.0) -> Side:
    """Praat pitch (autocorrelation) and intensity, voiced intervals, the stops' acoustic VOTs
    (:func:`synth.measures.vot.acoustic_vot`, with the same time step and pitch range; none below
    its MIN_SAMPLE_RATE_HZ, where no burst band fits) and the long-term spectrum.  ``t0_s``: where
    ``x`` starts on its file's axis (a span's start); every time of the Side is on that axis."""
    import parselmouth

    snd = parselmouth.Sound(np.asarray(x, dtype=np.float64), sampling_frequency=float(sr_Hz))
    pitch = snd.to_pitch_ac(time_step=time_step_s, pitch_floor=pitch_floor_Hz, pitch_ceiling=pitch_ceiling_Hz)
    t = np.asarray(pitch.xs())
    f0 = np.nan_to_num(pitch.selected_array["frequency"])
    if snd.duration > 6.4 / pitch_floor_Hz:
        inten = snd.to_intensity(minimum_pitch=pitch_floor_Hz, time_step=time_step_s)
        ti, di = np.asarray(inten.xs()), np.asarray(inten.values[0])
    else:
        ti, di = np.zeros(0), np.zeros(0)
    intervals = voiced_runs(t, f0 > 0, merge_gap_s, min_voiced_s, time_step_s)
    nper = int(min(2048, 2 ** math.floor(math.log2(max(64, len(x) // 4)))))
    f, pxx = sps.welch(x, fs=sr_Hz, nperseg=nper)
    ltas = 10 * np.log10(pxx + 1e-30)
    pitch_range = {"pitch_floor_Hz": pitch_floor_Hz, "pitch_ceiling_Hz": pitch_ceiling_Hz}
    vots = vot.acoustic_vot(x, sr_Hz, time_step_s=time_step_s, **pitch_range) if sr_Hz >= vot.MIN_SAMPLE_RATE_HZ else []
    t0 = float(t0_s)
    if t0:
        t, ti = t + t0, ti + t0
        intervals = [(a + t0, b + t0) for a, b in intervals]
        vots = [(a + t0, b + t0) for a, b in vots]
    return Side(name, np.asarray(x, dtype=np.float64), float(sr_Hz), t, f0, ti, di, intervals, f, ltas, vots, t0)


def _envelope(x, sr):
    env = np.abs(sps.hilbert(x - np.mean(x)))
    sos = sps.butter(2, 30.0, fs=sr, output="sos")
    env = sps.sosfiltfilt(sos, env)
    n = int(round(len(env) * ENVELOPE_RATE_HZ / sr))
    env = np.interp(np.arange(n) / ENVELOPE_RATE_HZ, np.arange(len(env)) / sr, env)
    env = env - env.mean()
    s = env.std()
    return env / s if s > 0 else env


def envelope_lag(sim: np.ndarray, sr_sim: float, rec: np.ndarray, sr_rec: float) -> float:
    """Lag (s) with recorded(t) ~ simulated(t - lag), from the envelope cross-correlation."""
    a, b = _envelope(sim, sr_sim), _envelope(rec, sr_rec)
    c = sps.correlate(b, a, mode="full", method="fft")
    k = int(np.argmax(c))
    frac = 0.0
    if 0 < k < c.size - 1:
        y0, y1, y2 = c[k - 1], c[k], c[k + 1]
        den = y0 - 2 * y1 + y2
        frac = 0.5 * (y0 - y2) / den if den != 0 else 0.0
    return ((k - (a.size - 1)) + frac) / ENVELOPE_RATE_HZ


def _ratio(s: float, sr: float) -> tuple[int, int]:
    """(up, down) of the polyphase resampling from rate ``s`` to ``sr``."""
    from fractions import Fraction

    q = Fraction(sr / s).limit_denominator(1000)
    return q.numerator, q.denominator


def _resampled_length(n: int, s: float, sr: float) -> int:
    """The length :func:`common_rate` gives ``n`` samples at rate ``s`` brought to ``sr``."""
    up, down = _ratio(s, sr)
    return -(-n * up // down)


def common_rate(sim: Side, rec: Side):
    """Both signals at the lower of the two rates."""
    sr = min(sim.sr_Hz, rec.sr_Hz)

    def to(side):
        return side.x if side.sr_Hz == sr else sps.resample_poly(side.x, *_ratio(side.sr_Hz, sr))

    return to(sim), to(rec), sr


#: the frame hop of the warping's band energies (s)
DTW_HOP_S = 0.01
#: the Sakoe-Chiba band of the warping (Sakoe & Chiba 1978): frame i of the simulated side is
#: matched only to frames j of the recorded side with |i - j| <= the band's radius, which is the
#: two sides' difference in frames plus this fraction of the longer side ...
DTW_BAND_FRACTION = 0.1
#: ... but at least this many frames (1 s at DTW_HOP_S)
DTW_BAND_MIN_FRAMES = 100
#: the most cells (frame pairs) the band may hold: one byte each is kept for the path, so this
#: bounds that memory (100 MB).  Two sides within MAX_COMPARE_S need at most 69 million (two
#: 2-minute sides: 29 million); the bound holds for the arrays the Python API is given, whose
#: longer pairs are refused (two equal sides of more than about 15 000 frames, 2.5 minutes)
MAX_DTW_CELLS = 100_000_000


def _band_frames(x, sr, hop_s=DTW_HOP_S, n_bands=24):
    f, t, Z = sps.stft(x, fs=sr, nperseg=int(0.025 * sr), noverlap=int(0.025 * sr) - int(hop_s * sr))
    P = np.abs(Z) ** 2
    edges = np.geomspace(100, 0.45 * sr, n_bands + 1)
    bands = np.stack([P[(f >= lo) & (f < hi)].sum(axis=0) for lo, hi in zip(edges[:-1], edges[1:])])
    B = np.log10(bands + 1e-12)
    return t, (B - B.mean(axis=0)) / (B.std(axis=0) + 1e-9)


def dtw_band_radius(n: int, m: int) -> int:
    """The Sakoe-Chiba radius (frames) for sides of ``n`` and ``m`` frames: |n - m| plus
    DTW_BAND_FRACTION of the longer, at least DTW_BAND_MIN_FRAMES."""
    return abs(n - m) + max(DTW_BAND_MIN_FRAMES, math.ceil(DTW_BAND_FRACTION * max(n, m)))


def dtw_frames(n_samples: int, sr: float) -> int:
    """How many frames :func:`_band_frames` makes of ``n_samples`` at ``sr`` (scipy's STFT: the
    signal padded by half a window at each end, then to a whole number of hops)."""
    win, hop = int(0.025 * sr), int(DTW_HOP_S * sr)
    n = n_samples + 2 * (win // 2)
    n += (-(n - win) % hop) % win
    return (n - win) // hop + 1


def check_warp(n: int, m: int) -> int:
    """The band's radius for sides of ``n`` and ``m`` frames, or an InputError if its band would
    hold more than MAX_DTW_CELLS cells."""
    radius = dtw_band_radius(n, m)
    cells = dtw_band_cells(n, m, radius)
    if cells > MAX_DTW_CELLS:
        raise InputError(f"--warp: the simulated and recorded sides are {n} and {m} frames of {DTW_HOP_S * 1e3:g} ms "
                         f"({n * DTW_HOP_S:.0f} s and {m * DTW_HOP_S:.0f} s): their band of {radius} frames holds "
                         f"{cells} cells, over the limit of {MAX_DTW_CELLS} (MAX_DTW_CELLS); compare shorter "
                         f"pieces, or without --warp")  # fmt: skip
    return radius


def dtw_band_cells(n: int, m: int, radius: int) -> int:
    """How many cells (i, j), 1 <= i <= n, 1 <= j <= m, |i - j| <= radius, the band holds."""
    i = np.arange(1, n + 1, dtype=np.int64)
    return int(np.sum(np.minimum(m, i + radius) - np.maximum(1, i - radius) + 1))


@njit(cache=True)
def _dtw_banded(A, B, radius, steps):
    """The accumulated cost D[i, j] = cost(i, j) + min(D[i-1, j], D[i, j-1], D[i-1, j-1]) over the
    band |i - j| <= radius (D[0, 0] = 0; outside the band, and elsewhere on row and column 0,
    infinite), cost(i, j) the Euclidean distance of frame i of A and frame j of B (rows of
    frames; the features summed in order, as numpy sums them over an axis).  Two rows of D are kept; ``steps[i - 1, j - lo_i]``
    gets the step into (i, j): 0 from (i-1, j-1), 1 from (i-1, j), 2 from (i, j-1), the first of
    the least (np.argmin's choice).  Returns D[n, m]."""
    n, d = A.shape
    m = B.shape[0]
    prev = np.full(m + 1, np.inf)
    cur = np.full(m + 1, np.inf)
    prev[0] = 0.0
    for i in range(1, n + 1):
        lo = max(1, i - radius)
        hi = min(m, i + radius)
        for j in range(lo - 1, min(m, hi + 1) + 1):  # the cells this row and the next may read
            cur[j] = np.inf
        for j in range(lo, hi + 1):
            s = 0.0
            for k in range(d):
                t = A[i - 1, k] - B[j - 1, k]
                s += t * t
            best, step = prev[j - 1], 0  # diagonal, up, left: the first of the least
            if prev[j] < best:
                best, step = prev[j], 1
            if cur[j - 1] < best:
                best, step = cur[j - 1], 2
            cur[j] = math.sqrt(s) + best
            steps[i - 1, j - lo] = step
        prev, cur = cur, prev
    return prev[m]


def dtw_path(sim_x, rec_x, sr):
    """Dynamic-time-warping path (simulated time, recorded time) over log band energies, within
    the Sakoe-Chiba band of :func:`dtw_band_radius`.  Where the unconstrained path keeps inside
    the band this is that path exactly; a pair whose band would hold more than MAX_DTW_CELLS
    cells is refused (an InputError)."""
    ta, A = _band_frames(sim_x, sr)
    tb, B = _band_frames(rec_x, sr)
    n, m = A.shape[1], B.shape[1]
    radius = check_warp(n, m)
    steps = np.empty((n, min(m, 2 * radius + 1)), dtype=np.int8)
    _dtw_banded(np.ascontiguousarray(A.T), np.ascontiguousarray(B.T), radius, steps)
    i, j, path = n, m, []
    while i > 0 and j > 0:
        path.append((ta[i - 1], tb[j - 1]))
        k = steps[i - 1, j - max(1, i - radius)]
        i, j = (i - 1, j - 1) if k == 0 else (i - 1, j) if k == 1 else (i, j - 1)
    return np.array(path[::-1])


def _pair(sim_iv, rec_iv, to_rec):
    """Pair intervals one to one by overlap, simulated mapped onto the recorded time axis."""
    mapped = [(to_rec(a), to_rec(b)) for a, b in sim_iv]
    pairs, used = [], set()
    for j, (c, d) in enumerate(rec_iv):
        best, bi = 0.0, None
        for i, (a, b) in enumerate(mapped):
            ov = min(b, d) - max(a, c)
            if i not in used and ov > best:
                best, bi = ov, i
        if bi is not None:
            used.add(bi)
            pairs.append((bi, j))
    return sorted(pairs), mapped


def compare_sides(sim: Side, rec: Side, *, warp: bool = False, lag_s: float | None = None) -> dict:
    """All the measures of the comparison (see the module docstring)."""
    xs, xr, sr = common_rate(sim, rec)
    lag = envelope_lag(xs, sr, xr, sr) + rec.t0_s - sim.t0_s if lag_s is None else float(lag_s)
    path = dtw_path(xs, xr, sr) + np.array([sim.t0_s, rec.t0_s]) if warp else None

    def to_rec(t):
        return float(t + lag if path is None else np.interp(t, path[:, 0], path[:, 1]))

    def to_sim(t):
        return np.asarray(t) - lag if path is None else np.interp(t, path[:, 1], path[:, 0])

    pairs, mapped = _pair(sim.voiced_intervals_s, rec.voiced_intervals_s, to_rec)
    onset_d = [mapped[i][0] - rec.voiced_intervals_s[j][0] for i, j in pairs]
    offset_d = [mapped[i][1] - rec.voiced_intervals_s[j][1] for i, j in pairs]
    # frame-by-frame on the recorded axis, where both signals exist
    tr = rec.frame_t_s
    ts = to_sim(tr)
    inside = (ts >= sim.frame_t_s[0]) & (ts <= sim.frame_t_s[-1])
    v_rec = rec.voiced_at(tr[inside])
    v_sim = sim.voiced_at(ts[inside])
    agreement = float(np.mean(v_rec == v_sim)) if inside.any() else float("nan")
    f_rec = rec.f0_Hz[inside]
    f_sim = np.interp(ts[inside], sim.frame_t_s, sim.f0_Hz)
    f_sim_voiced = np.interp(ts[inside], sim.frame_t_s, (sim.f0_Hz > 0).astype(float)) > 0.999
    both = (f_rec > 0) & f_sim_voiced & (f_sim > 0)
    cents = 1200 * np.log2(f_sim[both] / f_rec[both]) if both.any() else np.zeros(0)
    icorr = float("nan")
    if rec.intensity_t_s.size and sim.intensity_t_s.size:
        si = to_sim(rec.intensity_t_s)
        ok = (si >= sim.intensity_t_s[0]) & (si <= sim.intensity_t_s[-1])
        a, b = np.interp(si[ok], sim.intensity_t_s, sim.intensity_dB), rec.intensity_dB[ok]
        if ok.sum() > 2 and a.std() > 0 and b.std() > 0:
            icorr = float(np.corrcoef(a, b)[0, 1])
    # long-term spectral envelopes at the common rate, each level-normalised
    fmax = 0.8 * sr / 2
    f = np.linspace(100.0, fmax, 200)

    def env(side):
        e = np.interp(f, side.ltas_f_Hz, side.ltas_dB)
        e = np.convolve(e, np.ones(9) / 9, mode="same")  # smooth the harmonics away: the envelope
        return e - e.mean()

    lsd = float(np.sqrt(np.mean((env(sim) - env(rec)) ** 2)))
    out = {
        "lag_s": lag,
        "alignment": "dtw" if warp else "lag",
        "common_sample_rate_Hz": sr,
        "simulated": sim.summary(),
        "recorded": rec.summary(),
        "pairs": [[i, j] for i, j in pairs],
        "onset_differences_s": onset_d,
        "offset_differences_s": offset_d,
        "f0_rmse_cents": float(np.sqrt(np.mean(cents**2))) if cents.size else None,
        "f0_frames_compared": int(cents.size),
        "intensity_correlation": icorr,
        "log_spectral_distance_dB": lsd,
        "voicing_agreement": agreement,
    }
    out["durations_s"] = speech_durations(sim, rec)
    out["warnings"] = []
    if path is not None:
        out["dtw_path_s"] = path[:: max(1, len(path) // 500)].round(4).tolist()
        d = out["durations_s"]
        r = d["ratio"]
        if r is not None and not 1.0 / DURATION_WARN_RATIO <= r <= DURATION_WARN_RATIO:
            out["warnings"].append(
                f"the simulated speech lasts {r:.2f} times the recorded ({d['simulated']:.2f} s against "
                f"{d['recorded']:.2f} s, {d['measured']}): --warp aligns them anyway, so its onset and offset "
                f"differences hide the mismatch; compare without --warp, or make the run's timing match")  # fmt: skip
    return out


#: under --warp, a warning when the sides' speech durations differ by more than this factor
DURATION_WARN_RATIO = 1.5


def speech_durations(sim: Side, rec: Side) -> dict:
    """Each side's speech duration (s) from its first voiced onset to its last voiced offset
    (the whole signals where a side has no voiced interval), and simulated / recorded."""
    if sim.voiced_intervals_s and rec.voiced_intervals_s:
        ds = sim.voiced_intervals_s[-1][1] - sim.voiced_intervals_s[0][0]
        dr = rec.voiced_intervals_s[-1][1] - rec.voiced_intervals_s[0][0]
        how = "first voiced onset to last voiced offset"
    else:
        ds, dr, how = sim.duration_s, rec.duration_s, "the whole signals (a side has no voiced interval)"
    return {"simulated": float(ds), "recorded": float(dr), "ratio": float(ds / dr) if dr > 0 else None,
            "measured": how}


def compare(simulated, recorded, *, warp: bool = False, return_sides: bool = False, span_s=None, labels=None,
            labels_tier: str | None = None, **analysis_options) -> dict:
    """Compare two signals (paths, or (samples, rate) tuples); returns the measures as a dict
    (with ``return_sides``, also the two analysed :class:`Side` objects under ``"_sides"``).

    ``span_s`` (start, end): the recording's stretch to compare (seconds of the recording; every
    recorded time stays on the recording's own axis).  ``labels``: the recording's labels, a
    TextGrid or a .lab file (:func:`read_labels`; ``labels_tier`` picks a TextGrid's tier) or a
    :class:`Labels`: the recorded side's voiced intervals are then the labels' (runs of vowels
    and sonorants of a phone tier, or the words; Praat's are kept as
    ``recorded.praat_voiced_intervals_s``), and with a phone tier its VOTs are those of the
    labelled stops (:func:`synth.measures.vot.labelled_vots`), every one reported in
    compare.json's "labelled_stops" with its status (found, no burst found, no voicing found)."""

    def read(s, label, span=None):
        return _cut(label, s[0], float(s[1]), check_span(span)) if isinstance(s, tuple) else read_span(s, span)

    lab = labels if isinstance(labels, Labels) or labels is None else read_labels(labels, labels_tier)
    (xs, srs, ns, _), (xr, srr, nr, t0) = read(simulated, "simulated"), read(recorded, "recorded", span_s)
    if warp:  # a band too large is refused before the analyses (the frames at the common rate)
        sr = min(srs, srr)
        check_warp(*(dtw_frames(_resampled_length(len(x), s, sr), sr) for x, s in ((xs, srs), (xr, srr))))
    sim, rec = analyse(xs, srs, ns, **analysis_options), analyse(xr, srr, nr, t0_s=t0, **analysis_options)
    stops = None
    if lab is not None:
        lab = lab.within(rec.t0_s, rec.end_s)
        praat = rec.voiced_intervals_s
        rec.voiced_intervals_s = [(a, b) for a, b in lab.voiced_s]
        if lab.stops_s:
            kw = {k: analysis_options[k] for k in ("time_step_s", "pitch_floor_Hz", "pitch_ceiling_Hz")
                  if k in analysis_options}  # fmt: skip
            found = []
            if rec.sr_Hz >= vot.MIN_SAMPLE_RATE_HZ:  # else no burst band fits: every stop NO_BURST
                found = vot.labelled_vots(rec.x, rec.sr_Hz, [(a - t0, b - t0) for a, b in lab.stops_s], **kw)
            stops = [_shifted(v, t0) for v in found] or [vot.StopVot(a, b, vot.NO_BURST) for a, b in lab.stops_s]
            rec.vot_intervals_s = [(v.release_s, v.voicing_onset_s) for v in stops if v.status == "found"]
    res = compare_sides(sim, rec, warp=warp)
    if lab is not None:
        res["recorded"]["praat_voiced_intervals_s"] = [[round(a, 5), round(b, 5)] for a, b in praat]
        res["recorded"]["labels"] = {"file": lab.path, "tier": lab.tier, "kind": lab.kind,
                                     "intervals": len(lab.intervals), "stops": len(lab.stops_s),
                                     "voiced_from": ("runs of vowels and sonorants" if lab.kind == "phones"
                                                     else "the words"),
                                     "vot_from": "the labelled stops" if stops is not None else
                                     "the acoustic detector (no stop labelled)"}  # fmt: skip
    if stops is not None:
        res["labelled_stops"] = summarise_stops(stops)
    if return_sides:
        res["_sides"] = (sim, rec)
    return res


def _shifted(v, t0: float):
    """A labelled_vots StopVot moved by ``t0`` (s) onto the file's axis."""
    import dataclasses

    def sh(t):
        return (None if t is None else t + t0)
    return dataclasses.replace(v, start_s=v.start_s + t0, end_s=v.end_s + t0, release_s=sh(v.release_s),
                               voicing_onset_s=sh(v.voicing_onset_s))  # fmt: skip


def summarise_stops(stops) -> dict:
    """compare.json's "labelled_stops": how many, how many found, and every stop with its
    status (found, no burst found, no voicing found), release, voicing onset and VOT."""
    return {"total": len(stops), "found": sum(v.status == vot.FOUND for v in stops),
            "no_burst_found": [[round(v.start_s, 5), round(v.end_s, 5)] for v in stops if v.status == vot.NO_BURST],
            "no_voicing_found": [[round(v.start_s, 5), round(v.end_s, 5)] for v in stops
                                 if v.status == vot.NO_VOICING],
            "stops": [v.as_dict() for v in stops]}  # fmt: skip


def textgrid(side: Side, tier: str = "voicing") -> str:
    """A Praat TextGrid (long text format) with one interval tier: "V" where voiced."""
    from corpora.textgrid import tiled

    xmin, xmax = side.t0_s, side.end_s
    ivs = tiled([(a, b, "V") for a, b in side.voiced_intervals_s], xmin, xmax)
    x0 = "0" if xmin == 0 else repr(xmin)
    lines = ['File type = "ooTextFile"', 'Object class = "TextGrid"', "", f"xmin = {x0}", f"xmax = {xmax!r}",
             "tiers? <exists>", "size = 1", "item []:", "    item [1]:", '        class = "IntervalTier"',
             f'        name = "{tier}"', f"        xmin = {x0}", f"        xmax = {xmax!r}",
             f"        intervals: size = {len(ivs)}"]  # fmt: skip
    for k, (a, b, text) in enumerate(ivs, 1):
        lines += [f"        intervals [{k}]:", f"            xmin = {a!r}", f"            xmax = {b!r}",
                  f'            text = "{text}"']  # fmt: skip
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------------------------
# the recording's own labels (--recorded-labels): a TextGrid tier or a .lab file
# ----------------------------------------------------------------------------------------------
#: the largest label file read (bytes): an hour of phones in the HTS full-context format is some 30 MB
MAX_LABEL_BYTES = 64 * 1024 * 1024
#: the most labelled intervals taken (about 10 hours of phones)
MAX_LABELS = 500_000
#: the tier names taken for phones and for words, in that order of preference (any case)
PHONE_TIERS = ("phones", "phone", "phons", "phon", "segments", "segment")
WORD_TIERS = ("words", "word")
#: sonorant consonants (voiced throughout, so part of the labels' voiced stretches with the vowels):
#: ARPAbet (any case), IPA and SAMPA
SONORANTS = frozenset(
    "M N NG L R W Y EL EM EN ENG NX DX m n ŋ ɲ ɳ ɴ ɱ l ɫ ɭ ʎ ʟ ɹ ɻ r ɾ ɽ ʀ w j ʋ ɰ ɥ J 4 r\\ l` n` J\\".split()
)
#: vowels of SAMPA (X-SAMPA) that the phone table (synth.scenario.phones) does not know
SAMPA_VOWELS = frozenset(
    "@ V A { E I U O Q 3 6 a e i o u y 2 9 & eI aI OI @U aU oU I@ e@ U@ i: u: A: O: 3: Y } 1 7 8 M".split()
)
#: IPA vowel letters: a label made of these (and diacritics) is a vowel; in ASCII, of at most two
IPA_VOWELS = frozenset("aeiouyɑæɐɒəɛɜɞɤɨɪɵøœɶʉʊʌʏɚɝɘɯ")
#: IPA diacritics (aspirated, ejective, palatalised, labialised, velarised, pharyngealised, dental, apical,
#: laminal, voiceless, voiced, nasalised, unreleased, syllabic, non-syllabic), stress and length marks and tie
#: bars, stripped before a label is classed
IPA_MARKS = dict.fromkeys(map(ord, "\u02b0\u02bc\u02b2\u02b7\u02e0\u02e4\u032a\u033a\u033b\u0325\u032c\u0303\u031a"
                                    "\u0329\u032f\u02c8\u02cc\u02d0\u02d1\u0361\u035c"))
#: stop letters: one of these, or (ARPAbet, upper case) a cluster of them such as PT, is a stop
STOP_LETTERS = frozenset("p b t d k g q ɢ c ɟ ɡ P B T D K G".split())
#: a phone of the HTS full-context format (CMU ARCTIC's .lab files): "x^sil-hh+iy=t@1_2/A:..."
_HTS = re.compile(r"^[^\^]*\^[^-]*-([^+]+)\+")


@dataclass(frozen=True)
class Labels:
    """A tier of the recording's labels: ``kind`` "phones" or "words", the tier's name (the file's
    stem for a .lab), the labelled intervals [(start_s, end_s, label)] in time order (silences
    and pauses left out), and what it gives: ``voiced_s`` (the voiced stretches: runs of vowels
    and sonorants for phones, the words for words, gaps up to MERGE_GAP_S closed) and
    ``stops_s`` (the stops' intervals, phones only)."""

    path: str
    tier: str
    kind: str
    intervals: tuple
    voiced_s: tuple
    stops_s: tuple

    def within(self, a_s: float, b_s: float) -> Labels:
        """The labels inside [a_s, b_s] (a span of the recording): intervals and voiced stretches
        cut to it, stops wholly inside it."""
        def cut(ivs):
            return tuple((max(a, a_s), min(b, b_s), *rest) for a, b, *rest in ivs if b > a_s and a < b_s)

        return Labels(self.path, self.tier, self.kind, cut(self.intervals), cut(self.voiced_s),
                      tuple((a, b) for a, b in self.stops_s if a >= a_s and b <= b_s))  # fmt: skip


def phone_class(label: str) -> str:
    """"vowel", "sonorant", "stop", "silence" or "other" for a phone label: ARPAbet (stress
    digits stripped, any case), IPA (diacritics, stress and length marks stripped) or SAMPA; the
    vowels and stops of synth.scenario.phones's table first."""
    raw = label.strip()
    if raw.lower() in phonetable.SILENCE or raw in ("#", "<p:>", "_", "sil", "SIL", "pau", "sp", "spn"):
        return "silence"
    hit = phonetable.lookup(raw)
    if hit is not None and hit[0] in (phonetable.VOWEL, phonetable.STOP):
        return "vowel" if hit[0] == phonetable.VOWEL else "stop"
    s = phonetable.normalised(raw)
    bare = s.translate(IPA_MARKS)
    if bare in SAMPA_VOWELS or (bare and all(c in IPA_VOWELS for c in bare) and (len(bare) <= 2 or not bare.isascii())):
        return "vowel"  # (an ASCII word of vowel letters, "you", is no vowel)
    if s.upper() in SONORANTS or bare in SONORANTS:
        return "sonorant"
    if bare in STOP_LETTERS or (bare.isascii() and bare.isupper() and 1 < len(bare) <= 3
                                and all(c in "PBTDKG" for c in bare)):  # fmt: skip
        return "stop"
    return "other"  # /h/, the glottal stop, fricatives, affricates, unknown labels


def _runs_of(intervals, merge_gap_s=MERGE_GAP_S) -> tuple:
    return tuple((float(a), float(b)) for a, b in merged_runs(intervals, merge_gap_s))


def _labels_from(path, tier_name: str, intervals, kind: str | None) -> Labels:
    """Labels from (start, end, text) intervals: silences dropped, the kind decided (phones when
    at least half the other labels are phones the classes know), the voiced stretches and the
    stops."""
    ivs = sorted((float(a), float(b), str(t)) for a, b, t in intervals if b > a and str(t).strip() and
                 str(t).strip().lower() not in phonetable.SILENCE and phone_class(str(t)) != "silence")  # fmt: skip
    classes = [phone_class(t) for _, _, t in ivs]
    if kind is None:
        known = sum(c != "other" for c in classes)
        kind = "phones" if ivs and known >= 0.5 * len(ivs) else "words"
    if kind == "phones":
        voiced = _runs_of([(a, b) for (a, b, _), c in zip(ivs, classes) if c in ("vowel", "sonorant")])
        stops = tuple((a, b) for (a, b, _), c in zip(ivs, classes) if c == "stop")
    else:
        voiced, stops = _runs_of([(a, b) for a, b, _ in ivs]), ()
    return Labels(str(path), tier_name, kind, tuple(ivs), voiced, stops)


def read_labels(path, tier: str | None = None) -> Labels:
    """The recording's labels (``--recorded-labels``): a Praat TextGrid (corpora.read_textgrid: the
    tier called ``tier``, else one called phones/phone/phons/segments, else words/word, else the
    only interval tier) or a .lab file (:func:`read_lab`).  Every problem is an InputError of one
    line naming the file."""
    import corpora

    p = Path(path)
    name = shown(p)
    if p.suffix.lower() == ".lab":
        if tier is not None:
            raise InputError(f"{name}: a .lab file has one tier; --recorded-tier goes with a TextGrid")
        return _labels_from(p, p.stem, read_lab(p), None)
    if p.suffix.lower() != ".textgrid":
        raise InputError(f"{name}: labels must be a Praat .TextGrid or a .lab file")
    try:
        grid = corpora.read_textgrid(p)
    except corpora.ParameterError as exc:
        raise InputError(str(exc)) from None
    tiers = [t for t in grid.tiers if isinstance(t, corpora.IntervalTier)]
    listed = ", ".join(repr(t.name) for t in grid.tiers) or "none"
    if tier is not None:  # the tier of that name, else of that name in another case
        chosen = min((t for t in grid.tiers if t.name.lower() == tier.lower()), key=lambda t: t.name != tier,
                     default=None)  # fmt: skip
        if chosen is None:
            raise InputError(f"{name}: no tier named {tier!r}; its tiers: {listed}")
        if not isinstance(chosen, corpora.IntervalTier):
            raise InputError(f"{name}: tier {tier!r} is a point tier; labels need an interval tier")
    else:  # the first tier named for phones, else for words, else the only interval tier
        named = [t for names in (PHONE_TIERS, WORD_TIERS) for t in tiers if t.name.lower() in names]
        if not named and len(tiers) != 1:
            raise InputError(f"{name}: {len(tiers)} interval tiers and none named phones or words (its tiers: "
                             f"{listed}); choose one with --recorded-tier")  # fmt: skip
        chosen = (named or tiers)[0]
    kind = "phones" if chosen.name.lower() in PHONE_TIERS else "words" if chosen.name.lower() in WORD_TIERS else None
    if len(chosen.intervals) > MAX_LABELS:
        raise InputError(f"{name}: tier {chosen.name!r} has {len(chosen.intervals)} intervals, over the limit of "
                         f"{MAX_LABELS} (MAX_LABELS)")  # fmt: skip
    return _labels_from(p, chosen.name, chosen.intervals, kind)


def read_lab(path) -> list:
    """The intervals [(start_s, end_s, label)] of a .lab file: a line per interval, ``start end
    label`` separated by blanks or tabs (the label may hold blanks; ``#`` lines and blank lines
    skipped).  Times are seconds (Audacity's and WaveSurfer's label files), or, when every time
    on every line is a whole number, HTK's units of 100 ns (HTK, HTS, CMU ARCTIC).  An HTS
    full-context label ("x^sil-hh+iy=t@1_2/A:...") stands for its phone ("hh").  Read through
    corpora.files (a regular file of at most MAX_LABEL_BYTES); errors are one line naming the
    file and the line."""
    import corpora.files

    name = shown(path)
    try:
        raw = corpora.files.read_capped(path, max_bytes=MAX_LABEL_BYTES, what="label file")
    except corpora.ParameterError as exc:
        raise InputError(str(exc)) from None
    except ValueError:
        raise InputError(f"{name}: cannot read the label file (a NUL byte in its name)") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InputError(f"{name}: a .lab file must be UTF-8 text") from None
    if "\0" in text:
        raise InputError(f"{name}: holds NUL bytes (binary content); a .lab file is text")
    rows, whole = [], True
    for n, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.split(None, 2)
        if len(parts) < 3:
            raise InputError(f"{name}, line {n}: {s[:60]!r}: expected 'start end label'")
        try:
            a, b = float(parts[0]), float(parts[1])
        except ValueError:
            raise InputError(f"{name}, line {n}: {s[:60]!r}: the start and end must be numbers") from None
        if not (math.isfinite(a) and math.isfinite(b) and 0 <= a <= b):
            raise InputError(f"{name}, line {n}: {parts[0]} {parts[1]}: need 0 <= start <= end")
        whole = whole and all(x.isdigit() for x in parts[:2])
        label = parts[2].strip()
        m = _HTS.match(label)
        rows.append((a, b, m[1] if m else label))
        if len(rows) > MAX_LABELS:
            raise InputError(f"{name}: more than {MAX_LABELS} labels (MAX_LABELS)")
    if not rows:
        raise InputError(f"{name}: no labels (expected lines of 'start end label')")
    units = 1e7 if whole else 1.0  # (a division: 1000000 / 1e7 is 0.1 exactly, 1000000 * 1e-7 is not)
    return [(a / units, b / units, t) for a, b, t in rows]


# ----------------------------------------------------------------------------------------------
# a batch: a folder of simulations against a folder of recordings
# ----------------------------------------------------------------------------------------------
#: the audio files a batch takes from its folders (what libsndfile reads), by extension
AUDIO_SUFFIXES = (".wav", ".flac", ".ogg", ".oga", ".opus", ".aif", ".aiff", ".aifc", ".au", ".caf", ".w64", ".mp3")
#: the most entries a batch lists in a folder, and the most pairs it compares
MAX_BATCH_ENTRIES = 100_000
MAX_BATCH_PAIRS = 10_000
#: the columns of a batch's compare.csv (the measures of compare.json; times in s)
BATCH_COLUMNS = ("stem", "simulated", "recorded", "labels", "status", "lag_s", "alignment", "simulated_voiced",
                 "recorded_voiced", "pairs", "mean_abs_onset_difference_s", "mean_abs_offset_difference_s",
                 "f0_rmse_cents", "f0_frames_compared", "intensity_correlation", "log_spectral_distance_dB",
                 "voicing_agreement", "simulated_speech_s", "recorded_speech_s", "duration_ratio",
                 "labelled_stops", "stops_found", "stops_no_burst_found", "stops_no_voicing_found", "warnings")  # fmt: skip


def _listing(folder: Path, what: str) -> list:
    import os

    if not folder.is_dir():
        raise InputError(f"{shown(folder)}: --batch takes folders: the {what} is not a folder")
    try:
        with os.scandir(folder) as it:
            out = [Path(entry.path) for entry in itertools.islice(it, MAX_BATCH_ENTRIES + 1)]
    except OSError as exc:
        raise InputError(f"{shown(folder)}: cannot list the {what} ({exc.strerror or exc})") from None
    if len(out) > MAX_BATCH_ENTRIES:
        raise InputError(f"{shown(folder)}: more than {MAX_BATCH_ENTRIES} entries (MAX_BATCH_ENTRIES)")
    return sorted(out)


def batch_pairs(sim_folder, rec_folder) -> list:
    """[(stem, simulated path or None, recorded path or None, labels path or None)] by stem, in
    stem order: SIM_FOLDER's ``synth run`` folders (by name) and audio files (by stem), against
    REC_FOLDER's audio files (by stem), each recording's labels ``STEM.TextGrid`` or ``STEM.lab``
    beside it where there is one."""
    sims, recs, labs = {}, {}, {}
    for p in _listing(Path(sim_folder), "simulated side"):
        if p.is_dir() and ((p / "signals.npz").exists() or (p / "audio.wav").exists()):
            sims.setdefault(p.name, p)
        elif p.is_file() and p.suffix.lower() in AUDIO_SUFFIXES:
            sims.setdefault(p.stem, p)
    for p in _listing(Path(rec_folder), "recorded side"):
        if not p.is_file():
            continue
        if p.suffix.lower() in AUDIO_SUFFIXES:
            recs.setdefault(p.stem, p)
        elif p.suffix.lower() in (".textgrid", ".lab"):
            labs.setdefault(p.stem, p)
    stems = sorted(set(sims) | set(recs))
    paired = sum(1 for s in stems if s in sims and s in recs)
    if paired > MAX_BATCH_PAIRS:
        raise InputError(f"{rec_folder}: {paired} pairs, over the limit of {MAX_BATCH_PAIRS} (MAX_BATCH_PAIRS)")
    return [(s, sims.get(s), recs.get(s), labs.get(s) if s in recs else None) for s in stems]


def batch_row(stem, sim, rec, lab, res=None, status="ok") -> dict:
    """One row of a batch's compare.csv (BATCH_COLUMNS) from a comparison's result ``res``."""
    row = {"stem": stem, "simulated": "" if sim is None else str(sim), "recorded": "" if rec is None else str(rec),
           "labels": "" if lab is None else str(lab), "status": status}  # fmt: skip
    if res is None:
        return row

    def num(v):
        return "" if v is None or (isinstance(v, float) and not math.isfinite(v)) else repr(float(v))

    on, off = res["onset_differences_s"], res["offset_differences_s"]
    d = res["durations_s"]
    st = res.get("labelled_stops")
    row.update(lag_s=num(res["lag_s"]), alignment=res["alignment"],
               simulated_voiced=len(res["simulated"]["voiced_intervals_s"]),
               recorded_voiced=len(res["recorded"]["voiced_intervals_s"]), pairs=len(res["pairs"]),
               mean_abs_onset_difference_s=num(np.mean(np.abs(on))) if on else "",
               mean_abs_offset_difference_s=num(np.mean(np.abs(off))) if off else "",
               f0_rmse_cents=num(res["f0_rmse_cents"]), f0_frames_compared=res["f0_frames_compared"],
               intensity_correlation=num(res["intensity_correlation"]),
               log_spectral_distance_dB=num(res["log_spectral_distance_dB"]),
               voicing_agreement=num(res["voicing_agreement"]), simulated_speech_s=num(d["simulated"]),
               recorded_speech_s=num(d["recorded"]), duration_ratio=num(d["ratio"]),
               labelled_stops="" if st is None else st["total"], stops_found="" if st is None else st["found"],
               stops_no_burst_found="" if st is None else len(st["no_burst_found"]),
               stops_no_voicing_found="" if st is None else len(st["no_voicing_found"]),
               warnings=" | ".join(res["warnings"]))  # fmt: skip
    return row


def write_batch(out, sim_folder, rec_folder, *, warp: bool = False, force: bool = False, labels_tier=None,
                echo=None) -> dict:
    """``synth compare SIM_FOLDER REC_FOLDER --batch -o OUT``: every pair of :func:`batch_pairs`
    compared (with the recording's labels where it has them), into OUT/compare.csv (a row per
    stem, in stem order: BATCH_COLUMNS; an unpaired stem or a pair that failed is a row whose
    status says so) and OUT/pairs/STEM.json (each pair's compare.json).  Returns {"rows",
    "compared", "failed", "unpaired", "csv"}."""
    import csv

    from ..results.io import atomic_output_folder, write_json
    from ..results.provenance import provenance

    items = batch_pairs(sim_folder, rec_folder)
    rows, counts = [], {"compared": 0, "failed": 0, "unpaired": 0}
    with atomic_output_folder(out, force) as tmp:
        (tmp / "pairs").mkdir()
        for k, (stem, sim, rec, lab) in enumerate(items):
            if sim is None or rec is None:
                counts["unpaired"] += 1
                missing = "simulated" if sim is None else "recorded"
                rows.append(batch_row(stem, sim, rec, lab, status=f"unpaired: no {missing} side"))
                continue
            try:
                res = compare(sim, rec, warp=warp, labels=lab, labels_tier=labels_tier if lab is not None and
                              lab.suffix.lower() == ".textgrid" else None)  # fmt: skip
            except InputError as exc:
                counts["failed"] += 1
                rows.append(batch_row(stem, sim, rec, lab, status=f"error: {' '.join(str(exc).split())[:300]}"))
            except Exception as exc:  # noqa: BLE001 -- one bad pair must not stop the batch
                counts["failed"] += 1
                rows.append(batch_row(stem, sim, rec, lab, status=f"error: {type(exc).__name__}: {str(exc)[:300]}"))
            else:
                counts["compared"] += 1
                safe = re.sub(r"[^\w.-]", "_", stem) or f"pair{k}"
                write_json(tmp / "pairs" / f"{safe}.json", res)
                rows.append(batch_row(stem, sim, rec, lab, res))
            if echo is not None:
                echo(f"{stem}: {rows[-1]['status']}")
        with open(tmp / "compare.csv", "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(BATCH_COLUMNS)
            for r in rows:
                w.writerow([r.get(c, "") for c in BATCH_COLUMNS])
        write_json(tmp / "run.json", provenance({"command": "compare --batch", "simulated": str(sim_folder),
                                                 "recorded": str(rec_folder), "warp": warp,
                                                 "labels_tier": labels_tier, "time_step_s": TIME_STEP_S,
                                                 "pitch_floor_Hz": PITCH_FLOOR_HZ,
                                                 "pitch_ceiling_Hz": PITCH_CEILING_HZ}, seed=None))  # fmt: skip
    return {"rows": rows, **counts, "csv": str(Path(out) / "compare.csv")}
