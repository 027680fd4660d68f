"""Acoustic voice onset time (VOT): stop releases in a microphone signal and the voicing onset
after each.

VOT is the time from a stop's release to the onset of voicing (Lisker & Abramson 1964, "A
cross-language study of voicing in initial stops: acoustical measurements", Word 20:384-422):
positive when voicing starts after the release (short lag, aspiration), negative when it is
already running in the closure and continues through the release (voicing lead, prevoicing).
:func:`synth.measures.analysis.stop_measures` measures the same quantity on a simulation's own
glottal contact cycles; this module measures it on a sound, as a phonetician would.

**Releases** (our own detector, in the spirit of the abrupt-landmark detection of Liu 1996,
"Landmark detection for distinctive feature-based speech recognition", JASA 100:3417-3430, which
finds bursts as abrupt rises of band energy; the bands, windows and thresholds are ours, each a
named constant below).  Two levels are followed at ``STEP_S`` steps, each in dB relative to its
loud-speech reference (its ``REFERENCE_PERCENTILE`` percentile over the file) and floored
``FLOOR_DB`` below it: the *broadband* level (``CLOSURE_WINDOW_S`` Hann window, which averages a
voice bar's pitch periods) and the *burst-band* level (energy above ``BURST_BAND_HZ``,
``BURST_WINDOW_S`` window).  A frame is *closed* when the burst band is at least
``CLOSURE_DEPTH_DB`` below its reference, and the broadband level too (silence) or the *mid-band*
level (``VOICING_BAND_HZ`` to ``BURST_BAND_HZ``, ``CLOSURE_WINDOW_S`` window) at least
``VOICE_BAR_MID_DEPTH_DB`` below its own (a voice bar, whose energy is all below
``VOICING_BAND_HZ``; a nasal murmur is too strong there to count).  A release is a frame after which the
burst-band level rises by at least ``RISE_DB`` within ``RISE_S`` (the burst's transient: a
fricative's or a vowel's onset rises more slowly), above that frame and above the median of the
closure, ``MIN_CLOSURE_S`` or more of closed frames before it; its time is the frame of the rise's
steepest step.  Releases closer than ``MIN_CLOSURE_S`` to an earlier one are the same burst.
The *voicing-band* level (below ``VOICING_BAND_HZ``, ``CLOSURE_WINDOW_S`` window, referenced the
same way) at the closure's last frame (:func:`closure_end_s`, whose window ends before the rise)
goes to the voicing test below.

**Voicing** is Praat's autocorrelation pitch (Boersma 1993, "Accurate short-term analysis of the
fundamental frequency and the harmonics-to-noise ratio of a sampled sound", Proc. Inst. Phonetic
Sciences Amsterdam 17:97-110), through parselmouth, with the time step and pitch floor and
ceiling of :mod:`synth.measures.compare`.  Voiced runs are runs of voiced frames, gaps up to
``VOICING_MERGE_GAP_S`` closed, runs under ``MIN_VOICING_S`` dropped.  Two voicing thresholds:
``VOICING_THRESHOLD`` (Praat's default, as compare uses it) for the voicing after a release, and
the lower ``CLOSURE_VOICING_THRESHOLD`` for voicing running through it: a voice bar is weakly
periodic (Praat's strength 0.3-0.6 in the prevoiced stop of tests/data), and so is the noise after
a release (up to 0.4 in an utterance-final stop's frication there), which is why the lower
threshold is not used after the release.

**Glottal cycles.**  Praat's voiced frames lag the first glottal cycle by some 10 ms and can
precede it (its window is 3 pitch-floor periods, 50 ms at 60 Hz), so each Praat run's start is
moved to its first cycle, in the spirit of the periodicity onsets of Stouten & van Hamme (2009)
and of AutoVOT's voicing features (Sonderegger & Keshet 2012, JASA 132:3965-3979): the signal is
low-passed at ``PERIODICITY_BAND_HZ`` (Rabiner 1977), and a frame is *periodic* when the cycle
starting there and the next ones, ``PERIODICITY_CYCLES`` in all, are alike (normalised
cross-correlation of one period with the next at least ``PERIODICITY_THRESHOLD``, at a lag
within ``PERIOD_SEARCH`` of Praat's period there), none weaker than ``MIN_CYCLE_AMPLITUDE`` of
the next, and the band within ``PERIODICITY_FLOOR_DB`` of its reference.  The onset is the first
periodic frame within ``ONSET_LOOKAHEAD_S`` of the run's start, walked back while periodic.

**Voicing onset** of a release: if a voiced run at ``CLOSURE_VOICING_THRESHOLD`` starts at least
``MIN_LEAD_PERIODS`` pitch-floor periods before the release and reaches it (to within
``RELEASE_VOICING_TOLERANCE_S``), or periodic cycles (above) run up to the release from that far
before it (a voice bar Praat misses: at a file's start, or too weak), the later of that voicing's
first cycle and the closure's start (where the burst band fell ``CLOSURE_DEPTH_DB`` below its
reference: voicing that runs on from a preceding vowel leads by the closure's length): VOT is
negative.  A voiced run
(at ``VOICING_THRESHOLD``) that reaches the release but starts less than that before it means the
"burst" is the abrupt onset of its own voicing (a hard vowel onset after silence): no stop.  So
is a rise with no voicing lead whose voicing band at the closure's end is already less than
``CLOSURE_DEPTH_DB`` below its reference: the folds were vibrating into an open tract before it
(a voice onset that grows from a weak, nearly sinusoidal oscillation, as a simulation's from rest
does), and the rise is the voicing growing as the folds begin to close firmly, not a burst.  The
voicing band is not part of the closure test because a voice bar lives there: a prevoiced stop is
decided by its voicing lead, before this test (the voice bar of the prevoiced stop in tests/data
is 19.6 dB down at its closure's end; the other labelled stops 25.5 dB or more).  Otherwise the
onset is the first cycle of the first voiced run after the release, if within ``MAX_VOT_S``, or
of a run at ``CLOSURE_VOICING_THRESHOLD`` before it whose cycles are periodic (above).  A release
with no voicing within ``MAX_VOT_S`` (an utterance-final stop, a click in a pause) has no VOT and
is not reported.

**One stop per opening**: a release between an earlier stop's release and its voicing onset is
in that stop's aspiration, with the tract open since the earlier release and no closure between:
a transient there (a click, a velar's second burst) or the rise of the voicing out of the
aspiration is no new stop, whatever its levels (weak aspiration passes the closure test).

**Labelled stops** (:func:`labelled_vots`): given each stop's interval, as a TextGrid or a forced
alignment gives it, the burst is searched only within ``LABEL_MARGIN_S`` of it, as AutoVOT
searches the window its user gives: the closure is the quietest ``LABEL_CLOSURE_S`` of the burst
band there, the release the first frame after it where the band is ``RISE_DB`` above that
closure's median, moved back to the steepest step within ``RISE_S``.  No closure test and no rise
time: a weak or slowly growing burst counts.  The voicing onset is as above, with the stop known
to be there (voicing that starts at the release is a VOT near 0, not a hard vowel onset), and
none when another closure and burst come between the release and the voicing.  Every interval
gets a :class:`StopVot`: FOUND, NO_BURST (no such rise in its window) or NO_VOICING, so that no
labelled stop is dropped silently.

Limits: a stop whose closure is a nasal murmur (/nd/ without silence) is not seen; a stop with a
VOT near 0 may be taken for a hard vowel onset; a fricative that starts out of digital silence
rises almost as fast as a burst (18.5 dB in 2 ms, the /s/ of Front_Center.wav in tests/data,
where the labelled bursts rise 25-41 dB); a final stop followed within ``MAX_VOT_S`` by the next
word's voicing is given a spurious VOT; of two released stops with no voicing between (/kt/),
only the first is reported, with the VOT of the voicing after the second; low-frequency noise
(hum, rumble) within ``CLOSURE_DEPTH_DB`` of the voicing band's reference hides every stop
without a voicing lead; in the file-wide search, a burst that rises less than ``RISE_DB``
within ``RISE_S`` (a weak or slowly growing one: 5 of the 6 stops of the test set's
arctic_a0009.wav) is not seen, which is what the labelled search is for; a labelled stop
released into a fricative after a voice bar (/gs/) is given the voice bar's lead.  The error
against hand labels and against simulations' own VOTs is in docs/vot.md.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy import signal as sps

from ..exceptions import InputError
from . import praat
from .praat import PITCH_CEILING_HZ, PITCH_FLOOR_HZ, TIME_STEP_S

#: frame step of the level tracks (s): compare's pitch time step
STEP_S = TIME_STEP_S
#: lower edge of the burst band (Hz); 4th-order Butterworth high-pass, zero phase: the burst's
#: high-frequency emphasis (a closure, voiced or not, radiates almost nothing up there)
BURST_BAND_HZ = 1500.0
#: the lowest sample rate the detector takes (Hz): room for a burst band above BURST_BAND_HZ
MIN_SAMPLE_RATE_HZ = 2.5 * BURST_BAND_HZ
#: upper edge of the voicing band (Hz): Liu's (1996) band 1, 0-400 Hz, in which he finds the
#: onsets of glottal vibration; 4th-order Butterworth low-pass, zero phase
VOICING_BAND_HZ = 400.0
#: Hann window of the burst-band energy (s): short, so that the transient stays abrupt
BURST_WINDOW_S = 0.002
#: Hann window of the broadband and mid-band energies for the closure test (s): averages a voice
#: bar's periods
CLOSURE_WINDOW_S = 0.010
#: percentile of a level track taken as its loud-speech reference (%)
REFERENCE_PERCENTILE = 99.0
#: levels are floored this far below their reference (dB), so digital silence is a finite level
FLOOR_DB = 60.0
#: a closed frame: burst-band level, and broadband level, at least this far below their
#: references (dB)
CLOSURE_DEPTH_DB = 20.0
#: ... or, for a voice bar (louder than that in the broadband, all of it below VOICING_BAND_HZ),
#: the mid band (VOICING_BAND_HZ to BURST_BAND_HZ) at least this far below its reference (dB).
#: Chosen on the tuning set (issue 36): the voice bars there are 44-51 dB down in this band, the
#: /n/ murmur of hundred.wav 23 dB down; a nasal murmur's formants above 400 Hz keep it above
#: this depth, a voice bar's walls radiate only its lowest harmonics (Stevens 1998, Acoustic
#: Phonetics, ch. 7)
VOICE_BAR_MID_DEPTH_DB = 40.0
#: shortest closure before a release (s)
MIN_CLOSURE_S = 0.035
#: the burst's rise: the burst-band level rises at least this much (dB), above the frame before
#: and above the closure's median ...
RISE_DB = 20.0
#: ... within this time (s)
RISE_S = 0.002
#: Praat's voicing threshold for the voicing after a release: Praat's default, as in compare
VOICING_THRESHOLD = 0.45
#: Praat's voicing threshold for voicing in a closure (a voice bar), running through the release
CLOSURE_VOICING_THRESHOLD = 0.30
#: gaps in voicing up to this long are closed (s): a burst's noise in Praat's window can break a
#: voice bar for about 10 ms
VOICING_MERGE_GAP_S = 0.015
#: shorter voiced runs are dropped (s): two periods at 100 Hz
MIN_VOICING_S = 0.020
#: a voiced run ending this little before the release still counts as running through it (s)
RELEASE_VOICING_TOLERANCE_S = 0.005
#: a voicing lead must be at least this many periods of the pitch floor: half Praat's 3-period
#: analysis window, by which its voiced frames can precede an abrupt voicing onset
MIN_LEAD_PERIODS = 1.5
#: the longest VOT looked for (s): beyond it a release has no VOT
MAX_VOT_S = 0.200
#: upper edge of the band in which the glottal cycles are compared (Hz): the 900 Hz low-pass of
#: autocorrelation pitch detectors (Rabiner 1977, "On the use of autocorrelation analysis for
#: pitch detection", IEEE Trans. ASSP 25:24-33), which keeps F0 and F1 and drops most of the
#: aspiration's noise; 4th-order Butterworth, zero phase
PERIODICITY_BAND_HZ = 900.0
#: a frame is periodic when the cycle starting there and the next are this similar (normalised
#: cross-correlation at the pitch period, best over PERIOD_SEARCH of it): Praat's voicing
#: threshold, on one-period windows
PERIODICITY_THRESHOLD = VOICING_THRESHOLD
#: a frame starts voicing when the cycle from it and the next ones, this many in all, are alike
PERIODICITY_CYCLES = 3
#: ... none of them weaker (in amplitude, RMS) than this fraction of the next: a voice onset's
#: cycles grow, but the first is no longer a cycle when it is mostly the silence before it
MIN_CYCLE_AMPLITUDE = 0.25
#: the lags searched around Praat's period (fractions of it): F0 moves at a voice onset
PERIOD_SEARCH = (0.9, 1.1)
#: a periodic frame must also be within this much of the periodicity band's reference (dB): the
#: floor's hum or a codec's idle pattern is periodic too
PERIODICITY_FLOOR_DB = 45.0
#: searching for a Praat run's own first cycle, periodicity is looked for up to this long after
#: the run's start (s): Praat's window reaches its voiced frames back before the cycles are clear
ONSET_LOOKAHEAD_S = 0.020
#: a labelled stop's interval (a phone alignment's) is widened by this much on each side for the
#: search (s): forced aligners put most phone boundaries within 20 ms of a hand label (e.g. the
#: Montreal Forced Aligner, McAuliffe et al. 2017, Interspeech, 498-502)
LABEL_MARGIN_S = 0.030
#: the quietest stretch of a labelled stop's window is its closure, measured on this length (s)
LABEL_CLOSURE_S = 0.015


def _checked(x, sr_Hz) -> tuple[np.ndarray, float]:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1 or x.size == 0:
        raise InputError(f"acoustic_vot: x must be one channel (1-D) of samples, got shape {x.shape}")
    if not np.isfinite(sr_Hz) or sr_Hz < MIN_SAMPLE_RATE_HZ:
        raise InputError(f"acoustic_vot: sr_Hz = {sr_Hz} Hz is too low: the burst band starts at "
                         f"{BURST_BAND_HZ:g} Hz, so at least {MIN_SAMPLE_RATE_HZ:g} Hz is needed")
    if not np.all(np.isfinite(x)):
        raise InputError("acoustic_vot: x contains NaN or Inf samples")
    return x, float(sr_Hz)


_BANDS = {"high": (BURST_BAND_HZ, "highpass"), "low": (BURST_BAND_HZ, "lowpass"),
          "voicing": (VOICING_BAND_HZ, "lowpass"), "mid": ((VOICING_BAND_HZ, BURST_BAND_HZ), "bandpass"),
          "periodicity": (PERIODICITY_BAND_HZ, "lowpass")}


def band(x, sr_Hz, name: str) -> np.ndarray:
    """``x`` filtered to one of the detector's bands: "high" (above BURST_BAND_HZ), "low" (below
    it), "voicing" (below VOICING_BAND_HZ), "mid" (between the two), "periodicity" (below
    PERIODICITY_BAND_HZ); 4th-order Butterworth, zero phase."""
    if name not in _BANDS:
        raise InputError(f"band must be one of {sorted(_BANDS)}, got {name!r}")
    edge_Hz, kind = _BANDS[name]
    return sps.sosfiltfilt(sps.butter(4, edge_Hz, kind, fs=sr_Hz, output="sos"), x)


def level_dB(x, sr_Hz, window_s, t_s, *, band: str | None = None) -> np.ndarray:
    """Energy level (dB re 1, unreferenced) of ``x`` in a Hann window of ``window_s`` centred on
    each of the times ``t_s``; ``band`` (see :func:`band`) filters ``x`` first."""
    if band is not None:
        x = globals()["band"](x, sr_Hz, band)
    w = np.hanning(max(1, int(round(window_s * sr_Hz))) + 2)[1:-1]
    e = sps.fftconvolve(x * x, w / w.sum(), mode="same")
    i = np.clip(np.round(np.asarray(t_s) * sr_Hz).astype(int), 0, x.size - 1)
    return 10 * np.log10(np.maximum(e[i], 1e-30))


def referenced(level) -> np.ndarray:
    """A level track relative to its loud-speech reference (REFERENCE_PERCENTILE), floored FLOOR_DB
    below it."""
    level = np.asarray(level)
    return np.maximum(level - np.percentile(level, REFERENCE_PERCENTILE), -FLOOR_DB)


def closed_frames(broadband_dB, burst_dB, mid_dB=None) -> np.ndarray:
    """Frames of a closure: the referenced burst-band level CLOSURE_DEPTH_DB or more below its
    reference, and the broadband level too, or (a voice bar) the mid band VOICE_BAR_MID_DEPTH_DB
    or more below its reference (``mid_dB`` None: the broadband test alone)."""
    quiet = np.asarray(broadband_dB) <= -CLOSURE_DEPTH_DB
    if mid_dB is not None:
        quiet = quiet | (np.asarray(mid_dB) <= -VOICE_BAR_MID_DEPTH_DB)
    return quiet & (np.asarray(burst_dB) <= -CLOSURE_DEPTH_DB)


def _guard_frames() -> int:
    """The closure test ends this many frames before the rise: the windows reach ahead."""
    return int(np.ceil(max(CLOSURE_WINDOW_S, BURST_WINDOW_S) / 2 / STEP_S)) + 1


def closure_end_s(release_s: float) -> float:
    """The time of a release's last closure frame: its CLOSURE_WINDOW_S window ends before the
    burst's rise."""
    return release_s - (_guard_frames() + 1) * STEP_S


