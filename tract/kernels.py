"""Numba kernels of the Kelly-Lochbaum wave-reflection tract (Story 1995 / LeTalker).

Both tubes (supraglottal: glottis -> lips; subglottal: glottis -> lungs) are indexed from the
glottis: section 0 touches the glottis.  ``out_w[k]`` is the pressure wave in section k that
travels away from the glottis, ``in_w[k]`` the one that travels towards it; pressure is
out + in and volume velocity away from the glottis A (out - in) / (rho c).

Timing (S1995): sections are dz = c / (2 fs) long, so a wave crosses one section in half a
sample.  Junction j joins sections j - 1 and j (junction 0 is the glottis, junction N the far
end).  In each sample the even junctions scatter in the first half-step and the odd ones in the
second: a junction's inputs were written by its neighbours in the previous half-step, so every
junction is evaluated once per sample (the checkerboard sublattice of the lattice, which is all
that is needed).

Scattering at junction j (pressure waves), r = (A_{j-1} - A_j)/(A_{j-1} + A_j):
    f = alpha_{j-1} out[j-1],  b = alpha_j in[j],  psi = r (f - b)
    in[j-1] = b + psi,  out[j] = f + psi
which conserves pressure and volume velocity (and hence energy when alpha = 1).

Layout: a half-step touches only the junctions of one parity, and a junction of parity p reads
the out-wave of the section on its left and the in-wave of the one on its right and writes the
other two.  The waves are therefore kept split by section parity, ``w`` (4, M) with rows
W_OE = out[0::2], W_OO = out[1::2], W_IE = in[0::2], W_IO = in[1::2] (M = ceil(N / 2)), and the
coefficients likewise, ``co`` (4, M) with rows C_RE = refl[0::2], C_RO = refl[1::2],
C_AE = alpha[0::2], C_AO = alpha[1::2]: each half-step is then one unit-stride loop that reads
two rows and writes the other two with unit-stride vector loads and stores (the interleaved
stride-2 loop was vectorised too, but through shuffles of strided data, at more than twice the
cost per sample).  :func:`split` and :func:`merge` convert.
"""

from __future__ import annotations

import math

from numba import njit

LIPS_RADIATION = 0
LIPS_OPEN = 1  # ideal open end, reflection -1 (for the analytic checks)
LIPS_CLOSED = 2  # rigid end, reflection +1 (for the energy check)


@njit(cache=True)
def reflection_coefficients(area, out):
    """out[j] = (A[j-1] - A[j]) / (A[j-1] + A[j]) for j = 1..N-1; out[0] = 0."""
    out[0] = 0.0
    for j in range(1, area.shape[0]):
        out[j] = (area[j - 1] - area[j]) / (area[j - 1] + area[j])


@njit(cache=True)
def attenuation(area, dz_m, k_loss, out):
    """Per-section wave attenuation alpha = 1 - k dz / sqrt(A) (A2022's simple wall loss;
    S1995 uses the same 1/sqrt(A) form).  k = 0 gives a lossless tube."""
    for j in range(area.shape[0]):
        a = 1.0 - k_loss * dz_m / math.sqrt(area[j])
        out[j] = a if a > 0.0 else 0.0


# rows of the split wave array w and the split coefficient array co
W_OE, W_OO, W_IE, W_IO = 0, 1, 2, 3
C_RE, C_RO, C_AE, C_AO = 0, 1, 2, 3


