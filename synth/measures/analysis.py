"""Measures taken from a simulation's own signals (no pitch tracker needed: the model knows when
its folds touch).

Voicing means vibration.  A *contact cycle* is a contact episode (contact area > 0) that reaches
at least ``MIN_CONTACT_M2`` (1 mm^2, about 3 % of full contact) and parts again within
``MAX_CONTACT_S`` (15 ms); a contact that lasts longer is static (pressed or resting folds, a
closed glottis) and is not voicing.  A *voiced stretch* runs from the first to the last of a
run of at least ``MIN_CYCLES`` contact cycles in which no gap between one cycle's end and the
next one's start reaches ``MAX_GAP_S`` (15 ms).  Voice onset is the start of the stretch's first
contact cycle, voice offset the end of its last one.  Every onset, offset and devoiced interval
the project reports (``synth sweep``, ``synth map``, the tests) follows this definition.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MAX_CONTACT_S = 0.015
MAX_GAP_S = 0.015
MIN_CONTACT_M2 = 1e-6
MIN_CYCLES = 3


def contact_episodes(t_s: np.ndarray, contact_m2: np.ndarray, *, with_peaks: bool = False):
    """(start times, end times[, peak contact]) of the runs where the folds touch; an episode
    still running at the end of the signal is left out (it has not parted)."""
    c = np.asarray(contact_m2) > 0
    t_s = np.asarray(t_s)
    if not c.any():
        z = np.zeros(0)
        return (z, z, z) if with_peaks else (z, z)
    d = np.diff(c.astype(np.int8))
    starts = np.flatnonzero(d == 1) + 1
    ends = np.flatnonzero(d == -1) + 1
    if c[0]:
        starts = np.concatenate([[0], starts])
    if c[-1]:
        starts = starts[:-1]
    if not with_peaks:
        return t_s[starts], t_s[ends - 1]
    peaks = np.zeros(0)
    if starts.size:  # the maximum over each [start, end): reduceat over the interleaved bounds
        bounds = np.empty(2 * starts.size, dtype=np.intp)
        bounds[0::2], bounds[1::2] = starts, ends
        peaks = np.maximum.reduceat(np.asarray(contact_m2, dtype=np.float64), bounds)[0::2]
    return t_s[starts], t_s[ends - 1], peaks


def contact_cycles(t_s, contact_m2, *, max_contact_s: float = MAX_CONTACT_S, min_contact_m2: float = MIN_CONTACT_M2):
    """(start times, end times) of the contact cycles (see the module docstring)."""
    starts, ends, peaks = contact_episodes(t_s, contact_m2, with_peaks=True)
    keep = (ends - starts < max_contact_s) & (peaks >= min_contact_m2)
    return starts[keep], ends[keep]


@dataclass(frozen=True)
class VoicedStretch:
    """One voiced stretch (see the module docstring): its onset and offset (s), how many contact
    cycles it holds, and its mean F0 (Hz) from their period."""

    onset_s: float
    offset_s: float
    n_cycles: int
    f0_Hz: float

    @property
    def duration_s(self) -> float:
        return self.offset_s - self.onset_s


def voiced_stretches(t_s, contact_m2, *, max_gap_s: float = MAX_GAP_S, min_cycles: int = MIN_CYCLES,
                     max_contact_s: float = MAX_CONTACT_S, min_contact_m2: float = MIN_CONTACT_M2):
    """Voiced stretches (see the module docstring)."""
    starts, ends = contact_cycles(t_s, contact_m2, max_contact_s=max_contact_s, min_contact_m2=min_contact_m2)
    out = []
    i = 0
    while i < starts.size:
        j = i
        while j + 1 < starts.size and starts[j + 1] - ends[j] < max_gap_s:
            j += 1
        n = j - i + 1
        if n >= min_cycles:
            f0 = (n - 1) / (starts[j] - starts[i]) if starts[j] > starts[i] else float("nan")
            out.append(VoicedStretch(float(starts[i]), float(ends[j]), n, float(f0)))
        i = j + 1
    return out


def devoiced_intervals(stretches):
    """[(offset of stretch k, onset of stretch k + 1)] between consecutive voiced stretches."""
    return [(a.offset_s, b.onset_s) for a, b in zip(stretches[:-1], stretches[1:])]


def peaks(t_s, x, *, min_separation_s: float = 0.15, min_height: float | None = None):
    """Times and values of local maxima at least ``min_separation_s`` apart."""
    from corpora.filters import find_peaks

    t_s = np.asarray(t_s)
    dt = float(np.median(np.diff(t_s)))
    idx = find_peaks(np.asarray(x), distance=max(1, int(min_separation_s / dt)), height=min_height)
    return t_s[idx], np.asarray(x)[idx]


def _lead_tolerance_s(stretch) -> float:
    """How far before a release a voiced stretch may end and still count as voicing up to it: 1.5
    of its periods (the next cycle is missing), at most MAX_GAP_S."""
    f0 = stretch.f0_Hz
    return min(MAX_GAP_S, 1.5 / f0) if math.isfinite(f0) and f0 > 0 else MAX_GAP_S


def stop_measures(t_s, contact_m2, stops) -> list[dict]:
    """Per stop (``stops``: ((closing_s, release_s), ...) from the score), in a simulation:

    * vot_s: from the release to the onset of the first voiced stretch after it (its first
      glottal contact cycle).  If voicing continues up to the release (a voiced stretch that
      starts before the release and ends less than 1.5 of its periods before it, or later), VOT
      is negative: minus the duration of that stretch within the closure (Lisker & Abramson
      1964's voicing lead).  NaN when no voicing follows.
    * closure_voicing_s: how long the voicing running at closing_s goes on into the closure
      (the stretch's end, at most the release, minus closing_s); 0 when the folds were not voicing
      at closing_s.
    * voicing_onset_s: the time the VOT ends (NaN when none).
    """
    st = voiced_stretches(t_s, contact_m2)
    out = []
    for closing, release in stops:
        running = [s for s in st if s.onset_s <= closing <= s.offset_s + MAX_GAP_S]
        cv = min(running[0].offset_s, release) - closing if running else 0.0
        lead = [s for s in st if s.onset_s < release and s.offset_s >= release - _lead_tolerance_s(s)]
        if lead:
            onset = max(lead[0].onset_s, closing)
            vot = -(min(lead[0].offset_s, release) - onset)
        else:
            after = [s for s in st if s.onset_s >= release]
            onset = after[0].onset_s if after else float("nan")
            vot = onset - release
        out.append({"closing_s": float(closing), "release_s": float(release), "vot_s": float(vot),
                    "voicing_onset_s": float(onset), "closure_voicing_s": float(max(0.0, cv))})
    return out


# ----------------------------------------------------------------------------------------------
# measures of one run (the sweep table)
# ----------------------------------------------------------------------------------------------
P_REF_PA = 20e-6

#: the signals :func:`run_measures` reads
MEASURE_SIGNALS = ("t_s", "contact_area_m2", "p_out_Pa", "glottal_angle_deg", "glottal_area_m2", "flow_m3_s",
                   "dflow_m3_s2", "contact_pressure_Pa")  # fmt: skip


#: the acoustic onset's band: the radiated pressure high-passed here (Hz, 4th-order Butterworth, zero
#: phase).  The pressure pulse of the lung flow's onset lies below it (the flow rising from 0 to
#: 1.5 L/s in 30 ms: in the bundled case 18 dB below the vowel broadband, 47-84 dB below it above
#: 300 Hz); aspiration noise and voice lie above
ONSET_BAND_HZ = 300.0
#: the acoustic onset: the sound in ONSET_BAND_HZ comes within this many dB of its loudest 10 ms.
#: An /h/'s aspiration is 26-54 dB below its vowel in that band in the bundled case's variants
#: (vowels i, aa, u, ae; lungs.scale 0.8-1.2; hold.IA 0.2-0.5; shift_s.PCA +-40 ms), and the
#: flow's onset before it 61-74 dB below
ONSET_RANGE_DB = 60.0


def acoustic_onset_s(t_s, p_out_Pa, *, window_s: float = 0.01, range_dB: float = ONSET_RANGE_DB,
                     band_Hz: float = ONSET_BAND_HZ, step_s: float = 0.001) -> float:
    """The acoustic onset of the utterance (s), /h/ aspiration included: the centre of the first
    ``window_s`` window (at ``step_s`` steps) whose mean square of the radiated pressure above
    ``band_Hz`` (:data:`ONSET_BAND_HZ`) comes within ``range_dB`` (:data:`ONSET_RANGE_DB`) of the
    loudest window's.  NaN for a silent signal.

    In an /h/-initial run (the bundled |hi-hi-hi|) it is where the aspiration starts: 20-30 ms
    into the run, where the flow through the abducted glottis, rising with the lung pressure
    from t = 0, becomes turbulent; the sweep's onset_1_from_acoustic_s is then the /h/'s duration before
    the voice."""
    from scipy import signal as sps

    t_s = np.asarray(t_s)
    if t_s.size < 2:
        return float("nan")
    sr = 1.0 / float(t_s[1] - t_s[0])
    x = np.asarray(p_out_Pa, dtype=np.float64)
    if band_Hz < 0.45 * sr and x.size > 30:
        sos = sps.butter(4, band_Hz, "high", fs=sr, output="sos")
        x = sps.sosfiltfilt(sos, x, padlen=min(x.size - 1, 3 * (2 * sos.shape[0] + 1)))
    n = max(1, round(window_s * sr))
    hop = max(1, round(step_s * sr))
    if x.size < n:
        return float("nan")
    c = np.concatenate([[0.0], np.cumsum(x * x)])
    starts = np.arange(0, x.size - n + 1, hop)
    m = (c[starts + n] - c[starts]) / n
    if not np.any(m > 0):
        return float("nan")
    k = int(np.argmax(m >= m.max() * 10.0 ** (-range_dB / 10.0)))
    return float(t_s[0] + (starts[k] + 0.5 * n) / sr)


def f0_from_pressure(t_s, p_Pa, t0_s: float, t1_s: float, *, f_min_Hz: float = 50.0, f_max_Hz: float = 800.0) -> float:
    """F0 (Hz) of a pressure signal between t0_s and t1_s as a microphone and a phonetician would
    give it: Praat's autocorrelation pitch (Boersma 1993, through parselmouth, as synth compare
    uses it; 10 ms steps, ``f_min_Hz``-``f_max_Hz``), the median of its voiced frames.  NaN if
    none is voiced.  (A plain autocorrelation takes the first formant's ringing for the period
    on open vowels; Praat's path finder does not.)"""
    import parselmouth

    t = np.asarray(t_s, dtype=np.float64)
    sr = 1.0 / float(t[1] - t[0])
    i0, i1 = int(np.searchsorted(t, t0_s)), int(np.searchsorted(t, t1_s))
    x = np.asarray(p_Pa, dtype=np.float64)[i0:i1]
    if x.size < int(3 * sr / f_min_Hz) or not np.any(x):
        return float("nan")
    pitch = parselmouth.Sound(x, sampling_frequency=sr).to_pitch_ac(time_step=0.01, pitch_floor=f_min_Hz,
                                                                     pitch_ceiling=f_max_Hz)  # fmt: skip
    f = pitch.selected_array["frequency"]
    f = f[f > 0]
    return float(np.median(f)) if f.size else float("nan")


#: criterion levels of the contact quotient, as fractions of each cycle's min-to-max range: 25 %
#: (the level usually cited for Orlikoff 1991's CQ; his abstract does not give it), 35 % (the level of
#: issue 32's acceptance, whose "male EGG at 0.41-0.45" names no recording) and 3/7 (Howard 1995's
#: level for the closed quotient of the EGG)
CQ_LEVELS = {"25pct": 0.25, "35pct": 0.35, "3of7": 3.0 / 7.0}
#: the EGG measures of :func:`egg_measures`, per cycle
EGG_MEASURES = ("cq_25pct", "cq_35pct", "cq_3of7", "contact_index", "max_step", "levels")


#: results.csv's column of each EGG measure (the median over the voiced cycles): each name says its
#: definition (the criterion level, the 1 % of the period)
EGG_COLUMNS = {"cq_25pct": "contact_quotient_25pct", "cq_35pct": "contact_quotient_35pct",
               "cq_3of7": "contact_quotient_3of7", "contact_index": "contact_index_25pct",
               "max_step": "contact_max_step_1pct", "levels": "contact_levels_1pct"}  # fmt: skip


def egg_measures(t_s, contact_m2, stretches, *, index_level: float = 0.25, step_fraction: float = 0.01) -> dict:
    """The contact area measured as an electroglottogram is, cycle by cycle inside the voiced
    stretches: {name: array over the cycles} for the names of EGG_MEASURES.

    A cycle runs from one contact minimum to the next: from the start of one contact cycle (the
    last sample of the open phase, where contact is 0) to the start of the next.  Each is normalised
    from its minimum to its maximum, x = (c - min) / (max - min), as an EGG cycle is (its
    electrode-tissue baseline is unknown).  Then:

    * the contact quotients cq_25pct, cq_35pct and cq_3of7, the fraction of the cycle with x
      above the criterion level (CQ_LEVELS);
    * contact_index: Orlikoff (1991)'s contacting/decontacting index (C - D) / (C + D), C the
      time from the upward crossing of ``index_level`` (25 %, his criterion) to the peak, D from the
      peak to the downward crossing (negative: contact builds faster than it falls; male EGG
      -0.52 +- 0.08);
    * max_step: the largest change of x within ``step_fraction`` (1 %) of the cycle's period;
    * levels: the number of distinct values of round(x, 2) (the 1 % levels the cycle passes).
    """
    t_s = np.asarray(t_s)
    c = np.asarray(contact_m2)
    starts, _ = contact_cycles(t_s, c)
    i_start = np.searchsorted(t_s, starts)
    rows = {k: [] for k in EGG_MEASURES}
    for a, b, ta, tb in zip(i_start[:-1], i_start[1:], starts[:-1], starts[1:]):
        if not any(st.onset_s <= ta and tb <= st.offset_s for st in stretches):
            continue
        a0 = a - 1 if a > 0 else a  # the last open sample: the cycle's minimum
        seg = c[a0:b]
        lo, hi = seg.min(), seg.max()
        n = seg.size
        if hi <= lo or n < 10:
            continue
        x = (seg - lo) / (hi - lo)
        for name, level in CQ_LEVELS.items():
            rows[f"cq_{name}"].append(float(np.mean(x > level)))
        k = int(np.argmax(x))
        above = np.flatnonzero(x > index_level)
        up, down = above[0], above[-1]  # one contact episode per cycle
        cp, dp = k - up, down - k
        rows["contact_index"].append(float((cp - dp) / (cp + dp)) if cp + dp > 0 else float("nan"))
        lag = max(1, int(round(step_fraction * n)))
        rows["max_step"].append(float(np.max(np.abs(x[lag:] - x[:-lag]))))
        rows["levels"].append(float(np.unique(np.round(x, 2)).size))
    return {k: np.asarray(v, dtype=np.float64) for k, v in rows.items()}


#: adductor (TA, LCA) peaks closer than this belong to one adduction gesture (s): the two muscles'
#: bursts of one syllable (0-15 ms apart in the bundled case; one muscle's peaks are at least
#: 150 ms apart, :func:`peaks`)
GESTURE_GAP_S = 0.1


def adductor_gestures(peaks_s) -> list:
    """The adductor peaks (s) grouped into gestures, [[peak, ...], ...] in time order: a gap of
    GESTURE_GAP_S or more between two peaks starts a new gesture."""
    out = []
    for p in np.sort(np.asarray(peaks_s, dtype=float)):
        if out and p - out[-1][-1] < GESTURE_GAP_S:
            out[-1].append(float(p))
        else:
            out.append([float(p)])
    return out


def onset_from_gesture(onset_s: float, gestures) -> float:
    """A voice onset's time from its adduction gesture (s, signed): the gesture nearest the onset
    (by its span from first to last peak; the earlier on a tie); the onset minus the gesture's
    latest peak before it, or, when the onset precedes the whole gesture, minus its first peak
    (negative: voicing started before the adductors peaked).  NaN without gestures."""
    if not gestures:
        return float("nan")
    g = min(gestures, key=lambda g: max(g[0] - onset_s, 0.0, onset_s - g[-1]))
    before = [p for p in g if p < onset_s]
    return onset_s - (before[-1] if before else g[0])


def run_measures(signals: dict, *, pca_peaks_s=(), adductor_peaks_s=(), max_syllables: int = 8, stops=()) -> dict:
    """The measures of one run, from its own signals (see synth.sweep.experiments).

    Per syllable k (voiced stretch, 1-based): onset_k_s, offset_k_s; onset relative to its
    adduction gesture's TA/LCA peak (signed, :func:`onset_from_gesture`: negative where voicing
    starts before the adductors peak) and to the acoustic onset (:func:`acoustic_onset_s`);
    offset relative to the nearest PCA peak;
    devoiced_k_s (the interval after stretch k).  Per run: F0 (from the contact cycles'
    period, f0_Hz, and from p_out over the second half of the longest voiced stretch, f0_pout_Hz:
    :func:`f0_from_pressure`), SPL at the microphone over voiced stretches, maximum glottal angle
    and area, the contact area measured as an EGG is (:func:`egg_measures`, each the median over the
    voiced cycles, in the columns EGG_COLUMNS), the peak contact pressure at mid-length
    (contact_pressure_max_Pa), peak flow, maximum flow declination rate (max of -dU/dt), and
    whether phonation happened at all.  Per stop k of the
    score (``stops``: ((closing_s, release_s), ...)): vot_k_s and closure_voicing_k_s
    (:func:`stop_measures`).
    """
    t = np.asarray(signals["t_s"])
    st = voiced_stretches(t, signals["contact_area_m2"])
    out = {"phonation": bool(st), "n_voiced": len(st)}
    ac = acoustic_onset_s(t, signals["p_out_Pa"])
    out["acoustic_onset_s"] = ac
    pca = np.asarray(pca_peaks_s, dtype=float)
    gestures = adductor_gestures(adductor_peaks_s)
    devoiced = devoiced_intervals(st)
    for k in range(max_syllables):
        s = st[k] if k < len(st) else None
        n = k + 1
        out[f"onset_{n}_s"] = s.onset_s if s else float("nan")
        out[f"offset_{n}_s"] = s.offset_s if s else float("nan")
        out[f"onset_{n}_from_acoustic_s"] = s.onset_s - ac if s else float("nan")
        out[f"onset_{n}_from_adductor_peak_s"] = onset_from_gesture(s.onset_s, gestures) if s else float("nan")
        out[f"offset_{n}_from_pca_peak_s"] = (s.offset_s - pca[np.argmin(np.abs(pca - s.offset_s))]
                                               if s and pca.size else float("nan"))  # fmt: skip
        out[f"devoiced_{n}_s"] = devoiced[k][1] - devoiced[k][0] if k < len(devoiced) else float("nan")
    voiced = np.zeros(t.shape, dtype=bool)
    for s in st:
        voiced |= (t >= s.onset_s) & (t <= s.offset_s)
    p = np.asarray(signals["p_out_Pa"])
    out["f0_Hz"] = float(np.average([s.f0_Hz for s in st], weights=[s.n_cycles for s in st])) if st else float("nan")
    # F0 as a microphone gives it, over the second half of the longest voiced stretch
    longest = max(st, key=lambda s: s.duration_s) if st else None
    out["f0_pout_Hz"] = (f0_from_pressure(t, signals["p_out_Pa"], 0.5 * (longest.onset_s + longest.offset_s),
                                          longest.offset_s) if longest else float("nan"))  # fmt: skip
    out["spl_dB"] = float(10 * np.log10(np.mean(p[voiced] ** 2) / P_REF_PA**2)) if voiced.any() else float("nan")
    out["max_glottal_angle_deg"] = float(np.max(signals["glottal_angle_deg"]))
    out["max_glottal_area_m2"] = float(np.max(signals["glottal_area_m2"]))
    egg = egg_measures(t, signals["contact_area_m2"], st)
    for name, col in EGG_COLUMNS.items():  # the median over the voiced cycles (egg_measures defines each)
        out[col] = float(np.median(egg[name])) if egg[name].size else float("nan")
    u = np.asarray(signals["flow_m3_s"])
    du = np.asarray(signals["dflow_m3_s2"])
    out["peak_flow_m3_s"] = float(np.max(u[voiced])) if voiced.any() else float(np.max(u))
    pc = signals.get("contact_pressure_Pa")
    out["contact_pressure_max_Pa"] = float(np.max(np.asarray(pc)[voiced])) if pc is not None and voiced.any() else float("nan")
    out["mfdr_m3_s2"] = float(-np.min(du[voiced])) if voiced.any() else float("nan")
    unmeasured = [{"vot_s": float("nan"), "closure_voicing_s": float("nan")}] * len(stops)  # a run of one sample
    for k, m in enumerate(stop_measures(t, signals["contact_area_m2"], stops) if len(t) > 1 else unmeasured, 1):
        out[f"vot_{k}_s"], out[f"closure_voicing_{k}_s"] = m["vot_s"], m["closure_voicing_s"]
    return out