class _Tracks:
    """The level tracks of one signal, every STEP_S, each referenced (:func:`referenced`)."""

    def __init__(self, x, sr):
        self.t = np.arange(0.0, x.size / sr, STEP_S)
        self.burst = referenced(level_dB(x, sr, BURST_WINDOW_S, self.t, band="high"))
        broadband = referenced(level_dB(x, sr, CLOSURE_WINDOW_S, self.t))
        mid = referenced(level_dB(x, sr, CLOSURE_WINDOW_S, self.t, band="mid"))
        self.closed = closed_frames(broadband, self.burst, mid)

    def frame(self, t_s: float) -> int:
        return int(min(max(round(t_s / STEP_S), 0), self.t.size - 1))

    def closure_start(self, k: int) -> float:
        """The start of the run of closed frames that ends before frame ``k``'s guard."""
        a = max(k - _guard_frames(), 0)
        while a > 0 and self.closed[a - 1]:
            a -= 1
        return float(self.t[a])

    def high_closure_start(self, release_s: float) -> float:
        """Where the burst band fell CLOSURE_DEPTH_DB below its reference before the release at
        ``release_s`` (the preceding vowel's formants above BURST_BAND_HZ stop): the start of the
        run of such frames that ends at the release's guard."""
        a = max(self.frame(release_s) - _guard_frames(), 0)
        if self.burst[a] > -CLOSURE_DEPTH_DB:
            return float(self.t[a])
        while a > 0 and self.burst[a - 1] <= -CLOSURE_DEPTH_DB:
            a -= 1
        return float(self.t[a])

    def steepest(self, k: int, n_rise: int) -> int:
        """The frame of the burst band's steepest step among the n_rise after frame k - 1."""
        return k + int(np.argmax(np.diff(self.burst[k - 1:k + n_rise])))


