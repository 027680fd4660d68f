"""What compare and vot share of their Praat analyses: the frame step, the pitch range, and the
voiced runs of a frame track."""

from __future__ import annotations

import numpy as np

TIME_STEP_S = 0.001
PITCH_FLOOR_HZ = 60.0
PITCH_CEILING_HZ = 600.0


def voiced_runs(t, v, merge_gap, min_len, step) -> list:
    """[(start_s, end_s)] of the runs of frames where ``v`` is true (frames at times ``t``, each
    ``step`` long), runs closer than ``merge_gap`` merged, those shorter than ``min_len`` dropped."""
    d = np.diff(np.r_[0, v.astype(np.int8), 0])
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1
    runs = [(t[a] - step / 2, t[b] + step / 2) for a, b in zip(starts, ends)]
    return [(float(a), float(b)) for a, b in merged_runs(runs, merge_gap) if b - a >= min_len]


def merged_runs(runs, merge_gap) -> list:
    """[[start, end]] of the runs (start, end), in time order, those closer than ``merge_gap``
    joined."""
    out = []
    for a, b in runs:
        if out and a - out[-1][1] <= merge_gap:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return out
