"""The parametric laryngeal score of a fit without EMG.

The recording's voiced stretches (compare's Praat analysis) give the number of syllables K and
the first guess.  The five activations are built on a 1 kHz grid over the recording's length
from K voicing gestures, each a plateau with raised-cosine edges of ``transition_s`` (FIT.toml
[score], default 50 ms) centred on its adduction time ``a_k`` and abduction time ``b_k``::

    v_k(t) = rise(t - a_k) * (1 - rise(t - b_k)),   rise(x) = (1 + sin(pi * clip(x / T, -1/2, 1/2))) / 2
    V(t)   = min(1, sum_k v_k(t))
    PCA(t) = PCA_level * (1 - V(t))            abduction between the syllables and around them
    TA(t)  = sum_k TA_k * v_k(t)               each syllable's own adduction amplitude
    LCA(t) = LCA_level * V(t)                  adduction during the syllables
    CT(t)  = piecewise linear through the knots (t_kj, CT_kj), held before the first and after the last
    IA     = [score] IA (default 0.5), held

with three CT knots per voiced stretch, at its onset, middle and offset less LEAD_S (the knots'
times are fixed; their levels are fitted), so that F0 can rise and fall within a syllable;
and the lung pressure is piecewise linear through three knots, ``lungs.start_Pa``, ``lungs.mid_Pa``
and ``lungs.end_Pa``, at the first voiced stretch's onset, the middle of the voiced span and the
last stretch's offset (each less LEAD_S), held before and after (with the base configuration's
[lungs] onset ramp), so that it can rise and fall.  Parameters, their first guesses and bounds:

==========================  ==================================================  ========================
parameter                   first guess                                         bounds
==========================  ==================================================  ========================
score.onset_s.k             the k-th voiced stretch's onset less LEAD_S         first guess +- 0.1 s
score.offset_s.k            its offset less LEAD_S                              first guess +- 0.1 s
score.TA.k                  0.3                                                 [0, 1]
score.PCA                   0.4                                                 [0, 1]
score.LCA                   0.5                                                 [0, 1]
score.CT.k.on, .mid, .off   from the stretch's F0 at each knot (below)          [0, 1]
score.lungs.start_Pa        800 Pa                                              [200, 2500] Pa
score.lungs.mid_Pa, .end_Pa 800 Pa x the intensity's change (28 dB per decade)  [200, 2500] Pa
==========================  ==================================================  ========================

The CT knots' first guess is a rough inverse of the model's voice-control map: CT_REF (0.25) at
the median F0 of the recording's voiced frames, CT_PER_OCTAVE (0.75) more per octave above it
(measured on the model: with TA 0.5 and 800 Pa, CT from 0 to 0.7 raises the steady F0 by
0.86-0.94 octave at fold lengths of 14-20 mm), from the median F0 of the stretch's first, middle
and last third, clipped to [0, 1].  The pressure knots' first guess: the mean intensity of the
first, middle and last third of the voiced frames; the middle's and the last's change from the
first, at DB_PER_DECADE, each ratio clipped to [0.5, 2].

LEAD_S (40 ms) is about the posture's lag behind its activation (Titze & Hunter 2007's time
constants).  FIT.toml's ``parameters`` add factors of the sweep's language (e.g.
``glottis.rest_length_m``, the fold length) to these, applied to the base configuration by
synth.scenario.core.apply_factors; [start] and [bounds] may set any of them.
"""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import InputError
from . import config as fitcfg

LEAD_S = 0.04
GRID_HZ = 1000.0
TIME_RANGE_S = 0.1
#: SPL rises by about 28 dB per decade of subglottal pressure (8-9 dB per doubling; Titze 1994, ch. 10)
DB_PER_DECADE = 28.0
P0_PA = 800.0
CT_REF = 0.25
CT_PER_OCTAVE = 0.75
KNOTS = ("on", "mid", "off")


