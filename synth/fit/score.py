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
    CT(t)  = CT_start + (CT_end - CT_start) t / duration      a linear CT contour
    IA     = [score] IA (default 0.5), held

and the lung pressure is a linear contour from ``lungs.start_Pa`` to ``lungs.end_Pa`` (with the base
configuration's [lungs] onset ramp).  Parameters, their first guesses and bounds:

==========================  ==================================================  ========================
parameter                   first guess                                         bounds
==========================  ==================================================  ========================
score.onset_s.k             the k-th voiced stretch's onset less LEAD_S         first guess +- 0.1 s
score.offset_s.k            its offset less LEAD_S                              first guess +- 0.1 s
score.TA.k                  0.3                                                 [0, 1]
score.PCA                   0.4                                                 [0, 1]
score.LCA                   0.5                                                 [0, 1]
score.CT.start, .end        0.2, and the F0 trend: +0.3 per octave at the end   [0, 1]
score.lungs.start_Pa, .end  800 Pa, and the intensity trend (28 dB per decade)  [200, 2500] Pa
==========================  ==================================================  ========================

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


def _first_guess(rec) -> dict:
    f0 = rec.f0_Hz[rec.f0_Hz > 0]
    ct_slope = 0.0
    if f0.size > 10:
        n = max(1, f0.size // 3)
        ct_slope = float(np.clip(0.3 * math.log2(np.median(f0[-n:]) / np.median(f0[:n])), -0.5, 0.5))
    p_ratio = 1.0
    voiced = rec.voiced_at(rec.intensity_t_s) if rec.intensity_t_s.size else np.zeros(0, dtype=bool)
    d = rec.intensity_dB[voiced] if voiced.any() else np.zeros(0)
    if d.size > 10:
        n = max(1, d.size // 3)
        p_ratio = float(np.clip(10 ** ((np.mean(d[-n:]) - np.mean(d[:n])) / DB_PER_DECADE), 0.5, 2.0))
    return {"ct_slope": ct_slope, "p_ratio": p_ratio}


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
    ct0 = 0.2
    extra["score.CT.start"] = (ct0, 0.0, 1.0)
    extra["score.CT.end"] = (float(np.clip(ct0 + guess["ct_slope"], 0.0, 1.0)), 0.0, 1.0)
    extra["score.lungs.start_Pa"] = (P0_PA, 200.0, 2500.0)
    extra["score.lungs.end_Pa"] = (float(np.clip(P0_PA * guess["p_ratio"], 200.0, 2500.0)), 200.0, 2500.0)
    names = fit["parameters"] or []
    for n in names:
        if n.startswith(("shift_s.", "gain.")):
            raise InputError(f"{fit['origin']}: parameters: {n}: time shifts and gains need an EMG (--emg)")
    params = fitcfg.resolve_parameters(fit, names, cfg, emg=False, extra=extra)
    prob = {"kind": "score", "base_raw": raw, "factor_names": list(names), "n_syllables": len(ivs),
            "duration_s": float(duration_s), "transition_s": fit["score"]["transition_s"], "IA": fit["score"]["IA"],
            "score_info": {"syllables": len(ivs), "voiced_intervals_s": [list(v) for v in ivs], "first_guess": guess,
                           "lead_s": LEAD_S, "transition_s": fit["score"]["transition_s"], "IA": fit["score"]["IA"]}}
    corners = [{p["name"]: p[s] for p in params} for s in ("low", "high")]
    for c in corners:  # the corners of the box must make valid runs
        cfgmod.resolve(_raw(prob, c), fit["origin"])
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
    levels = {"PCA": values["score.PCA"] * (1.0 - V), "TA": np.clip(TA, 0.0, 1.0), "LCA": values["score.LCA"] * V,
              "CT": values["score.CT.start"] + (values["score.CT.end"] - values["score.CT.start"]) * t / T,
              "IA": np.full_like(t, problem["IA"])}  # fmt: skip
    return t, levels


def _raw(problem: dict, values: dict) -> dict:
    from ..scenario.core import apply_factors

    raw = apply_factors(problem["base_raw"], {n: values[n] for n in problem["factor_names"]}, emg=False, origin="fit")
    raw.setdefault("lungs", {})["pressure_Pa"] = [[0.0, values["score.lungs.start_Pa"]],
                                                  [problem["duration_s"], values["score.lungs.end_Pa"]]]
    return raw


def scenario(problem: dict, values: dict):
    """The synth.scenario.core.Scenario of the score with parameter ``values``."""
    from ..scenario.core import Scenario

    t, levels = activations(problem, values)
    return Scenario.from_activations(t, levels, config=_raw(problem, values))