def stop_releases(x, sr_Hz) -> list[tuple[float, float]]:
    """(release_s, closure_start_s) of every burst after a closure in ``x`` (at ``sr_Hz``), in time
    order (the detector of the module docstring; no voicing test)."""
    x, sr = _checked(x, sr_Hz)
    return _releases(_Tracks(x, sr))


def _releases(tr: _Tracks) -> list[tuple[float, float]]:
    burst, closed, t = tr.burst, tr.closed, tr.t
    n_closure = int(round(MIN_CLOSURE_S / STEP_S))
    n_rise = max(1, int(round(RISE_S / STEP_S)))
    guard = _guard_frames()
    out, last = [], -np.inf
    for k in range(guard + n_closure, t.size - n_rise):
        top = np.max(burst[k:k + n_rise])  # the frames up to RISE_S after frame k - 1
        if top - burst[k - 1] < RISE_DB or t[k] - last < MIN_CLOSURE_S:
            continue
        pre = slice(k - guard - n_closure, k - guard)
        base = np.median(burst[pre])
        if not closed[pre].all() or top < base + RISE_DB:
            continue
        j = tr.steepest(k, n_rise)
        out.append((float(t[j]), tr.closure_start(k)))
        last = t[j]
    return out


def labelled_release(x, sr_Hz, start_s: float, end_s: float, *, _tracks=None) -> tuple[float, float] | None:
    """(release_s, closure_start_s) of the stop labelled over ``start_s``-``end_s`` (a phone
    alignment's interval), searched within LABEL_MARGIN_S of it; None when no burst is found
    there.  The closure is the quietest LABEL_CLOSURE_S of the burst band in the window; the
    release is the first frame after it where the burst band is RISE_DB above that closure's
    median, moved back to the steepest step of the RISE_S before it."""
    if _tracks is None:
        x, sr_Hz = _checked(x, sr_Hz)
    tr = _tracks or _Tracks(x, sr_Hz)
    burst, t = tr.burst, tr.t
    a, b = tr.frame(start_s - LABEL_MARGIN_S), tr.frame(end_s + LABEL_MARGIN_S)
    n = max(1, int(round(LABEL_CLOSURE_S / STEP_S)))
    n_rise = max(1, int(round(RISE_S / STEP_S)))
    if b - a < n + n_rise + 1:
        return None
    quiet = np.convolve(burst[a:b], np.ones(n) / n, mode="valid")  # mean over n frames from each
    c = a + int(np.argmin(quiet))
    floor = float(np.median(burst[c:c + n]))
    above = np.flatnonzero(burst[c + n:b] >= floor + RISE_DB)
    if above.size == 0:
        return None
    k = c + n + int(above[0])
    j = tr.steepest(max(k - n_rise, 1), n_rise)
    closure_start = tr.closure_start(j) if tr.closed[max(j - _guard_frames() - 1, 0)] else float(t[c])
    return float(t[j]), min(closure_start, float(t[c]))


