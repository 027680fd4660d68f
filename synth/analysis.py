"""Measures taken from a simulation's own signals (no pitch tracker needed: the model knows when
its folds touch).

Voicing is defined from vocal-fold contact, as an electroglottograph would see it: a *cycle* is a
contact episode (contact area > 0) followed by the folds parting; a *voiced stretch* is a run of
at least ``min_cycles`` cycles whose contact episodes start no more than ``max_period_s`` apart.
Voice onset is the start of the stretch's first contact episode, voice offset the end of its
last one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_PERIOD_S = 1 / 60.0  # F0 down to 60 Hz
MIN_CYCLES = 3


@dataclass(frozen=True)
class VoicedStretch:
    onset_s: float
    offset_s: float
    n_cycles: int
    f0_Hz: float  # mean F0 from the contact-episode period

    @property
    def duration_s(self) -> float:
        return self.offset_s - self.onset_s


def contact_episodes(t_s: np.ndarray, contact_m2: np.ndarray):
    """(start times, end times) of the runs where the folds touch."""
    c = np.asarray(contact_m2) > 0
    if not c.any():
        return np.zeros(0), np.zeros(0)
    d = np.diff(c.astype(np.int8))
    starts = np.flatnonzero(d == 1) + 1
    ends = np.flatnonzero(d == -1) + 1
    if c[0]:
        starts = np.concatenate([[0], starts])
    if c[-1]:
        ends = np.concatenate([ends, [c.size]])
    return np.asarray(t_s)[starts], np.asarray(t_s)[ends - 1]


def voiced_stretches(t_s, contact_m2, *, max_period_s: float = MAX_PERIOD_S, min_cycles: int = MIN_CYCLES):
    """Voiced stretches (see the module docstring); a contact that never parts is no cycle."""
    t_s = np.asarray(t_s)
    starts, ends = contact_episodes(t_s, contact_m2)
    if starts.size and ends[-1] >= t_s[-1]:  # still in contact at the end of the run: not parted
        starts, ends = starts[:-1], ends[:-1]
    out = []
    i = 0
    while i < starts.size:
        j = i
        while j + 1 < starts.size and starts[j + 1] - starts[j] <= max_period_s:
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
    from scipy.signal import find_peaks

    t_s = np.asarray(t_s)
    dt = float(np.median(np.diff(t_s)))
    idx, _ = find_peaks(np.asarray(x), distance=max(1, int(min_separation_s / dt)), height=min_height)
    return t_s[idx], np.asarray(x)[idx]