def ct_knot_guess(rec) -> list:
    """The first guess of the CT knots (the module docstring's): per voiced stretch of ``rec`` (a
    compare Side) the levels (on, mid, off); CT_REF where a third has no voiced frame."""
    f_all = rec.f0_Hz[rec.f0_Hz > 0]
    ref = float(np.median(f_all)) if f_all.size else 0.0
    out = []
    for a, b in rec.voiced_intervals_s:
        m = (rec.frame_t_s >= a) & (rec.frame_t_s <= b) & (rec.f0_Hz > 0)
        out.append([CT_REF if part.size == 0 or ref <= 0 else
                    float(np.clip(CT_REF + CT_PER_OCTAVE * math.log2(np.median(part) / ref), 0.0, 1.0))
                    for part in np.array_split(rec.f0_Hz[m], 3)])  # fmt: skip
    return out


def ct_knot_times(intervals_s) -> list:
    """The CT knots' times: per voiced stretch (a, b), its onset, middle and offset less LEAD_S."""
    return [[a - LEAD_S, 0.5 * (a + b) - LEAD_S, b - LEAD_S] for a, b in intervals_s]


def _first_guess(rec) -> dict:
    p_ratio = [1.0, 1.0]  # the middle's and the end's pressure over the start's
    voiced = rec.voiced_at(rec.intensity_t_s) if rec.intensity_t_s.size else np.zeros(0, dtype=bool)
    d = rec.intensity_dB[voiced] if voiced.any() else np.zeros(0)
    if d.size > 10:
        first, mid, last = (float(np.mean(p)) for p in np.array_split(d, 3))
        p_ratio = [float(np.clip(10 ** ((v - first) / DB_PER_DECADE), 0.5, 2.0)) for v in (mid, last)]
    return {"ct_knots": ct_knot_guess(rec), "p_ratio": p_ratio}


def pressure_knot_times(intervals_s) -> list:
    """The lung-pressure knots' times: the first stretch's onset, the voiced span's middle and the
    last stretch's offset, each less LEAD_S."""
    a, b = intervals_s[0][0], intervals_s[-1][1]
    return [a - LEAD_S, 0.5 * (a + b) - LEAD_S, b - LEAD_S]


def problem(fit: dict, rec, duration_s: float):
    """(problem, params) of a score fit of the recording ``rec`` (a compare Side)."""
    from ..scenario import config as cfgmod
    from ..scenario.core import refuse_emg_table

    raw = {}
    if fit["config"] == "bundled":
        raise InputError(f"{fit['origin']}: config = \"bundled\" is the bundled EMG's configuration; a fit without "
                         f"EMG takes a configuration without [emg]")  # fmt: skip
    if fit["config"]:
        raw = cfgmod.read_toml(fit["config"])
        refuse_emg_table(raw, fit["config"])
        raw.pop("activation", None)
    raw["duration_s"] = float(duration_s)
    cfg = cfgmod.resolve({k: v for k, v in raw.items()}, fit["origin"])
    guess = _first_guess(rec)
    extra = {}
    ivs = rec.voiced_intervals_s
    for k, (a, b) in enumerate(ivs, 1):
        on, off = a - LEAD_S, b - LEAD_S
        extra[f"score.onset_s.{k}"] = (on, on - TIME_RANGE_S, on + TIME_RANGE_S)
        extra[f"score.offset_s.{k}"] = (off, off - TIME_RANGE_S, off + TIME_RANGE_S)
        extra[f"score.TA.{k}"] = (0.3, 0.0, 1.0)
    extra["score.PCA"] = (0.4, 0.0, 1.0)
    extra["score.LCA"] = (0.5, 0.0, 1.0)
    for k, levels in enumerate(guess["ct_knots"], 1):
        for j, v in zip(KNOTS, levels):
            extra[f"score.CT.{k}.{j}"] = (v, 0.0, 1.0)
    extra["score.lungs.start_Pa"] = (P0_PA, 200.0, 2500.0)
    for j, r in zip(("mid", "end"), guess["p_ratio"]):
        extra[f"score.lungs.{j}_Pa"] = (float(np.clip(P0_PA * r, 200.0, 2500.0)), 200.0, 2500.0)
    names = fit["parameters"] or []
    for n in names:
        if n.startswith(("shift_s.", "gain.")):
            raise InputError(f"{fit['origin']}: parameters: {n}: time shifts and gains need an EMG (--emg)")
    params = fitcfg.resolve_parameters(fit, names, cfg, emg=False, extra=extra)
    info = {"syllables": len(ivs), "voiced_intervals_s": [list(v) for v in ivs], "first_guess": guess,
            "lead_s": LEAD_S, "ct_knot_times_s": ct_knot_times(ivs), "pressure_knot_times_s": pressure_knot_times(ivs),
            "transition_s": fit["score"]["transition_s"], "IA": fit["score"]["IA"]}
    prob = {"kind": "score", "base_raw": raw, "factor_names": list(names), "n_syllables": len(ivs),
            "duration_s": float(duration_s), "ct_knot_times_s": info["ct_knot_times_s"],
            "pressure_knot_times_s": info["pressure_knot_times_s"], "transition_s": fit["score"]["transition_s"],
            "IA": fit["score"]["IA"], "score_info": info}
    for side in ("low", "high"):  # the corners of the box must make valid runs
        cfgmod.resolve(_raw(prob, {p["name"]: p[side] for p in params}), fit["origin"])
    return prob, params


