"""Numba kernels of the wave-reflection tract: Kelly-Lochbaum tubes with lossy junctions.

Both tubes (supraglottal: glottis -> lips; subglottal: glottis -> lungs) are indexed from the
glottis: section 0 touches the glottis.  ``out`` is the pressure wave in a section that travels
away from the glottis, ``in`` the one that travels towards it; the pressure is out + in and the
volume velocity away from the glottis A (out - in) / (rho c).

Timing (Story 1995): sections are dz = c / (2 fs) long, so a wave crosses one section in half a
sample.  Junction j joins sections j - 1 and j (junction 0 is the glottis, junction N the far
end).  In each sample the even junctions scatter in the first half-step and the odd ones in the
second: a junction's inputs were written by its neighbours in the previous half-step.

The lossy junction (``loss_model = "walls"``, Maeda 1982's time-domain transmission line written
in wave variables).  Junction j is a node of pressure P between two arms.  Each arm carries half
of the junction's series viscous resistance R_j (the Poiseuille resistance 8 pi mu dz / A^2 of
the half-sections on either side, Maeda 1982; it is the tube's whole loss at 0 Hz) and the node
carries the yielding wall of the half-sections (Ishizaka, French & Flanagan 1975; Story 1995):
an area S_w = dz (perimeter) of wall of mass M, resistance B and stiffness K per unit area, so
that the wall draws U_w = S_w v with M dv/dt + B v + K int(v) = P.  A wall draws no steady flow
(its admittance vanishes at 0 Hz), so at 0 Hz the tube loses only its Poiseuille drop.  With the
arm admittances Y_L = 1 / (Z_L + R/2), Y_R = 1 / (Z_R + R/2) (Z = rho c / A):

    flow in from the left   U_L = Y_L (2 f - P),   out to the right  U_R = Y_R (P - 2 b)
    node                    U_L = U_R + U_w,       U_w = G P + s1 (the wall, discretised)
    => P = (2 Y_L f + 2 Y_R b - s1) / (Y_L + Y_R + G)
    reflected to the left   b_out = f - Z_L U_L,   transmitted to the right  f_out = b + Z_R U_R

with f the wave arriving from the left and b the one arriving from the right.  The wall's
admittance S_w s / (M s^2 + B s + K) is discretised by the bilinear transform (the trapezoidal
rule, as Maeda 1982 does) into G (1 - z^-2) / (1 + d1 z^-1 + d2 z^-2), run in transposed direct
form II with two states s1, s2 per junction.  With R = 0 and no wall this is exactly the
Kelly-Lochbaum junction, b_out = b + r (f - b), f_out = f + r (f - b), r = (A_L - A_R)/(A_L + A_R),
which conserves energy.

``loss_model = "attenuation"`` keeps the tube of Story (1995) / LeTalker / TBCM: every wave is
multiplied by alpha = 1 - k dz / sqrt(A) per section and the junctions are lossless.  It is kept
for comparison only: it acts at 0 Hz too, as a steady-flow resistance of order A^-1.5.

Kinetic (Borda-Carnot) junctions: where the flow leaves a constriction of area A_c into a wider
cavity A_d, the jet's kinetic pressure is lost: dp = K U|U|, K = (rho/2)(1/A_c - 1/A_d)^2 for the
direction in which the flow expands, 0 for the one in which it contracts.  As Maeda (1982), who
loses the kinetic pressure at the glottis and at the narrowest supraglottal constriction, the
tube has one: the exit of its narrowest section (tract.model.constrictions).  Such a
junction has no wall; U solves K U|U| + (Z_L + Z_R + R) U = 2 (f - b) (:func:`kinetic_junction`).
The lips are one too: the jet leaving the mouth loses rho U^2 / (2 A_lips^2) (:func:`lips`).

Layout: the waves are kept split by section parity, ``w`` (4, M) with rows W_OE = out[0::2],
W_OO = out[1::2], W_IE = in[0::2], W_IO = in[1::2] (M = ceil(N / 2)); the junction coefficients
``jc`` (2 N_JC, MJ) hold the rows of the even junctions (junction 2i at column i) and then those
of the odd junctions (junction 2i + 1 at column i); the wall states ``ws`` (4, MJ) likewise
(WS_S1E, WS_S2E, WS_S1O, WS_S2O).  Each half-step is then one unit-stride loop.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

LIPS_RADIATION = 0
LIPS_OPEN = 1  # ideal open end, reflection -1 (for the analytic checks)
LIPS_CLOSED = 2  # rigid end, reflection +1 (for the energy check)

LOSS_WALLS = 0
LOSS_ATTENUATION = 1
LOSS_NONE = 2  # lossless Kelly-Lochbaum junctions (the analytic checks)
LOSS_PLAIN = 3  # the walls model without walls and boundary layer: Poiseuille only (the subglottal tube)

# rows of the split wave array w
W_OE, W_OO, W_IE, W_IO = 0, 1, 2, 3
# rows of one parity's junction coefficients (add N_JC for the odd junctions): the plain form
# (C1, C2: b_out = f - C1 (f - b), f_out = b + C2 (f - b)), the lossy node's (AL .. AV), and the
# attenuation of the sections on either side (ALL, ALR) and the reflection coefficient R of the
# lossless Kelly-Lochbaum form b_out = b + R (f - b), f_out = f + R (f - b); ZETA, the boundary
# layer's instantaneous resistance (not read by the loops: for rescaling its state)
J_C1, J_C2, J_AL, J_AR, J_GH, J_GL, J_GR, J_G, J_ZY, J_ALL, J_ALR, J_R, J_ZETA = range(13)
N_JC = 13
# rows of the junction states: wall (s1, s2) and boundary layer (sv) of the even junctions
WS_S1, WS_S2, WS_SV = range(3)
N_WS = 3
# columns of the kinetic-junction table kin (n_kin, N_KIN_COLS): junction, arm impedances, series
# resistance, loss coefficients, and the constriction's area (for its turbulence source)
K_J, K_ZL, K_ZR, K_R, K_FWD, K_BACK, K_AC = range(7)
N_KIN_COLS = 7
N_KIN_MAX = 2
# the audio loop's tube buffer (tract.model.Tube.kernel_buffer): one flat array per tube, rows of BUF_COLS
# values: the waves (B_W + W_*), the junction states (B_WS + WS_*), the junction coefficients
# (B_JC + the row of jc) and the node sources (B_SRC)
BUF_COLS = 264
B_W, B_WS, B_JC = 0, 4, 4 + N_WS
B_SRC = B_JC + 2 * N_JC
BUF_ROWS = B_SRC + 1
#: the longest tube the buffer holds (its junction columns n // 2 + 1 fill a row)
MAX_BUF_SECTIONS = 2 * BUF_COLS - 2
#: the tube constants the junction kernels read (:func:`tube_constants`): air density, sound
#: speed, viscosity, the viscous factor (0 or 1), the wall's mass, resistance and stiffness per
#: unit area, the sample period, the section length, the loss-model code, the attenuation
#: constant, the boundary-layer factor and its branch (w1, gain), and the denominators of the
#: wall's (d1, d2) and the boundary layer's (av) bilinear filters, the same at every junction
TubeConsts = namedtuple("TubeConsts", ["rho", "c", "mu", "visc", "wall_mass", "wall_resistance", "wall_stiffness",
                                       "dt_s", "dz_m", "mode", "attenuation", "boundary_layer", "bl_w1", "bl_gain",
                                       "wall_d1", "wall_d2", "bl_av", "kinetic_loss"])  # fmt: skip
#: the boundary-layer resistance's first-order realisation is exact at these two frequencies (Hz)
BL_MATCH_HZ = (300.0, 1500.0)


def tube_constants(rho, c, mu, viscous_factor, wall_mass, wall_resistance, wall_stiffness, sr_Hz, mode,
                   attenuation, boundary_layer, kinetic_loss=1.0):
    """The :class:`TubeConsts` the junction kernels read."""
    w1, g = boundary_layer_branch()
    # the bilinear transform s -> k (1 - z^-1)/(1 + z^-1) of the wall admittance
    # S_w s / (M s^2 + B s + K) = G (1 - z^-2)/(1 + d1 z^-1 + d2 z^-2), and of R1 s/(s + w1):
    # the denominators depend on the constants per unit area only, not on the junction
    k = 2.0 * sr_Hz
    m = wall_mass * k * k
    bk = wall_resistance * k
    d0 = m + bk + wall_stiffness
    d1 = (2.0 * wall_stiffness - 2.0 * m) / d0 if d0 > 0 else 0.0
    d2 = (m - bk + wall_stiffness) / d0 if d0 > 0 else 0.0
    return TubeConsts(float(rho), float(c), float(mu), float(viscous_factor), float(wall_mass), float(wall_resistance),
                      float(wall_stiffness), 1.0 / sr_Hz, c / (2.0 * sr_Hz), float(mode), float(attenuation),
                      float(boundary_layer), float(w1), float(g), float(d1), float(d2), float((w1 - k) / (w1 + k)),
                      float(kinetic_loss))


def boundary_layer_branch():
    """(w1, g): the first-order impedance R1 s / (s + w1) whose real part R1 w^2/(w^2 + w1^2)
    equals the boundary-layer resistance R(w) ~ sqrt(w) at the two BL_MATCH_HZ frequencies;
    R1 = g R(w_a).  (It is within a factor 2 of sqrt(w) from 150 Hz to 5 kHz and falls as w^2
    below 100 Hz, so slow gestures and steady flow do not see it.)"""
    fa, fb = BL_MATCH_HZ
    ratio = math.sqrt(fb / fa)
    x = (ratio - 1.0) * fa * fa * fb * fb / (fb * fb - ratio * fa * fa)  # f1^2
    return 2.0 * math.pi * math.sqrt(x), (fa * fa + x) / (fa * fa)


@njit(cache=True)
def section_resistance(area, tc):
    """Series viscous resistance (Pa s/m^3) of one section: Poiseuille's 8 pi mu dz / A^2 for a
    circular duct (Maeda 1982's time-domain tract), times the viscous factor."""
    return tc.visc * 8.0 * math.pi * tc.mu * tc.dz_m / (area * area)


@njit(cache=True)
def junction_resistance(area, j, tc):
    """The steady series resistance of inner junction j (walls and plain models): half the
    Poiseuille resistance of each section beside it, and the end sections' outer halves at
    junctions 1 and N - 1, so that the tube's total is kept."""
    n = area.shape[0]
    r = 0.5 * (section_resistance(area[j - 1], tc) + section_resistance(area[j], tc))
    if j == 1:
        r += 0.5 * section_resistance(area[0], tc)
    if j == n - 1:
        r += 0.5 * section_resistance(area[n - 1], tc)
    return r


@njit(cache=True)
def section_alpha(area, tc):
    """Per-section wave attenuation of the "attenuation" model, alpha = 1 - k dz / sqrt(A)."""
    a = 1.0 - tc.attenuation * tc.dz_m / math.sqrt(area)
    return a if a > 0.0 else 0.0


@njit(cache=True)
def set_junction(jc, j, a_left, a_right, r_series, wall_area, r_bl, alpha_left, alpha_right, tc):
    """Coefficients of inner junction j (between sections j - 1 and j) into jc.

    r_series: the junction's steady series resistance (Pa s/m^3, half in each arm); wall_area:
    the wall area at the node (m^2, 0 for none); r_bl: the boundary-layer resistance at the first
    BL_MATCH_HZ frequency, realised in the right arm as R1 s/(s + w1) (bilinear).  See the module
    docstring for the equations."""
    rho = tc.rho
    c = tc.c
    zl = rho * c / a_left
    zr = rho * c / a_right
    k = 2.0 / tc.dt_s  # bilinear transform s -> k (1 - z^-1)/(1 + z^-1)
    zeta = 0.0
    if r_bl > 0.0:
        w1 = tc.bl_w1
        zeta = tc.bl_gain * r_bl * k / (k + w1)
    yl = 1.0 / (zl + 0.5 * r_series)
    yr = 1.0 / (zr + 0.5 * r_series + zeta)
    g = 0.0
    if wall_area > 0.0:
        g = wall_area * k / (tc.wall_mass * k * k + tc.wall_resistance * k + tc.wall_stiffness)
    den = yl + yr + g
    o = (j % 2) * N_JC
    i = j // 2
    gp = 2.0 / (zl + zr + r_series)  # the plain junction: U = 2 (f - b) / (Z_L + Z_R + R)
    jc[o + J_C1, i] = zl * gp
    jc[o + J_C2, i] = zr * gp
    jc[o + J_R, i] = (a_left - a_right) / (a_left + a_right)
    jc[o + J_AL, i] = 2.0 * yl / den
    jc[o + J_AR, i] = 2.0 * yr / den
    jc[o + J_GH, i] = 1.0 / den
    jc[o + J_GL, i] = zl * yl
    jc[o + J_GR, i] = zr * yr
    jc[o + J_G, i] = g
    jc[o + J_ZY, i] = zeta * yr
    jc[o + J_ZETA, i] = zeta
    jc[o + J_ALL, i] = alpha_left
    jc[o + J_ALR, i] = alpha_right


@njit(cache=True)
def boundary_layer_resistance(area, tc):
    """Boundary-layer resistance (Pa s/m^3) of one section at w_a = 2 pi BL_MATCH_HZ[0]: the
    viscous (S/A^2) dz sqrt(rho mu w / 2) of Flanagan (1972), S = 2 sqrt(pi A), times the factor
    tc.boundary_layer = 1 + (gamma - 1)/sqrt(Pr) that lumps the thermal boundary layer into it."""
    w = 2.0 * math.pi * BL_MATCH_HZ[0]
    s = 2.0 * math.sqrt(math.pi * area)
    return tc.boundary_layer * s / (area * area) * tc.dz_m * math.sqrt(tc.rho * tc.mu * w / 2.0)


@njit(cache=True, inline="always")
def _lossy_share(j, n):
    """(first, last) section whose wall and boundary layer sit at inner junction j (walls model):
    every section gives its whole wall to the even junction at one of its ends (section 0 to
    junction 2, the last section to the last even inner junction), so the lossy elements sit every
    two sections (0.8 cm at 44.1 kHz) and the odd junctions need none.  (-1, -2) for none."""
    if j % 2 == 1 or j < 2 or j > n - 1:
        return -1, -2
    first = 0 if j == 2 else j - 1
    last = j
    if j == n - 2 and (n - 1) % 2 == 1:
        last = n - 1
    return first, last


@njit(cache=True)
def fill_junctions(area, tc, jc, j_from, j_to, is_kinetic):
    """Coefficients of the inner junctions j_from .. j_to - 1 of a tube of sections ``area``.

    "walls": each junction carries its share of the Poiseuille resistance
    (:func:`junction_resistance`); the even junctions carry the walls and boundary layers of the sections given to them
    (:func:`_lossy_share`); a kinetic junction (is_kinetic[j]) has neither, its share is dropped.
    "attenuation": lossless junctions and the per-section alpha.  LOSS_NONE: lossless
    Kelly-Lochbaum junctions.  LOSS_PLAIN: the Poiseuille resistance only."""
    n = area.shape[0]
    mode = int(tc.mode)
    dz = tc.dz_m
    for j in range(max(j_from, 1), min(j_to, n)):
        al = area[j - 1]
        ar = area[j]
        if mode == LOSS_NONE:
            set_junction(jc, j, al, ar, 0.0, 0.0, 0.0, 1.0, 1.0, tc)
        elif mode == LOSS_WALLS or mode == LOSS_PLAIN:
            r = junction_resistance(area, j, tc)
            sw = 0.0
            rb = 0.0
            first, last = _lossy_share(j, n)
            if not is_kinetic[j] and mode == LOSS_WALLS:
                for k in range(first, last + 1):
                    sw += dz * 2.0 * math.sqrt(math.pi * area[k])
                    rb += boundary_layer_resistance(area[k], tc)
            set_junction(jc, j, al, ar, r, sw, rb, 1.0, 1.0, tc)
        else:
            set_junction(jc, j, al, ar, 0.0, 0.0, 0.0, section_alpha(al, tc), section_alpha(ar, tc), tc)


@njit(cache=True, inline="always")
def refill_junction(area, tc, jc, ws, j, is_kinetic):
    """Recompute inner junction j after its sections' areas changed, keeping its lossy elements'
    states per unit of element: the wall's states scale with its admittance G (its velocity and
    displacement per unit area carry on) and the boundary layer's with its resistance (its
    inertial current carries on)."""
    i = j // 2
    g_old = jc[J_G, i] if j % 2 == 0 else 0.0
    z_old = jc[J_ZETA, i] if j % 2 == 0 else 0.0
    fill_junctions(area, tc, jc, j, j + 1, is_kinetic)
    if j % 2 == 0:
        if g_old > 0.0:
            r = jc[J_G, i] / g_old
            ws[WS_S1, i] *= r
            ws[WS_S2, i] *= r
        if z_old > 0.0:
            ws[WS_SV, i] *= jc[J_ZETA, i] / z_old


@njit(cache=True, inline="always")
def set_section_area(w, area, k, a_new):
    """Change the area of section k keeping its pressure p = out + in and volume velocity
    U = A (out - in) / (rho c) (a slowly moving wall moves no air to speak of): the waves are
    decomposed again for the new impedance, so the change emits no pulse.  Returns True if the
    area changed."""
    a_old = area[k]
    if a_new == a_old:
        return False
    i = k // 2
    ro = W_OE if k % 2 == 0 else W_OO
    ri = W_IE if k % 2 == 0 else W_IO
    p = w[ro, i] + w[ri, i]
    zu = (w[ro, i] - w[ri, i]) * (a_old / a_new)  # Z' U with Z' = Z A / A'
    w[ro, i] = 0.5 * (p + zu)
    w[ri, i] = 0.5 * (p - zu)
    area[k] = a_new
    return True


@njit(cache=True, inline="always")
def set_section_area_passive(w, area, k, a_new):
    """Change the area of section k without adding energy to its waves: a section that widens
    keeps its pressure and volume velocity (:func:`set_section_area`; its stored energy
    A (out^2 + in^2) falls), one that narrows keeps its waves, i.e. its pressure and particle
    velocity (its energy falls with A).  Keeping the volume velocity of a narrowing section would
    raise its particle velocity in proportion: a lip closure that narrows by 5x in one control
    step then kicks the mouth pressure by kilopascals.  The two choices agree to first order in
    the change; the air the walls move is added apart (:func:`retune_tube`).  Returns True if the
    area changed."""
    a_old = area[k]
    if a_new == a_old:
        return False
    if a_new > a_old:
        return set_section_area(w, area, k, a_new)
    area[k] = a_new
    return True


@njit(cache=True)
def scatter_even_attenuated(buf, n):
    """The even inner junctions of the tube in buffer buf as lossless Kelly-Lochbaum junctions of
    attenuated waves (the attenuation model and the lossless checks: called, not inlined, to keep
    the audio loop's compilation short)."""
    w, jc, _ws, _src = buffer_views(buf)
    for i in range(1, (n + 1) // 2):
        f = jc[J_ALL, i] * w[W_OO, i - 1]
        b = jc[J_ALR, i] * w[W_IE, i]
        psi = jc[J_R, i] * (f - b)
        w[W_IO, i - 1] = b + psi
        w[W_OE, i] = f + psi


@njit(cache=True)
def scatter_odd_attenuated(buf, n):
    """The odd inner junctions of the tube in buffer buf as lossless Kelly-Lochbaum junctions of
    attenuated waves."""
    w, jc, _ws, _src = buffer_views(buf)
    for i in range(n // 2):
        f = jc[N_JC + J_ALL, i] * w[W_OE, i]
        b = jc[N_JC + J_ALR, i] * w[W_IO, i]
        psi = jc[N_JC + J_R, i] * (f - b)
        w[W_IE, i] = b + psi
        w[W_OO, i] = f + psi


# --------------------------------------------------------------------------------------------
# the scatter of a tube, held in its tube buffer (tract.model.Tube.kernel_buffer)
# --------------------------------------------------------------------------------------------
# In separate 2-D arrays the rows lie apart by run-time strides, so LLVM guards a vectorised
# half-step with run-time overlap checks between every pair of rows it reads and writes (about 60
# for the lossy half-step), and finds them too costly below 25 junctions: the loops ran scalar.
# In one flat buffer whose rows are BUF_COLS apart, a compile-time constant, it proves the rows
# apart and vectorises; BUF_COLS must be at least 257 for that (below, a write of one row and a
# read of the next, a row minus one column apart, would defeat store-to-load forwarding in its
# cost model), and 264 = 33 cache lines keeps the rows on distinct cache sets.


@njit(cache=True, inline="always")
def buffer_views(buf):
    """(w, jc, ws, src): the rows of a tube buffer (tract.model.Tube.kernel_buffer) as the split arrays, views
    of BUF_COLS columns, for the kernels that take those."""
    c = BUF_COLS
    return (buf[B_W * c:(B_W + 4) * c].reshape((4, c)), buf[B_JC * c:(B_JC + 2 * N_JC) * c].reshape((2 * N_JC, c)),
            buf[B_WS * c:(B_WS + N_WS) * c].reshape((N_WS, c)), buf[B_SRC * c:(B_SRC + 1) * c])  # fmt: skip


@njit(cache=True, inline="always")
def scatter_even_lossy(b, n, d1, d2, av):
    """The even inner junctions j = 2, 4, ... <= n - 1 of a tube of n sections held in the tube
    buffer b (in place), each a lossy node: series resistance, yielding wall and boundary layer
    (walls model); d1, d2, av: the tube constants wall_d1, wall_d2 and bl_av.  The buffer's row
    B_SRC holds a volume velocity src injected at each node (m^3/s; the air a moving tract wall
    displaces, :func:`retune_tube`; zeros otherwise), U_L + src = U_R + U_w, so P gains
    src / (Y_L + Y_R + G)."""
    c = BUF_COLS
    for i in range(1, (n + 1) // 2):  # junction 2i joins sections 2i - 1 (odd, i - 1) and 2i (even, i)
        f = b[(B_W + W_OO) * c + i - 1]
        bw = b[(B_W + W_IE) * c + i]
        s1 = b[(B_WS + WS_S1) * c + i]
        sv = b[(B_WS + WS_SV) * c + i]
        gh = b[(B_JC + J_GH) * c + i]
        p = b[(B_JC + J_AL) * c + i] * f + b[(B_JC + J_AR) * c + i] * (bw + 0.5 * sv) - gh * s1 + gh * b[B_SRC * c + i]
        t = p - 2.0 * bw - sv
        b[(B_W + W_IO) * c + i - 1] = f - b[(B_JC + J_GL) * c + i] * (2.0 * f - p)
        b[(B_W + W_OE) * c + i] = bw + b[(B_JC + J_GR) * c + i] * t
        g = b[(B_JC + J_G) * c + i]
        uw = g * p + s1
        b[(B_WS + WS_S1) * c + i] = b[(B_WS + WS_S2) * c + i] - d1 * uw
        b[(B_WS + WS_S2) * c + i] = -g * p - d2 * uw
        zt = b[(B_JC + J_ZY) * c + i] * t
        b[(B_WS + WS_SV) * c + i] = -zt - av * (zt + sv)


@njit(cache=True, inline="always")
def scatter_even_plain(b, n):
    """The even inner junctions j = 2, 4, ... <= n - 1 of the tube in buffer b (in place), a
    series resistance only."""
    c = BUF_COLS
    for i in range(1, (n + 1) // 2):
        f = b[(B_W + W_OO) * c + i - 1]
        bw = b[(B_W + W_IE) * c + i]
        d = f - bw
        b[(B_W + W_IO) * c + i - 1] = f - b[(B_JC + J_C1) * c + i] * d
        b[(B_W + W_OE) * c + i] = bw + b[(B_JC + J_C2) * c + i] * d


@njit(cache=True, inline="always")
def scatter_odd_plain(b, n):
    """The odd inner junctions j = 1, 3, ... <= n - 1 of the tube in buffer b (in place), each a
    series resistance only (walls model): U = 2 (f - b)/(Z_L + Z_R + R), b_out = f - Z_L U,
    f_out = b + Z_R U."""
    c = BUF_COLS
    for i in range(n // 2):  # junction 2i + 1 joins sections 2i (even, i) and 2i + 1 (odd, i)
        f = b[(B_W + W_OE) * c + i]
        bw = b[(B_W + W_IO) * c + i]
        d = f - bw
        b[(B_W + W_IE) * c + i] = f - b[(B_JC + N_JC + J_C1) * c + i] * d
        b[(B_W + W_OO) * c + i] = bw + b[(B_JC + N_JC + J_C2) * c + i] * d


@njit(cache=True, inline="always")
def scatter_even(b, n, mode, tc):
    """Scatter the even inner junctions of the tube of n sections in buffer b (mode: the tube's
    LOSS_* code; the walls model takes the buffer's node sources, :func:`scatter_even_lossy`)."""
    if mode == LOSS_WALLS:
        scatter_even_lossy(b, n, tc.wall_d1, tc.wall_d2, tc.bl_av)
    elif mode == LOSS_PLAIN:
        scatter_even_plain(b, n)
    else:
        scatter_even_attenuated(b, n)


@njit(cache=True, inline="always")
def scatter_odd(b, n, mode):
    """Scatter the odd inner junctions of the tube of n sections in buffer b (mode: the tube's
    LOSS_* code)."""
    if mode == LOSS_WALLS or mode == LOSS_PLAIN:
        scatter_odd_plain(b, n)
    else:
        scatter_odd_attenuated(b, n)


@njit(cache=True, inline="always")
def orifice_flow(k_loss, b_lin, c_drive):
    """U solving k U|U| + b U = c (k >= 0, b > 0), cancellation-free: U = 2c / (b + sqrt(b^2 + 4k|c|))."""
    ac = abs(c_drive)
    return 2.0 * c_drive / (b_lin + math.sqrt(b_lin * b_lin + 4.0 * k_loss * ac))


@njit(cache=True, inline="always")
def kinetic_junction(w, jc, kin, k, p_src):
    """Re-scatter kinetic junction k of the table with its Borda-Carnot loss (no wall) and a
    series pressure source p_src (the jet's turbulence noise): U solves
    K U|U| + (Z_L + Z_R + R) U = 2 (f - b) + p_src, K = K_fwd for flow away from the glottis,
    K_back towards it; b_out = f - Z_L U, f_out = b + Z_R U.  Returns U."""
    j = int(kin[k, K_J])
    i = j // 2
    o = (j % 2) * N_JC
    if j % 2 == 0:
        f = jc[o + J_ALL, i] * w[W_OO, i - 1]
        b = jc[o + J_ALR, i] * w[W_IE, i]
    else:
        f = jc[o + J_ALL, i] * w[W_OE, i]
        b = jc[o + J_ALR, i] * w[W_IO, i]
    zl = kin[k, K_ZL]
    zr = kin[k, K_ZR]
    drive = 2.0 * (f - b) + p_src
    kk = kin[k, K_FWD] if drive >= 0.0 else kin[k, K_BACK]
    u = orifice_flow(kk, zl + zr + kin[k, K_R], drive)
    if j % 2 == 0:
        w[W_IO, i - 1] = f - zl * u
        w[W_OE, i] = b + zr * u
    else:
        w[W_IE, i] = f - zl * u
        w[W_OO, i] = b + zr * u
    return u


@njit(cache=True)
def scatter(b, n, parity, kin, n_kin, mode, tc):
    """Scatter every inner junction of the given parity (0: even, 1: odd) of the tube in buffer b
    in place, the kinetic junctions of that parity with their Borda-Carnot loss."""
    if parity == 0:
        scatter_even(b, n, mode, tc)
    else:
        scatter_odd(b, n, mode)
    w, jc, _ws, _src = buffer_views(b)
    for k in range(n_kin):
        if int(kin[k, K_J]) % 2 == parity:
            kinetic_junction(w, jc, kin, k, 0.0)


@njit(cache=True, inline="always")
def far_end(n):
    """(row of the out-wave, row of the in-wave, index) of the last section n - 1."""
    k = n - 1
    if k % 2 == 0:
        return W_OE, W_IE, k // 2
    return W_OO, W_IO, k // 2


@njit(cache=True)
def lip_radiation_coefficients(a_lip_m2, sr_Hz, c_m_s):
    """(R, L, z0) of the piston-in-a-baffle radiation load R || L (Flanagan; Story 1995) in units
    of the lip section's rho c / A, discretised by the bilinear transform:
    R = 128/(9 pi^2), L = (2 fs) 8 a/(3 pi c), a = sqrt(A/pi); z0 = R L / (R + L) is the load's
    instantaneous impedance (p_rad[n] = z0 u[n] + history)."""
    R = 128.0 / (9.0 * math.pi * math.pi)
    am = math.sqrt(a_lip_m2 / math.pi)
    L = 2.0 * sr_Hz * 8.0 * am / (3.0 * math.pi * c_m_s)
    return R, L, R * L / (R + L)


@njit(cache=True, inline="always")
def lips(w, n, alpha, mode, rad_R, rad_L, kappa, rad_state, p_src):
    """Far-end junction N of the supraglottal tube (n sections).  Returns (f, b): the forward
    wave arriving at the lips and the wave reflected there.

    In units of the lip section's impedance Z (u = Z U): the radiation load (R || L, bilinear)
    gives p_rad[n] = z0 u[n] + h, h = (-R L u[n-1] - (R - L) p_rad[n-1]) / (R + L); the jet leaving
    the lips adds its kinetic pressure rho U^2 / (2 A^2) = kappa u|u|, kappa = rho / (2 A^2 Z^2), for
    outflow (0 for inflow).  With p = f + b = 2 f - u this is kappa u|u| + (1 + z0) u = 2 f - h + p_src,
    p_src a series pressure source at the lip exit (the turbulence noise when the lips are the
    narrowest constriction, 0 otherwise).  rad_state = [u_prev, p_rad_prev] (updated).  LIPS_OPEN: b = -f; LIPS_CLOSED: b = f."""
    ro, ri, k = far_end(n)
    f = alpha * w[ro, k]
    if mode == LIPS_RADIATION:
        R = rad_R
        L = rad_L
        z0 = R * L / (R + L)
        h = (-R * L * rad_state[0] - (R - L) * rad_state[1]) / (R + L)
        drive = 2.0 * f - h + p_src
        kk = kappa if drive > 0.0 else 0.0
        u = orifice_flow(kk, 1.0 + z0, drive)
        rad_state[0] = u
        rad_state[1] = z0 * u + h
        b = f - u
    elif mode == LIPS_OPEN:
        b = -f
    else:
        b = f
    w[ri, k] = b
    return f, b


@njit(cache=True, inline="always")
def lungs(w, n, alpha, p_lung_Pa, r_lung):
    """Far-end junction of the subglottal tube: the lung pressure behind the lower-airway
    resistance R_aw, a termination of reflection r = (R_aw - Z)/(R_aw + Z):
    in = r out + (1 - r)/2 P_L, so that the tracheal pressure is P_L - R_aw U in steady flow."""
    ro, ri, k = far_end(n)
    w[ri, k] = r_lung * alpha * w[ro, k] + 0.5 * (1.0 - r_lung) * p_lung_Pa


@njit(cache=True)
def energy(w, area_split, n):
    """Sum of A (out^2 + in^2) over all n sections (proportional to the stored acoustic energy);
    area_split: the areas split like the waves, (2, M) (:func:`split`)."""
    e = 0.0
    for i in range((n + 1) // 2):
        e += area_split[0, i] * (w[W_OE, i] * w[W_OE, i] + w[W_IE, i] * w[W_IE, i])
    for i in range(n // 2):
        e += area_split[1, i] * (w[W_OO, i] * w[W_OO, i] + w[W_IO, i] * w[W_IO, i])
    return e


@njit(cache=True)
def section_pressures(w, n, out):
    """Pressure out + in of every section into out (n,)."""
    for k in range(n):
        i = k // 2
        if k % 2 == 0:
            out[k] = w[W_OE, i] + w[W_IE, i]
        else:
            out[k] = w[W_OO, i] + w[W_IO, i]


@njit(cache=True)
def run_with_flow_source(n_sec, area_split, buf, kin, n_kin, mode, tc, alpha0, z0, zl, source_m3_s, lip_mode, rad_R,
                         rad_L, kappa, rad_state, lip_flow, lip_pressure, stored):
    """Drive the supraglottal tube (n_sec sections, at rest in its tube buffer buf, whose node
    sources stay zero: no moving walls here) by a prescribed glottal flow (an ideal flow source at
    a closed glottis), for the tract-alone checks; z0, zl: rho c / A at the glottis and the lips.
    Writes the lip volume velocity, the lip pressure and the stored-energy measure."""
    w, jc, _ws, _src = buffer_views(buf)
    a_last = jc[((n_sec - 1) % 2) * N_JC + J_ALR, (n_sec - 1) // 2] if n_sec > 1 else 1.0
    for i in range(source_m3_s.shape[0]):
        # half-step 0: glottis junction, even inner junctions, lips if N is even
        w[W_OE, 0] = alpha0 * w[W_IE, 0] + z0 * source_m3_s[i]
        scatter(buf, n_sec, 0, kin, n_kin, mode, tc)
        if n_sec % 2 == 0:
            f, b = lips(w, n_sec, a_last, lip_mode, rad_R, rad_L, kappa, rad_state, 0.0)
            lip_flow[i] = (f - b) / zl
            lip_pressure[i] = f + b
        # half-step 1: odd junctions, lips if N is odd
        scatter(buf, n_sec, 1, kin, n_kin, mode, tc)
        if n_sec % 2 == 1:
            f, b = lips(w, n_sec, a_last, lip_mode, rad_R, rad_L, kappa, rad_state, 0.0)
            lip_flow[i] = (f - b) / zl
            lip_pressure[i] = f + b
        stored[i] = energy(w, area_split, n_sec)


# --------------------------------------------------------------------------------------------
# layout helpers (Python)
# --------------------------------------------------------------------------------------------
def split(x):
    """(N,) -> (2, ceil(N/2)): rows x[0::2] and x[1::2] (the odd row padded with a zero)."""
    x = np.asarray(x, dtype=np.float64)
    m = (x.size + 1) // 2
    out = np.zeros((2, m))
    out[0, :] = x[0::2]
    out[1, :x.size // 2] = x[1::2]
    return out


def merge(rows, n):
    """Inverse of :func:`split`: (2, M) -> (N,)."""
    x = np.empty(n)
    x[0::2] = rows[0, :(n + 1) // 2]
    x[1::2] = rows[1, :n // 2]
    return x


def split_waves(out_w, in_w):
    """w (4, M) from the out- and in-waves (N,) of a tube."""
    return np.ascontiguousarray(np.concatenate([split(out_w), split(in_w)]))


def merge_waves(w, n):
    """(out_w, in_w), each (N,), from w (4, M)."""
    return merge(w[0:2], n), merge(w[2:4], n)


def junction_columns(n_sections: int) -> int:
    """Columns of the split junction arrays of a tube of n sections (junctions 0 .. n)."""
    return n_sections // 2 + 1


@njit(cache=True)
def wall_junction(k, n, is_kin):
    """The even inner junction that holds section k's wall (:func:`_lossy_share`), or the even
    junction two sections on when that one is kinetic (it has no node); -1 for a tube too short."""
    if n < 3:
        return -1
    if k == 0:
        j = 2
    elif k % 2 == 0:
        j = k
    elif k + 1 <= n - 1:
        j = k + 1
    else:
        j = n - 2
    if is_kin[j]:
        j = j + 2 if j + 2 <= n - 1 else j - 2
    return j if j >= 2 else -1


@njit(cache=True)
def set_kinetic_row(kin, row, area, j, a_c, a_d, tc):
    """Row ``row`` of the kinetic-junction table for junction j, the exit of a constriction of
    area a_c whose jet expands into a_d (Maeda 1982's Borda-Carnot loss, K = (rho/2)(1/a_c - 1/a_d)^2
    for forward flow, none backwards): the arm impedances, the junction's series resistance (walls
    and plain models) and the constriction's area.  tract.model.prepare and :func:`retune_tube`
    both fill the table with it."""
    rho_c = tc.rho * tc.c
    d = 1.0 / a_c - 1.0 / a_d
    kin[row, K_J] = j
    kin[row, K_ZL] = rho_c / area[j - 1]
    kin[row, K_ZR] = rho_c / area[j]
    kin[row, K_R] = junction_resistance(area, j, tc) if (int(tc.mode) == LOSS_WALLS or int(tc.mode) == LOSS_PLAIN) else 0.0
    kin[row, K_FWD] = tc.kinetic_loss * 0.5 * tc.rho * (d * d)
    kin[row, K_BACK] = 0.0
    kin[row, K_AC] = a_c


@njit(cache=True)
def retune_tube(areas_new, w, area, jc, ws, tc, is_kin, kin, rad_state, a_min, src, rate_Hz):
    """Move the supraglottal tube to the areas ``areas_new`` (n,) at a control step (a time-varying
    tract, tract.articulation): every changed section keeps its pressure, and its volume velocity
    if it widens or its particle velocity if it narrows (:func:`set_section_area_passive`), the junctions beside it are recomputed with their lossy states
    carried per unit of element (:func:`refill_junction`), the narrowest constriction's kinetic
    junction follows it (tract.model.constrictions' rule 1: the narrowest section, the one
    farthest from the glottis if several, whose exit expands into a section at least 1 % wider
    downstream) and the lip radiation's state is re-expressed in the new lip impedance
    (rad_state[0] = Z_lip U, rescaled when the lips widen and keep U; a narrowing lip section keeps
    its waves, so u is unchanged).  The air the walls displace (Maeda 1982's continuity term
    -dz dA/dt) enters as node sources ``src`` (MJ,) at the junctions that hold the sections'
    walls (:func:`wall_junction`), spread over the coming control step of 1/rate_Hz seconds
    (so one control step late).  Returns (n_kin, k_narrow): 1 with the kinetic junction in row 0
    of ``kin``, 0 when the lips are the constriction; and the narrowest section."""
    n = area.shape[0]
    # the narrowest section of the new areas and the kinetic junction at its exit
    kn = n - 1
    amin = max(areas_new[n - 1], a_min)
    for k in range(n - 2, -1, -1):
        a = max(areas_new[k], a_min)
        if a < amin:
            amin = a
            kn = k
    j_new = -1
    a_d = 0.0
    if kn < n - 1:
        for k in range(kn + 1, n):
            a = max(areas_new[k], a_min)
            if a > a_d:
                a_d = a
        if a_d >= 1.01 * amin:
            j_new = kn + 1
    j_old = -1
    for j in range(1, n):
        if is_kin[j]:
            j_old = j
            break
    if j_old != j_new:
        if j_old > 0:
            is_kin[j_old] = False
        if j_new > 0:
            is_kin[j_new] = True
    # the sections, and the air their walls displace
    for i in range(src.shape[0]):
        src[i] = 0.0
    lo = n
    hi = -1
    a_lip_old = area[n - 1]
    for k in range(n):
        a = max(areas_new[k], a_min)
        a_old = area[k]
        if set_section_area_passive(w, area, k, a):
            if k < lo:
                lo = k
            hi = k
            jw = wall_junction(k, n, is_kin)
            if jw > 0:
                src[jw // 2] += (a_old - a) * tc.dz_m * rate_Hz
    if hi >= 0:
        # the junctions beside a changed section (j, j + 1) and the even junctions holding its wall
        # (:func:`_lossy_share`: section 0's at junction 2, an odd last section's at n - 2)
        j0 = lo - 1 if lo > 1 else 1
        j1 = hi + 2 if hi + 2 < n - 1 else n - 1
        for j in range(j0, j1 + 1):
            refill_junction(area, tc, jc, ws, j, is_kin)
    for j in (j_old, j_new):
        if j > 0 and j_old != j_new:
            refill_junction(area, tc, jc, ws, j, is_kin)
    if area[n - 1] > a_lip_old:  # the lip section kept its volume velocity U: u = Z_lip U follows Z_lip
        rad_state[0] *= a_lip_old / area[n - 1]
    if j_new < 0:
        return 0, kn
    set_kinetic_row(kin, 0, area, j_new, area[kn], a_d, tc)
    return 1, kn
