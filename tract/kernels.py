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


@njit(cache=True)
def scatter(out_w, in_w, refl, alpha, parity):
    """Scatter every inner junction j = parity, parity + 2, ... (1 <= j <= N - 1) in place."""
    n = out_w.shape[0]
    j = 2 if parity == 0 else 1
    while j < n:
        f = alpha[j - 1] * out_w[j - 1]
        b = alpha[j] * in_w[j]
        psi = refl[j] * (f - b)
        in_w[j - 1] = b + psi
        out_w[j] = f + psi
        j += 2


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


@njit(cache=True)
def lips(out_w, in_w, alpha, mode, a2, a1, b2, b1, rad_state):
    """Far-end junction N of the supraglottal tube.  rad_state = [f_prev, b_prev] (updated).

    Returns the arriving forward wave f and the reflected wave b (both at the lips).
    """
    n = out_w.shape[0]
    f = alpha[n - 1] * out_w[n - 1]
    if mode == LIPS_RADIATION:
        b = (a2 * f + a1 * rad_state[0] + b1 * rad_state[1]) / b2
    elif mode == LIPS_OPEN:
        b = -f
    else:
        b = f
    rad_state[0] = f
    rad_state[1] = b
    in_w[n - 1] = b
    return f, b


@njit(cache=True)
def lungs(out_w, in_w, alpha, p_lung_Pa, r_lung):
    """Far-end junction of the subglottal tube: a pressure source behind a termination of
    reflection r (LeTalker: in = 0.9 PL - 0.8 b, i.e. r = -0.8, (1 - r)/2 = 0.9), so that with a
    closed glottis the tracheal pressure settles at p_lung."""
    n = out_w.shape[0]
    in_w[n - 1] = r_lung * alpha[n - 1] * out_w[n - 1] + 0.5 * (1.0 - r_lung) * p_lung_Pa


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
def energy(out_w, in_w, area):
    """Sum of A (out^2 + in^2) over all sections (proportional to the stored acoustic energy)."""
    e = 0.0
    for k in range(out_w.shape[0]):
        e += area[k] * (out_w[k] * out_w[k] + in_w[k] * in_w[k])
    return e


@njit(cache=True)
def run_with_flow_source(area, alpha, refl, source_m3_s, rho, c, lip_mode, a2, a1, b2, b1,
                         out_w, in_w, rad_state, lip_flow, lip_pressure, stored):
    """Drive the supraglottal tube by a prescribed glottal flow (an ideal flow source at a
    closed glottis), for the tract-alone checks.  Writes lip volume velocity, lip pressure and
    the stored-energy measure per sample."""
    n_sec = area.shape[0]
    z0 = rho * c / area[0]
    zl = rho * c / area[n_sec - 1]
    for i in range(source_m3_s.shape[0]):
        # half-step 0: glottis junction, even inner junctions, lips if N is even
        in0 = alpha[0] * in_w[0]
        out_w[0] = in0 + z0 * source_m3_s[i]
        scatter(out_w, in_w, refl, alpha, 0)
        if n_sec % 2 == 0:
            f, b = lips(out_w, in_w, alpha, lip_mode, a2, a1, b2, b1, rad_state)
            lip_flow[i] = (f - b) / zl
            lip_pressure[i] = f + b
        # half-step 1: odd junctions, lips if N is odd
        scatter(out_w, in_w, refl, alpha, 1)
        if n_sec % 2 == 1:
            f, b = lips(out_w, in_w, alpha, lip_mode, a2, a1, b2, b1, rad_state)
            lip_flow[i] = (f - b) / zl
            lip_pressure[i] = f + b
        stored[i] = energy(out_w, in_w, area)