def _alike(a, b) -> bool:
    """Whether the cycle ``b`` follows the cycle ``a`` as the next of a voice: their normalised
    cross-correlation PERIODICITY_THRESHOLD or more, ``a`` no weaker than MIN_CYCLE_AMPLITUDE of ``b``."""
    ea, eb = float(np.dot(a, a)), float(np.dot(b, b))
    if ea <= 0 or eb <= 0 or ea < MIN_CYCLE_AMPLITUDE**2 * eb:
        return False
    return bool(np.dot(a, b) >= PERIODICITY_THRESHOLD * np.sqrt(ea * eb))


class _Voicing:
    """Praat's voiced runs of one signal at both thresholds, its pitch, and the periodicity
    band, for the voicing onsets of its stops."""

    def __init__(self, x, sr, time_step_s, pitch_floor_Hz, pitch_ceiling_Hz):
        import parselmouth

        self.sr, self.pitch_floor_Hz = sr, pitch_floor_Hz
        self.closure_runs, self.runs, self.f0_t, self.f0 = [], [], np.zeros(0), np.zeros(0)
        if x.size / sr >= 3.0 / pitch_floor_Hz:  # Praat's analysis window fits
            snd = parselmouth.Sound(x, sampling_frequency=sr)
            for thr in (CLOSURE_VOICING_THRESHOLD, VOICING_THRESHOLD):
                pitch = snd.to_pitch_ac(time_step=time_step_s, pitch_floor=pitch_floor_Hz,
                                        pitch_ceiling=pitch_ceiling_Hz, voicing_threshold=thr)
                t = np.asarray(pitch.xs())
                f0 = np.nan_to_num(pitch.selected_array["frequency"])
                runs = praat.voiced_runs(t, f0 > 0, VOICING_MERGE_GAP_S, MIN_VOICING_S, time_step_s)
                if thr == VOICING_THRESHOLD:
                    self.runs, self.f0_t, self.f0 = runs, t, f0
                else:
                    self.closure_runs = runs
        self.low = band(x, sr, "periodicity")
        t = np.arange(0.0, x.size / sr, STEP_S)
        self.low_dB = referenced(level_dB(self.low, sr, CLOSURE_WINDOW_S, t))

    def period_s(self, t_s: float, default_s: float | None = None) -> float | None:
        """Praat's pitch period near ``t_s``: the median over its voiced frames within 30 ms after
        (30 ms before to 60 ms after, if none); ``default_s`` where Praat has none."""
        for lo, hi in ((t_s, t_s + 0.030), (t_s - 0.030, t_s + 0.060)):
            k = (self.f0_t >= lo) & (self.f0_t <= hi) & (self.f0 > 0)
            if k.any():
                return 1.0 / float(np.median(self.f0[k]))
        return default_s

    def periodic(self, t_s: float, period_s: float) -> bool:
        """Whether the cycle starting at ``t_s`` is the first of PERIODICITY_CYCLES alike ones: each
        next to the one before it at PERIODICITY_THRESHOLD or more (normalised cross-correlation,
        one period each, at the same lag, the best within PERIOD_SEARCH of ``period_s``), none
        weaker than MIN_CYCLE_AMPLITUDE of the next, and loud enough (PERIODICITY_FLOOR_DB)."""
        k = int(round(t_s / STEP_S))
        if not 0 <= k < self.low_dB.size or self.low_dB[k] < -PERIODICITY_FLOOR_DB:
            return False
        i = int(round(t_s * self.sr))
        n_lo, n_hi = (max(2, int(round(f * period_s * self.sr))) for f in PERIOD_SEARCH)
        if i < 0 or i + PERIODICITY_CYCLES * n_hi > self.low.size:
            return False
        y = self.low
        for lag in range(n_lo, n_hi + 1, max(1, (n_hi - n_lo) // 8)):
            cycles = [y[i + m * lag:i + (m + 1) * lag] for m in range(PERIODICITY_CYCLES)]
            if all(_alike(a, b) for a, b in itertools.pairwise(cycles)):
                return True
        return False

    def first_cycle(self, run_start_s: float, lower_s: float, *, strict: bool = False) -> float | None:
        """The start of the glottal cycles that a Praat voiced run starting at ``run_start_s``
        belongs to: the first periodic frame within ONSET_LOOKAHEAD_S after the run's start,
        walked back frame by frame while periodic, not before ``lower_s``.  With no periodic
        frame there: the run's start, or None if ``strict`` (Praat's run is no glottal cycles)."""
        T = self.period_s(run_start_s, 1.0 / self.pitch_floor_Hz)
        t = max(run_start_s, lower_s)
        while t <= run_start_s + ONSET_LOOKAHEAD_S and not self.periodic(t, T):
            t += STEP_S
        if t > run_start_s + ONSET_LOOKAHEAD_S:
            return None if strict else max(run_start_s, lower_s)
        while t - STEP_S >= lower_s and self.periodic(t - STEP_S, T):
            t -= STEP_S
        return max(t, lower_s)

    def voice_bar_start(self, release_s: float, lower_s: float) -> float | None:
        """The start of glottal cycles running up to the release at ``release_s`` (a voice bar),
        walked back from the last PERIODICITY_CYCLES before it while periodic, not before
        ``lower_s``; None when the cycles just before the release are not periodic, or when
        Praat finds no voicing within 60 ms of the release to take their period from."""
        T = self.period_s(release_s)
        if T is None:
            return None
        t = release_s - PERIODICITY_CYCLES * T * PERIOD_SEARCH[1]
        if t < lower_s or not self.periodic(t, T):
            return None
        while t - STEP_S >= lower_s and self.periodic(t - STEP_S, T):
            t -= STEP_S
        return t

    def onset(self, tracks: _Tracks, release_s: float, closure_start_s: float, **options) -> float | None:
        """:func:`voicing_onset` of the release at ``release_s`` with these runs and cycles (``options``:
        its voicing_band_dB and labelled), the closure from ``closure_start_s`` or from where the burst
        band fell before it in ``tracks`` (:meth:`_Tracks.high_closure_start`), whichever is earlier."""
        closure_s = min(closure_start_s, tracks.high_closure_start(release_s))
        min_lead_s = MIN_LEAD_PERIODS / self.pitch_floor_Hz
        return voicing_onset(release_s, closure_s, self.closure_runs, self.runs, min_lead_s, voicing=self, **options)


def voicing_onset(release_s: float, closure_start_s: float, closure_runs, runs, min_lead_s: float,
                  voicing_band_dB: float = -np.inf, *, labelled: bool = False, voicing=None) -> float | None:
    """The voicing onset that ends the VOT of the release at ``release_s`` (its closure from
    ``closure_start_s``), or None (see the module docstring).  ``closure_runs`` and ``runs`` are
    the voiced runs [(start_s, end_s)], in time order, at CLOSURE_VOICING_THRESHOLD and at
    VOICING_THRESHOLD; ``min_lead_s`` is the shortest voicing lead; ``voicing_band_dB`` is the
    referenced voicing-band level at the closure's end (:func:`closure_end_s`).  ``labelled``:
    the stop is known to be there (a labelled interval), so a voicing onset at the release is a
    VOT near 0, not a hard vowel onset.  ``voicing`` (the signal's glottal cycles, as
    :func:`acoustic_vot` makes them; None: Praat's runs as they are) moves a run's start to its
    first cycle, finds a voice bar Praat misses, and confirms the weaker runs after a release."""

    def through(a, b):
        return a < release_s <= b + RELEASE_VOICING_TOLERANCE_S

    def cycle(a, lower, strict=False):
        return max(a, lower) if voicing is None else voicing.first_cycle(a, lower, strict=strict)

    for a, b in closure_runs:
        if through(a, b) and release_s - a >= min_lead_s:
            return max(cycle(a, closure_start_s), closure_start_s)
    if voicing is not None:
        bar = voicing.voice_bar_start(release_s, closure_start_s)
        if bar is not None and release_s - bar >= min_lead_s:
            return bar
    if not labelled and voicing_band_dB > -CLOSURE_DEPTH_DB:
        return None  # the folds were already vibrating into an open tract: a voice onset
    weak = [a for a, b in closure_runs if release_s < a <= release_s + MAX_VOT_S] if voicing is not None else []
    for a, b in runs:
        if through(a, b):
            if not labelled:
                return None  # voicing starts with the "burst": an abrupt vowel onset
            return cycle(a, release_s - min_lead_s)
        if release_s <= a:
            if a - release_s > MAX_VOT_S:
                return None
            for w in weak:  # a weaker run before it, if its cycles are glottal
                if w < a:
                    onset = cycle(w, release_s + STEP_S, strict=True)
                    if onset is not None:
                        return onset
            return cycle(a, release_s + STEP_S)
    return None


def acoustic_vot(x, sr_Hz, *, time_step_s=TIME_STEP_S, pitch_floor_Hz=PITCH_FLOOR_HZ,
                 pitch_ceiling_Hz=PITCH_CEILING_HZ) -> list[tuple[float, float]]:
    """(release_s, voicing_onset_s) of every stop in the microphone signal ``x`` (at ``sr_Hz``),
    in time order, on the signal's own time axis; VOT = voicing_onset_s - release_s (Lisker &
    Abramson 1964).  Releases without voicing within MAX_VOT_S are left out, and so are those
    in the aspiration of a stop before them.  ``time_step_s``, ``pitch_floor_Hz`` and
    ``pitch_ceiling_Hz`` are those of Praat's pitch analysis (defaults: those of
    :func:`synth.measures.compare.analyse`).  See the module docstring for the detector and its
    thresholds; :func:`labelled_vots` for stops whose intervals are known."""
    x, sr = _checked(x, sr_Hz)
    tr = _Tracks(x, sr)
    rel = _releases(tr)
    if not rel:
        return []
    vo = _Voicing(x, sr, time_step_s, pitch_floor_Hz, pitch_ceiling_Hz)
    voicing_band = referenced(level_dB(x, sr, CLOSURE_WINDOW_S, tr.t, band="voicing"))
    out, aspirated_until = [], -np.inf
    for release, closure_start in rel:
        if release < aspirated_until:
            continue  # in the aspiration of the stop before: no closure came between
        k = tr.frame(closure_end_s(release))
        onset = vo.onset(tr, release, closure_start, voicing_band_dB=float(voicing_band[k]))
        if onset is not None:
            out.append((release, float(onset)))
            aspirated_until = max(aspirated_until, onset)
    return out


#: the status of a labelled stop (:class:`StopVot`)
FOUND, NO_BURST, NO_VOICING = "found", "no burst found", "no voicing found"


@dataclass(frozen=True)
class StopVot:
    """The acoustic VOT of one labelled stop: its interval as labelled, the status (FOUND; NO_BURST:
    no burst in the interval's window; NO_VOICING: a burst, but no voicing follows within
    MAX_VOT_S before another closure), and where found the release, the voicing onset and the
    VOT (s; None otherwise)."""

    start_s: float
    end_s: float
    status: str
    release_s: float | None = None
    voicing_onset_s: float | None = None

    @property
    def vot_s(self) -> float | None:
        return None if self.status != FOUND else self.voicing_onset_s - self.release_s

    def as_dict(self) -> dict:
        """For a JSON report: the interval, status, release, onset and VOT (s, rounded to 10 us)."""
        def r(v):
            return (None if v is None else round(float(v), 5))
        return {"interval_s": [r(self.start_s), r(self.end_s)], "status": self.status, "release_s": r(self.release_s),
                "voicing_onset_s": r(self.voicing_onset_s), "vot_s": r(self.vot_s)}


def labelled_vots(x, sr_Hz, intervals, *, time_step_s=TIME_STEP_S, pitch_floor_Hz=PITCH_FLOOR_HZ,
                  pitch_ceiling_Hz=PITCH_CEILING_HZ) -> list[StopVot]:
    """One :class:`StopVot` per labelled stop interval ``(start_s, end_s)`` of ``intervals`` (as a
    TextGrid's or a forced alignment's phone tier gives them), in their order: each searched
    only within LABEL_MARGIN_S of its interval (:func:`labelled_release`), so that no labelled
    stop is dropped silently: one without a burst is NO_BURST, one without voicing after it
    NO_VOICING.  The voicing onset is that of :func:`acoustic_vot` with the stop known to be
    there (a VOT near 0 is no hard vowel onset), before any later closure and burst in the
    window (a final stop, a pause, the next word's stop)."""
    x, sr = _checked(x, sr_Hz)
    spans = [(float(a), float(b)) for a, b in intervals]
    for a, b in spans:
        if not (np.isfinite(a) and np.isfinite(b) and a < b):
            raise InputError(f"labelled_vots: a stop's interval must be start_s < end_s, got ({a}, {b})")
    if not spans:
        return []
    tr = _Tracks(x, sr)
    vo = _Voicing(x, sr, time_step_s, pitch_floor_Hz, pitch_ceiling_Hz)
    later = _releases(tr)
    out = []
    for a, b in spans:
        found = labelled_release(x, sr, a, b, _tracks=tr)
        if found is None:
            out.append(StopVot(a, b, NO_BURST))
            continue
        release, closure_start = found
        onset = vo.onset(tr, release, closure_start, labelled=True)
        if onset is not None and any(release + MIN_CLOSURE_S <= r < onset for r, _ in later):
            onset = None  # the tract closed again and released before the voicing: not this stop's
        out.append(StopVot(a, b, FOUND, release, float(onset)) if onset is not None
                   else StopVot(a, b, NO_VOICING, release))
    return out
