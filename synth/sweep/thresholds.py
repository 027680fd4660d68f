"""Phonation threshold pressure against the prephonatory gap (Titze 1988; Lucero 1998, 1999).

The posture of a configuration (the modal one by default) with the vocal-process half-gap xi02
held at a value (``[posture] hold_xi02_m``), and the lung pressure ramped up and down at a fixed
rate: the onset threshold is the lung pressure at the first of ``cycles`` consecutive contact
cycles on the way up, the offset threshold the pressure at the last of ``cycles`` on the way down
(voicing as synth.measures.analysis defines it).  A gap that does not phonate below the ramp's top gives
an onset of +inf and an offset of NaN.

    >>> from synth import thresholds
    >>> curve = thresholds.threshold_curve([0.0, 0.4e-3, 1e-3])     # doctest: +SKIP
"""

from __future__ import annotations

import numpy as np

from ..engine import pipeline
from ..measures import analysis
from ..scenario import config

def threshold_Pa(xi02_m: float, *, activation: dict | None = None, ramp_Pa_s: float = 1000.0, p_max_Pa: float = 2000.0,
                 cycles: int = 5, vowel: str = "i", glottis: dict | None = None, tract: dict | None = None):
    """(onset, offset) thresholds in Pa for one held gap (see the module docstring)."""
    T = p_max_Pa / ramp_Pa_s
    cfg = config.resolve({
        "duration_s": 2 * T, "vowel": vowel,
        "lungs": {"pressure_Pa": [[0.0, 0.0], [T, p_max_Pa], [2 * T, 0.0]], "onset_s": 0.0},
        "activation": activation or config.MODAL_ACTIVATION,
        "posture": {"hold_xi02_m": float(xi02_m), "start": "settled"}, "glottis": glottis or {}, "tract": tract or {},
    })  # fmt: skip
    res = pipeline.synthesize(cfg, signals=["t_s", "contact_area_m2"])
    s, e = analysis.contact_cycles(res["t_s"], res["contact_area_m2"])
    def p(t):
        return float(np.interp(t, [0.0, T, 2 * T], [0.0, p_max_Pa, 0.0]))
    n = cycles - 1
    runs = [k for k in range(len(s) - n) if np.all(s[k + 1:k + cycles] - e[k:k + n] < analysis.MAX_GAP_S)]
    up = [k for k in runs if s[k] < T]
    down = [k + n for k in runs if s[k + n] > T]
    return (p(s[up[0]]) if up else np.inf), (p(e[down[-1]]) if down else np.nan)


def threshold_curve(gaps_m, **kw) -> dict:
    """Onset and offset thresholds (Pa) for each gap (m): {"xi02_m", "onset_Pa", "offset_Pa"}."""
    gaps = np.asarray(gaps_m, dtype=np.float64)
    th = np.array([threshold_Pa(g, **kw) for g in gaps]).reshape(-1, 2)
    return {"xi02_m": gaps, "onset_Pa": th[:, 0], "offset_Pa": th[:, 1]}
