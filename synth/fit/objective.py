"""The fit's objective, built from ``synth compare``'s measures (synth.measures.compare).

Each evaluation simulates the run, analyses its radiated pressure with compare's Praat analysis
(:func:`synth.measures.compare.analyse`, the same time step; the pitch range of FIT.toml's
``pitch_range_Hz``, default compare's 60-600 Hz, for the target and every simulation alike) and
measures it against the target with :func:`synth.measures.compare.compare_sides` with the re-alignment OFF (lag 0):
the simulation is on the target's clock (an EMG's times are the recording's, and a delay must not
be absorbed by a shift; without EMG the gesture times are themselves fitted).

The objective is ``sum(weight_k * term_k**2)`` over six dimensionless terms, each the measure
divided by a scale of about what one would call a small misfit (so that a term of 1 is "close"):

============  ==========================================================================  ======
term          measure                                                                     scale
============  ==========================================================================  ======
timing        RMS of the onset and offset differences of the paired voiced intervals      5 ms
f0            F0 RMSE over the frames voiced in both (cents)                              50 c
intensity     1 - the intensity contours' correlation                                     0.05
level         RMS intensity difference (dB) over the target's frames above its floor      2 dB
voicing       1 - the frame-by-frame voicing agreement                                    0.02
spectrum      log-spectral distance of the long-term spectra (dB)                         3 dB
============  ==========================================================================  ======

Robustness: a missing voiced stretch costs, it never crashes.  A recorded interval with no
simulated partner, and a simulated one with none, count as an onset and an offset each missed by
``MISSED_S`` (0.1 s); no frame voiced in both costs ``MISSED_F0_CENTS`` (an octave); a correlation
or agreement that cannot be computed (a flat or empty contour) costs its worst value (r = -1,
agreement 0).  Every term is capped at ``TERM_CAP``, and a run that fails (a diverged simulation)
costs :data:`FAILED`, above any measured objective, so that the optimiser steps away from it.
The level term exists only where the target's absolute level is known: a ``synth run`` folder
(signals.npz in Pa, or audio.wav with run.json's full scale); a recording gives only the level's
contour (the intensity term).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..exceptions import InputError

SCALES = {"timing": 0.005, "f0": 50.0, "intensity": 0.05, "level": 2.0, "voicing": 0.02, "spectrum": 3.0}
TERMS = tuple(SCALES)
MISSED_S = 0.1
MISSED_F0_CENTS = 1200.0
TERM_CAP = 50.0
#: frames "above the noise floor": at least FLOOR_ABOVE_P10_DB over the 10th percentile of the
#: target's intensity and within FLOOR_BELOW_MAX_DB of its maximum
FLOOR_ABOVE_P10_DB = 10.0
FLOOR_BELOW_MAX_DB = 40.0


def load_target(path, span_s=None):
    """(samples, rate, name, absolute) of TARGET: a recording (a WAV or any file libsndfile reads,
    ``span_s`` = [start, end] cuts it) or a ``synth run`` folder, whose level is absolute (Pa)."""
    from ..measures.compare import read_audio

    p = Path(path)
    absolute = False
    if p.is_dir():
        if (p / "signals.npz").exists():
            absolute = True
        elif (p / "audio.wav").exists() and (p / "run.json").exists():
            x, sr, name = read_audio(p / "audio.wav")
            import corpora.files

            try:
                text = corpora.files.read_capped(p / "run.json", max_bytes=64 * 1024 * 1024, what="run.json")
                fs = float(json.loads(text.decode("utf-8"))["audio"]["full_scale_Pa"])
            except corpora.ParameterError as exc:
                raise InputError(str(exc)) from None
            except (OSError, ValueError, KeyError, TypeError, RecursionError):
                raise InputError(f"{p / 'run.json'}: no audio.full_scale_Pa; cannot give the target's level") from None
            x, absolute = x * fs, True
    if not absolute or (p / "signals.npz").exists():
        x, sr, name = read_audio(p)
    if span_s is not None:
        a, b = span_s
        if not (0 <= a < b <= x.size / sr + 1e-9):
            raise InputError(f"{name}: span_s = [{a:g}, {b:g}]: outside the recording (0 to {x.size / sr:.3f} s)")
        x = x[int(round(a * sr)):int(round(b * sr))]
    return x, sr, name, absolute


def pitch_kwargs(problem: dict) -> dict:
    """compare.analyse's pitch range for the simulated side: the target's (problem["pitch_range_Hz"])."""
    r = problem.get("pitch_range_Hz")
    return {} if r is None else {"pitch_floor_Hz": r[0], "pitch_ceiling_Hz": r[1]}


def floor_mask(side) -> np.ndarray:
    """The target's intensity frames above its noise floor (see the module constants)."""
    d = side.intensity_dB
    if d.size == 0:
        return np.zeros(0, dtype=bool)
    floor = max(np.percentile(d, 10) + FLOOR_ABOVE_P10_DB, d.max() - FLOOR_BELOW_MAX_DB)
    return d >= floor