def _rise(x, width):
    return 0.5 * (1.0 + np.sin(np.pi * np.clip(x / width, -0.5, 0.5)))


def activations(problem: dict, values: dict):
    """(t_s, {muscle: array}) of the score with parameter ``values``."""
    T = problem["duration_s"]
    t = np.arange(int(math.floor(T * GRID_HZ)) + 1) / GRID_HZ
    w = problem["transition_s"]
    V = np.zeros_like(t)
    TA = np.zeros_like(t)
    for k in range(1, problem["n_syllables"] + 1):
        v = _rise(t - values[f"score.onset_s.{k}"], w) * (1.0 - _rise(t - values[f"score.offset_s.{k}"], w))
        V += v
        TA += values[f"score.TA.{k}"] * v
    V = np.minimum(V, 1.0)
    kt, kv = [], []
    for k, times in enumerate(problem["ct_knot_times_s"], 1):
        kt += list(times)
        kv += [values[f"score.CT.{k}.{j}"] for j in KNOTS]
    order = np.argsort(kt, kind="stable")
    ct = np.interp(t, np.asarray(kt)[order], np.asarray(kv)[order])
    levels = {"PCA": values["score.PCA"] * (1.0 - V), "TA": np.clip(TA, 0.0, 1.0), "LCA": values["score.LCA"] * V,
              "CT": ct,
              "IA": np.full_like(t, problem["IA"])}  # fmt: skip
    return t, levels


def _raw(problem: dict, values: dict) -> dict:
    from ..scenario.core import apply_factors

    raw = apply_factors(problem["base_raw"], {n: values[n] for n in problem["factor_names"]}, emg=False, origin="fit")
    T = problem["duration_s"]
    levels = [values[f"score.lungs.{j}_Pa"] for j in ("start", "mid", "end")]
    pts = [[0.0, levels[0]]] + [[float(t), v] for t, v in zip(problem["pressure_knot_times_s"], levels) if 0.0 < t < T]
    raw.setdefault("lungs", {})["pressure_Pa"] = pts + [[T, levels[-1]]]
    return raw


def scenario(problem: dict, values: dict):
    """The synth.scenario.core.Scenario of the score with parameter ``values``."""
    from ..scenario.core import Scenario

    t, levels = activations(problem, values)
    return Scenario.from_activations(t, levels, config=_raw(problem, values))
