"""The few signal-processing pieces a run needs: Butterworth design as second-order sections,
causal and zero-phase filtering, and peak picking.

They follow ``scipy.signal`` (butter, sosfilt, sosfilt_zi, sosfiltfilt, find_peaks), which
``tests/test_filters.py`` checks them against, but importing ``scipy.signal`` costs most of a
second in every process (every ``synth run``, every Dask worker), about as long as the whole
bundled run; the synthesis path therefore uses these.  ``synth compare`` still uses scipy.signal.

Design (Butterworth 1930; the bilinear transform with pre-warping, e.g. Oppenheim & Schafer
sec. 7.1): analog prototype poles p_k = -exp(i pi m / 2N), m = -N+1, -N+3, ..., N-1, shifted
to the band (low-pass: p wo; band-pass: p bw/2 +- sqrt((p bw/2)^2 - wo^2), N zeros at s = 0),
mapped by z = (4 + s)/(4 - s) (sampling rate 2 in normalised units), the zeros at infinity
going to z = -1.  Conjugate poles are grouped into sections with one zero pair each (the
pairing changes only roundoff, not the filter) and the gain goes to the first section.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


def butter_sos(order: int, cutoff_Hz, btype: str, fs_Hz: float) -> np.ndarray:
    """Digital Butterworth filter (``btype`` "lowpass" with one cutoff, "bandpass" with two) as
    second-order sections, rows (b0, b1, b2, 1, a1, a2)."""
    if btype not in ("lowpass", "bandpass"):
        raise ValueError(f"btype {btype!r}: lowpass or bandpass")
    wn = 2.0 * np.atleast_1d(np.asarray(cutoff_Hz, dtype=np.float64)) / fs_Hz
    if np.any(wn <= 0) or np.any(wn >= 1):
        raise ValueError(f"cutoff {cutoff_Hz} Hz must lie between 0 and the Nyquist frequency {fs_Hz / 2} Hz")
    warped = 4.0 * np.tan(np.pi * wn / 2.0)  # pre-warped analog frequencies (fs = 2)
    m = np.arange(-order + 1, order, 2)
    p = -np.exp(1j * np.pi * m / (2 * order))  # unit-cutoff analog prototype, no zeros, gain 1
    if btype == "lowpass":
        (wo,) = warped
        p = p * wo
        k = wo**order
        z = np.zeros(0)
    else:
        w1, w2 = warped
        bw, wo = w2 - w1, math.sqrt(w1 * w2)
        pl = p * bw / 2.0
        root = np.sqrt(pl * pl - wo * wo)
        p = np.concatenate([pl + root, pl - root])
        z = np.zeros(order)
        k = bw**order
    # bilinear transform
    zd = (4.0 + z) / (4.0 - z)
    pd = (4.0 + p) / (4.0 - p)
    k = k * np.real(np.prod(4.0 - z) / np.prod(4.0 - p))
    zd = np.concatenate([zd, -np.ones(pd.size - zd.size)])
    return _zpk_to_sos(zd, pd, k)


def _zpk_to_sos(z, p, k) -> np.ndarray:
    """Sections of conjugate (or real) pole pairs, each with a pair of the (real) zeros."""
    zr = np.sort(np.real(z))
    upper = p[np.imag(p) > 1e-14]
    real = np.sort(np.real(p[np.abs(np.imag(p)) <= 1e-14]))
    pairs = [(q, np.conj(q)) for q in upper[np.argsort(-np.abs(upper))]]
    pairs += [(real[i], real[i + 1]) for i in range(0, real.size - 1, 2)]
    if real.size % 2:
        pairs.append((real[-1], 0.0))
    n = len(pairs)
    if zr.size != 2 * n:  # a first-order section: pad its second zero at the origin
        zr = np.concatenate([zr, np.zeros(2 * n - zr.size)])
    # pair a zero at +1 with one at -1 when both exist, so each band-pass section has zero DC and
    # zero Nyquist gain
    zeros = list(zr)
    sos = np.zeros((n, 6))
    for s, (p1, p2) in enumerate(pairs):
        za, zb = zeros.pop(0), zeros.pop(-1)
        sos[s, :3] = [1.0, -(za + zb), za * zb]
        sos[s, 3:] = [1.0, -np.real(p1 + p2), np.real(p1 * p2)]
    sos[0, :3] *= k
    return sos


@njit(cache=True, nogil=True)
def _sosfilt(sos, x, zi, y):
    """Direct form II transposed, section by section (scipy.signal.sosfilt); zi (n, 2) is
    updated in place."""
    n_sec = sos.shape[0]
    for i in range(x.shape[0]):
        v = x[i]
        for s in range(n_sec):
            out = sos[s, 0] * v + zi[s, 0]
            zi[s, 0] = sos[s, 1] * v - sos[s, 4] * out + zi[s, 1]
            zi[s, 1] = sos[s, 2] * v - sos[s, 5] * out
            v = out
        y[i] = v


def sosfilt(sos, x, zi=None):
    """Filter x by the sections; with ``zi`` (n, 2) returns (y, final state), like scipy."""
    sos = np.ascontiguousarray(sos, dtype=np.float64)
    x = np.ascontiguousarray(x, dtype=np.float64)
    state = np.zeros((sos.shape[0], 2)) if zi is None else np.array(zi, dtype=np.float64)
    y = np.empty_like(x)
    _sosfilt(sos, x, state, y)
    return y if zi is None else (y, state)


def sosfilt_zi(sos) -> np.ndarray:
    """Initial state for the step response's steady state (scipy.signal.sosfilt_zi): each
    section's lfilter_zi, solving (I - A^T) zi = b[1:] - a[1:] b0, scaled by the DC gain of the
    sections before it."""
    zi = np.empty((sos.shape[0], 2))
    scale = 1.0
    for s, (b0, b1, b2, a0, a1, a2) in enumerate(np.asarray(sos, dtype=np.float64)):
        m = np.array([[1.0 + a1, -1.0], [a2, 1.0]])
        zi[s] = scale * np.linalg.solve(m, np.array([b1 - a1 * b0, b2 - a2 * b0]))
        scale *= (b0 + b1 + b2) / (a0 + a1 + a2)
    return zi


def sosfiltfilt(sos, x, padlen: int) -> np.ndarray:
    """Zero-phase filtering (scipy.signal.sosfiltfilt with padtype "odd"): forward and back,
    over x extended at each end by ``padlen`` samples reflected through its end value."""
    x = np.asarray(x, dtype=np.float64)
    if padlen >= x.size:
        raise ValueError(f"padlen {padlen} must be shorter than the signal ({x.size} samples)")
    if padlen > 0:
        ext = np.concatenate([2 * x[0] - x[padlen:0:-1], x, 2 * x[-1] - x[-2 : -(padlen + 2) : -1]])
    else:
        ext = x
    zi = sosfilt_zi(sos)
    y, _ = sosfilt(sos, ext, zi * ext[0])
    y, _ = sosfilt(sos, y[::-1], zi * y[-1])
    y = y[::-1]
    return np.ascontiguousarray(y[padlen : y.size - padlen] if padlen > 0 else y)


def find_peaks(x, *, distance: float = 1, height: float | None = None) -> np.ndarray:
    """Indices of the local maxima of x (a flat top counts once, at its middle), at least
    ``height`` high, thinned so that no two are closer than ``distance`` samples, higher ones
    first (scipy.signal.find_peaks with ``distance`` and ``height``)."""
    x = np.asarray(x, dtype=np.float64)
    n = x.size
    peaks = []
    i = 1
    while i < n - 1:
        if x[i - 1] < x[i]:
            ahead = i + 1
            while ahead < n - 1 and x[ahead] == x[i]:
                ahead += 1
            if x[ahead] < x[i]:
                peaks.append((i + ahead - 1) // 2)
                i = ahead
        i += 1
    peaks = np.array(peaks, dtype=np.intp)
    if height is not None:
        peaks = peaks[x[peaks] >= height]
    d = math.ceil(distance)
    if d > 1 and peaks.size > 1:
        keep = np.ones(peaks.size, dtype=bool)
        for j in np.argsort(x[peaks])[::-1]:
            if keep[j]:  # drop the peaks nearer than d to it (peaks ascend: those in [lo, hi))
                lo, hi = np.searchsorted(peaks, [peaks[j] - d + 1, peaks[j] + d])
                keep[lo:hi] = False
                keep[j] = True
        peaks = peaks[keep]
    return peaks