def _above_floor(sim, rec):
    """(simulated, target) intensity (dB) at the target's frames above its floor within the
    simulation's span (lag 0); empty where either has no frames."""
    if not (sim.intensity_t_s.size and rec.intensity_t_s.size):
        return np.zeros(0), np.zeros(0)
    m = floor_mask(rec)
    t = rec.intensity_t_s[m]
    ok = (t >= sim.intensity_t_s[0]) & (t <= sim.intensity_t_s[-1])
    return np.interp(t[ok], sim.intensity_t_s, sim.intensity_dB), rec.intensity_dB[m][ok]


def _level_rms_dB(sim, rec) -> float:
    """RMS intensity difference over the target's frames above its floor (lag 0)."""
    a, b = _above_floor(sim, rec)
    return float(np.sqrt(np.mean((a - b) ** 2))) if a.size else math.inf


def intensity_correlation_above_floor(sim, rec) -> float:
    """The intensity contours' correlation over the target's frames above its floor (lag 0)."""
    a, b = _above_floor(sim, rec)
    return float(np.corrcoef(a, b)[0, 1]) if a.size > 2 and a.std() > 0 and b.std() > 0 else float("nan")


def measures(sim, rec) -> dict:
    """compare's measures of ``sim`` against ``rec`` with the re-alignment off."""
    from ..measures.compare import compare_sides

    return compare_sides(sim, rec, lag_s=0.0)


def terms(m: dict, sim, rec, *, absolute: bool) -> dict:
    """The objective's dimensionless terms from compare's measures ``m`` (each term's uncapped
    measure too, as raw_TERM)."""
    n_pairs = len(m["pairs"])
    n_missed = (len(sim.voiced_intervals_s) - n_pairs) + (len(rec.voiced_intervals_s) - n_pairs)
    d = np.asarray(list(m["onset_differences_s"]) + list(m["offset_differences_s"]), dtype=float)
    n_events = d.size + 2 * n_missed
    timing = math.sqrt((float(np.sum(d**2)) + 2 * n_missed * MISSED_S**2) / n_events) if n_events else 0.0
    f0 = m["f0_rmse_cents"] if m["f0_rmse_cents"] is not None else MISSED_F0_CENTS
    r = m["intensity_correlation"]
    intensity = 1.0 - (r if math.isfinite(r) else -1.0)
    agreement = m["voicing_agreement"]
    voicing = 1.0 - (agreement if math.isfinite(agreement) else 0.0)
    lsd = m["log_spectral_distance_dB"]
    raw = {"timing": timing, "f0": float(f0), "intensity": intensity,
           "level": _level_rms_dB(sim, rec) if absolute else 0.0, "voicing": voicing,
           "spectrum": float(lsd) if math.isfinite(lsd) else math.inf}
    out = {k: min(TERM_CAP, raw[k] / SCALES[k]) for k in TERMS}
    out.update({f"raw_{k}": raw[k] for k in TERMS})
    out["missed_intervals"] = n_missed
    return out


#: the objective of an evaluation that failed: above any measured objective (every term capped)
def failed(weights: dict) -> float:
    return 2.0 * TERM_CAP**2 * sum(weights.values())


def total(t: dict, weights: dict) -> float:
    return float(sum(weights[k] * t[k] ** 2 for k in TERMS))
