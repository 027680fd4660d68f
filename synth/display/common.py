"""What every figure shares: a new Figure on an Agg canvas, and min/max decimation of long
signals.  Nothing here calls ``show()`` or touches pyplot's global state, so the figures are safe
in scripts, tests and notebooks alike (in a notebook, display the returned figure)."""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..colours import MUSCLE_COLOURS  # noqa: F401  (one table for the figures and the studio's page)


def figure(w: float, h: float, constrained: bool = True, dpi: int = 120) -> Figure:
    """A new Figure of ``w`` x ``h`` inches at ``dpi``, drawn on an Agg canvas."""
    fig = Figure(figsize=(w, h), constrained_layout=constrained, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def envelope(t, y, max_points=20000):
    """Min/max decimation so that long signals plot fast and keep their peaks."""
    n = y.shape[0]
    if n <= max_points:
        return np.asarray(t), np.asarray(y)
    k = int(np.ceil(n / (max_points / 2)))
    m = n // k
    yy = np.asarray(y[: m * k]).reshape(m, k)
    tt = np.asarray(t[: m * k]).reshape(m, k)[:, 0]
    lo, hi = yy.min(axis=1), yy.max(axis=1)
    return np.repeat(tt, 2), np.stack([lo, hi], axis=1).ravel()


def padded(lo, hi, margin=0.05):
    """matplotlib's default data margins (5 % each side)."""
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return -1.0, 1.0
    d = (hi - lo) * margin if hi > lo else (abs(lo) * margin or 1.0)
    return lo - d, hi + d