def split(x_even_odd_source):
    """(N,) -> (2, ceil(N/2)): rows x[0::2] and x[1::2] (the odd row padded with a zero)."""
    import numpy as np

    x = np.asarray(x_even_odd_source, dtype=np.float64)
    m = (x.size + 1) // 2
    out = np.zeros((2, m))
    out[0, :] = x[0::2]
    out[1, :x.size // 2] = x[1::2]
    return out


def merge(rows, n):
    """Inverse of :func:`split`: (2, M) -> (N,)."""
    import numpy as np

    x = np.empty(n)
    x[0::2] = rows[0, :(n + 1) // 2]
    x[1::2] = rows[1, :n // 2]
    return x


def split_coefficients(refl, alpha):
    """co (4, M) of a tube from its refl (N,) and alpha (N,)."""
    import numpy as np

    return np.ascontiguousarray(np.concatenate([split(refl), split(alpha)]))


def split_waves(out_w, in_w):
    """w (4, M) from the out- and in-waves (N,) of a tube."""
    import numpy as np

    return np.ascontiguousarray(np.concatenate([split(out_w), split(in_w)]))


def merge_waves(w, n):
    """(out_w, in_w), each (N,), from w (4, M)."""
    return merge(w[0:2], n), merge(w[2:4], n)


@njit(cache=True, inline="always")
def scatter_even(w, co, n):
    """Scatter the inner junctions j = 2, 4, ... <= n - 1 of a tube of n sections (in place)."""
    for i in range(1, (n + 1) // 2):  # junction 2i joins sections 2i - 1 (odd, i - 1) and 2i (even, i)
        f = co[C_AO, i - 1] * w[W_OO, i - 1]
        b = co[C_AE, i] * w[W_IE, i]
        psi = co[C_RE, i] * (f - b)
        w[W_IO, i - 1] = b + psi
        w[W_OE, i] = f + psi


@njit(cache=True, inline="always")
def scatter_odd(w, co, n):
    """Scatter the inner junctions j = 1, 3, ... <= n - 1 of a tube of n sections (in place)."""
    for i in range(n // 2):  # junction 2i + 1 joins sections 2i (even, i) and 2i + 1 (odd, i)
        f = co[C_AE, i] * w[W_OE, i]
        b = co[C_AO, i] * w[W_IO, i]
        psi = co[C_RO, i] * (f - b)
        w[W_IE, i] = b + psi
        w[W_OO, i] = f + psi


@njit(cache=True)
def scatter(w, co, n, parity):
    """Scatter every inner junction of the given parity (0: even, 1: odd) in place."""
    if parity == 0:
        scatter_even(w, co, n)
    else:
        scatter_odd(w, co, n)


@njit(cache=True, inline="always")
def far_end(w, co, n):
    """(row of the out-wave, row of the in-wave, index, alpha) of the last section n - 1."""
    k = n - 1
    if k % 2 == 0:
        return W_OE, W_IE, k // 2, co[C_AE, k // 2]
    return W_OO, W_IO, k // 2, co[C_AO, k // 2]


@njit(cache=True)
def lip_radiation_coefficients(a_lip_m2, sr_Hz, c_m_s):
    """(a2, a1, b2, b1) of the piston-in-a-baffle radiation load R || L (Flanagan; S1995),
    discretised by the bilinear transform: R = 128/(9 pi^2), L = (2 fs) 8 a/(3 pi c), a = sqrt(A/pi).

    The reflected wave is b[n] = (a2 f[n] + a1 f[n-1] + b1 b[n-1]) / b2.
    """
    R = 128.0 / (9.0 * math.pi * math.pi)
    am = math.sqrt(a_lip_m2 / math.pi)
    L = 2.0 * sr_Hz * 8.0 * am / (3.0 * math.pi * c_m_s)
    a2 = -R - L + R * L
    a1 = -R + L - R * L
    b2 = R + L + R * L
    b1 = -R + L + R * L
    return a2, a1, b2, b1


@njit(cache=True, inline="always")
def lips(w, co, n, mode, a2, a1, b2, b1, rad_state):
    """Far-end junction N of the supraglottal tube (n sections).  rad_state = [f_prev, b_prev]
    (updated).  Returns the arriving forward wave f and the reflected wave b (both at the lips)."""
    ro, ri, k, a = far_end(w, co, n)
    f = a * w[ro, k]
    if mode == LIPS_RADIATION:
        b = (a2 * f + a1 * rad_state[0] + b1 * rad_state[1]) / b2
    elif mode == LIPS_OPEN:
        b = -f
    else:
        b = f
    rad_state[0] = f
    rad_state[1] = b
    w[ri, k] = b
    return f, b


@njit(cache=True, inline="always")
def lungs(w, co, n, p_lung_Pa, r_lung):
    """Far-end junction of the subglottal tube: a pressure source behind a termination of
    reflection r (LeTalker: in = 0.9 PL - 0.8 b, i.e. r = -0.8, (1 - r)/2 = 0.9), so that with a
    closed glottis the tracheal pressure settles at p_lung."""
    ro, ri, k, a = far_end(w, co, n)
    w[ri, k] = r_lung * a * w[ro, k] + 0.5 * (1.0 - r_lung) * p_lung_Pa


@njit(cache=True)
def glottal_flow(p_inc_sub, p_inc_epi, a_g, a_sub, a_epi, rho, c, r_visc):
    """Glottal volume velocity (m^3/s) from the incident waves (Titze 1984 eq. 31; Titze 2002),
    with the viscous loss of a narrow slit (Lucero et al. 2015, as in TBCM's variant).

    Transglottal drop: dp = kt rho U|U| / (2 a_g^2) + r_visc U, with kt = 1 - ke,
    ke = 2 (a_g/A_e)(1 - a_g/A_e) (a_g/A_e clipped to 1) and r_visc = 12 mu L^2 T / a_g^3 (a
    Poiseuille slit of length L and depth T; 0 for Bernoulli flow alone).  The tubes load it:
    dp = 2 (P+_s - P-_e) - (rho c / A*) U, A* = A_s A_e / (A_s + A_e).  The quadratic
    A U^2 + B U - C = 0 (A = kt rho / 2 a^2, B = r_visc + rho c / A*, C = 2 |P+_s - P-_e|) is solved
    in the cancellation-free form U = 2 C / (B + sqrt(B^2 + 4 A C)).  With r_visc = 0 this is
    exactly Titze's U = (a c / kt)[-a/A* + sqrt((a/A*)^2 + Q)], Q = 4 kt dP+ / (rho c^2).
    """
    if a_g <= 0.0:
        return 0.0
    a_star = a_sub * a_epi / (a_sub + a_epi)
    q = a_g / a_epi
    if q > 1.0:
        q = 1.0
    kt = 1.0 - 2.0 * q * (1.0 - q)
    dp = p_inc_sub - p_inc_epi
    A = kt * rho / (2.0 * a_g * a_g)
    B = r_visc + rho * c / a_star
    C = 2.0 * abs(dp)
    u = 2.0 * C / (B + math.sqrt(B * B + 4.0 * A * C))
    return u if dp >= 0.0 else -u


@njit(cache=True)
def energy(w, co_area, n):
    """Sum of A (out^2 + in^2) over all n sections (proportional to the stored acoustic energy);
    co_area: the areas split like the waves, (2, M) (:func:`split`)."""
    e = 0.0
    for i in range((n + 1) // 2):
        e += co_area[0, i] * (w[W_OE, i] * w[W_OE, i] + w[W_IE, i] * w[W_IE, i])
    for i in range(n // 2):
        e += co_area[1, i] * (w[W_OO, i] * w[W_OO, i] + w[W_IO, i] * w[W_IO, i])
    return e


@njit(cache=True)
def run_with_flow_source(n_sec, area_split, co, z0, zl, source_m3_s, lip_mode, a2, a1, b2, b1,
                         w, rad_state, lip_flow, lip_pressure, stored):
    """Drive the supraglottal tube (n_sec sections; split coefficients co, split areas
    area_split) by a prescribed glottal flow (an ideal flow source at a closed glottis), for the
    tract-alone checks; z0, zl: rho c / A at the glottis and the lips.  Writes lip volume
    velocity, lip pressure and the stored-energy measure per sample."""
    for i in range(source_m3_s.shape[0]):
        # half-step 0: glottis junction, even inner junctions, lips if N is even
        w[W_OE, 0] = co[C_AE, 0] * w[W_IE, 0] + z0 * source_m3_s[i]
        scatter_even(w, co, n_sec)
        if n_sec % 2 == 0:
            f, b = lips(w, co, n_sec, lip_mode, a2, a1, b2, b1, rad_state)
            lip_flow[i] = (f - b) / zl
            lip_pressure[i] = f + b
        # half-step 1: odd junctions, lips if N is odd
        scatter_odd(w, co, n_sec)
        if n_sec % 2 == 1:
            f, b = lips(w, co, n_sec, lip_mode, a2, a1, b2, b1, rad_state)
            lip_flow[i] = (f - b) / zl
            lip_pressure[i] = f + b
        stored[i] = energy(w, area_split, n_sec)
