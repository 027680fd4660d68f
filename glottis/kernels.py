"""Numba kernels of the triangular body-cover model.

Geometry (A2022, TBCM_Documentation): each cover mass is a bar along the fold; at rest its
medial half-gap is xi (1 - z/L), from xi at the vocal process (z = 0) to 0 at the anterior
commissure (z = L).  A mass displaced by x has half-gap w(z) = x + xi (1 - z/L); where w < 0 the
fold touches its mirror image.  The glottis is symmetric, so areas count both folds.

State (6): x_u, v_u, x_l, v_l, x_b, v_b: displacements (m) of the upper cover, lower cover and
body masses from their rest positions, and their velocities (m/s).

Per-sample parameters (12, from :func:`rules`): L, T, zn, m_u, m_l, m_b, k_u, k_l, k_c, k_b,
xi_u, xi_l.

All functions are pure; none allocates in a per-sample path.

The per-sample code works on value types: the constants (:class:`Consts`, unpacked from the
parameter vector once per block), the rules' output (:class:`Rules`) and the mechanics'
constants (:class:`Mech`) are named tuples of floats, and the state travels as six scalars.
Numba inlines a helper that takes an array (``inline="always"``) with a reference-count
increment and decrement for each array argument, an atomic operation that cannot be removed
where the helper branches; in the audio loop those cost more than the physics.  The functions
taking arrays (``rules``, ``prepare``, ``aero_forces``, ``mechanics``, ``step``, ``areas``,
``observe``) are thin wrappers over the value-type cores, for the tests and the drivers.
"""

from __future__ import annotations

import math
from collections import namedtuple

from numba import njit

# --- glottis constants vector (order of params.KERNEL_FIELDS; checked by a test) -------------
G_L0, G_T0, G_DMUS, G_DLIG, G_DMUC, G_LIGB, G_RHO, G_MUC, G_MUB = 0, 1, 2, 3, 4, 5, 6, 7, 8
G_ZU, G_ZL, G_ZB, G_ZCOL, G_ETA, G_ETACOL, G_COLR = 9, 10, 11, 12, 13, 14, 15
G_CONV0, G_CONV1, G_SEP, G_DELTA, G_STAGES = 16, 17, 18, 19, 20
N_G = 21

# --- per-sample body-cover parameters (output of `rules`) -------------------------------------
R_L, R_T, R_ZN, R_MU, R_ML, R_MB, R_KU, R_KL, R_KC, R_KB, R_XIU, R_XIL = range(12)
N_RULES = 12

# --- state ----------------------------------------------------------------------------------
X_U, V_U, X_L, V_L, X_B, V_B = 0, 1, 2, 3, 4, 5
N_STATE = 6

#: the constants, in the order of the parameter vector (params.KERNEL_FIELDS)
Consts = namedtuple("Consts", ["L0", "T0", "dmus", "dlig", "dmuc", "ligb", "rho", "muc", "mub", "zu", "zl", "zb",
                               "zcol", "eta", "etacol", "colr", "conv0", "conv1", "sep", "delta", "stages"])  # fmt: skip
#: the rules' output, in the order of the R_* indices
Rules = namedtuple("Rules", ["L", "T", "zn", "m_u", "m_l", "m_b", "k_u", "k_l", "k_c", "k_b", "xi_u", "xi_l"])
#: the mechanics' per-sample constants, in the order of the P_* indices
Mech = namedtuple("Mech", ["d_u", "d_l", "d_b", "im_u", "im_l", "im_b", "c_u", "c_l"])


@njit(cache=True, inline="always")
def consts(gp):
    """The parameter vector (N_G,) as :class:`Consts`."""
    return Consts(gp[0], gp[1], gp[2], gp[3], gp[4], gp[5], gp[6], gp[7], gp[8], gp[9], gp[10], gp[11], gp[12],
                  gp[13], gp[14], gp[15], gp[16], gp[17], gp[18], gp[19], gp[20])  # fmt: skip


@njit(cache=True, inline="always")
def rules_from(rp):
    """A rules vector (N_RULES,) as :class:`Rules`."""
    return Rules(rp[0], rp[1], rp[2], rp[3], rp[4], rp[5], rp[6], rp[7], rp[8], rp[9], rp[10], rp[11])


@njit(cache=True, inline="always")
def rules_of(strain, a_ta, xi02_m, sig_muc_Pa, sig_lig_Pa, sig_ta_Pa, c):
    """Titze & Story (2002) rules: body-cover parameters (:class:`Rules`) from posture.

    strain: vocal-fold strain (posture eq. 13); a_ta: TA activation; xi02_m: vocal-process
    half-width; the three layer stresses come from the posture model's Kelvin states (A2022),
    not from TS2002's static stress formulas.  A layer stress below zero (a transient of the
    Kelvin model) is taken as 0: a slack layer carries no tension.  c: :class:`Consts`.
    """
    eps = strain
    L = c.L0 * (1.0 + eps)  # TS2002: L = L0 (1 + eps)
    T = c.T0 / (1.0 + 0.8 * eps)  # (59)
    zn = (1.0 + a_ta) * T / 3.0  # (58), from the bottom
    fb = c.ligb
    shrink = 1.0 + 0.2 * eps
    Db = (a_ta * c.dmus + fb * c.dlig) / shrink  # (60)
    Dc = (c.dmuc + (1.0 - fb) * c.dlig) / shrink  # (61)
    s_muc = sig_muc_Pa if sig_muc_Pa > 0.0 else 0.0
    s_lig = sig_lig_Pa if sig_lig_Pa > 0.0 else 0.0
    s_ta = sig_ta_Pa if sig_ta_Pa > 0.0 else 0.0
    sig_b = (fb * s_lig * c.dlig + s_ta * c.dmus) / Db
    sig_c = (s_muc * c.dmuc + (1.0 - fb) * s_lig * c.dlig) / Dc
    r = zn / T
    muc = c.muc
    pi2 = math.pi * math.pi
    k_l = 2.0 * muc * (L * T / Dc) * r + pi2 * sig_c * (Dc / L) * zn  # (12)
    k_u = 2.0 * muc * (L * T / Dc) * (1.0 - r) + pi2 * sig_c * (Dc / L) * T * (1.0 - r)  # (13)
    k_c = (0.5 * muc * (L * Dc / T) / (1.0 / 3.0 - r * (1.0 - r)) - 2.0 * muc * (L * T / Dc)) * r * (1.0 - r)
    m_l = c.rho * L * T * Dc * r
    m_u = c.rho * L * T * Dc * (1.0 - r)
    k_b = 2.0 * c.mub * (L * T / Db) + pi2 * sig_b * (Db / L) * T
    m_b = c.rho * L * T * Db
    # vocal processes in contact (xi02 <= 0 in the posture model's soft collision) hold the
    # posterior end of the membranous glottis at the midline; the compression is the cartilage's
    xi = xi02_m if xi02_m > 0.0 else 0.0
    return Rules(L, T, zn, m_u, m_l, m_b, k_u, k_l, k_c, k_b, xi, xi + T * (c.conv0 - c.conv1 * a_ta))


@njit(cache=True, inline="always")
def rules(strain, a_ta, xi02_m, sig_muc_Pa, sig_lig_Pa, sig_ta_Pa, gp, out):
    """:func:`rules_of` into the vector out (N_RULES,), from the parameter vector gp."""
    r = rules_of(strain, a_ta, xi02_m, sig_muc_Pa, sig_lig_Pa, sig_ta_Pa, consts(gp))
    for k in range(N_RULES):
        out[k] = r[k]


@njit(cache=True, inline="always")
def mass_geometry(x, xi, L):
    """Open area (both folds), contact fraction, and the integrals of w and w^3 over the
    contacting length, for a bar whose half-gap runs linearly from x + xi (z = 0) to x (z = L)."""
    w0 = x + xi
    w1 = x
    if w0 >= 0.0 and w1 >= 0.0:
        return L * (w0 + w1), 0.0, 0.0, 0.0
    if w0 <= 0.0 and w1 <= 0.0:
        i1 = 0.5 * L * (w0 + w1)
        i3 = 0.25 * L * (w0 * w0 * w0 + w0 * w0 * w1 + w0 * w1 * w1 + w1 * w1 * w1)
        return 0.0, 1.0, i1, i3
    wp = w0 if w0 > w1 else w1
    wn = w1 if w0 > w1 else w0
    frac = -wn / (wp - wn)
    return L * wp * wp / (wp - wn), frac, 0.5 * frac * L * wn, 0.25 * frac * L * wn * wn * wn


@njit(cache=True, inline="always")
def slit_viscous_resistance(a1, a2, L, T, mu):
    """Poiseuille resistance (Pa s/m^3) of a slit of length L whose area runs linearly from a1
    to a2 over the depth T: 12 mu L^2 integral(dz / a^3) = 12 mu L^2 T (a1 + a2) / (2 a1^2 a2^2)
    (Lucero et al. 2015 use the uniform-slit form 12 mu L^2 T / a^3)."""
    return 12.0 * mu * L * L * T * (a1 + a2) / (2.0 * a1 * a1 * a2 * a2)


@njit(cache=True, inline="always")
def kinetic_split(dp, ad, ke, r_visc, rho):
    """Split the transglottal drop dp into the kinetic pressure at the separation area ad and a
    viscous drop: dp = (1 - ke) Pkd + r_visc U with U = ad sqrt(2 Pkd / rho).  Returns
    (Pkd, dp_visc).  Inviscid (r_visc = 0): Pkd = dp / (1 - ke), Titze (2002)."""
    beta = r_visc * ad * math.sqrt(2.0 / rho)
    adp = abs(dp)
    root = 2.0 * adp / (beta + math.sqrt(beta * beta + 4.0 * (1.0 - ke) * adp))  # sqrt(Pkd)
    sign = 1.0 if dp >= 0.0 else -1.0
    return sign * root * root, sign * beta * root


@njit(cache=True, inline="always")
def titze2002_open(ps, pe, a1, a2, x1, x2, L, T, zn, ae, sep, rho, visc):
    """Aerodynamic forces (N) on the lower (f1) and upper (f2) mass surfaces of an open glottis.

    Titze (2002) as coded in LeTalker (model.md 3.3) -- convergent, and divergent with flow
    separation at zd -- with the kinetic pressure Pkd taken from the flow that the drop actually
    drives once the viscous slit loss is included (:func:`kinetic_split`), and that viscous drop
    distributed over the depth as Poiseuille flow in a slit whose area is linear in depth.  For a narrow slit the flow is viscous, the pressure falls
    linearly from ps to pe and the forces tend to those of the closed glottis; without it (mu = 0)
    the pressures are Titze's, which jump at closure for any ps and let a glottis with no
    prephonatory gap oscillate at any lung pressure.  visc: air viscosity (Pa s).
    """
    ad = a2 if a2 < sep * a1 else sep * a1
    q = ad / ae
    if q > 1.0:
        q = 1.0
    ke = 2.0 * q * (1.0 - q)
    r_visc = slit_viscous_resistance(a1, a2, L, T, visc) if visc > 0.0 else 0.0
    pkd, dpv = kinetic_split(ps - pe, ad, ke, r_visc, rho)
    an = (1.0 - zn / T) * a1 + (zn / T) * a2
    # viscous drop: the fraction accumulated by depth z is (a1^-2 - a(z)^-2) / (a1^-2 - a2^-2)
    # for an area linear in z; its integrals over the two masses in closed form
    g_low = zn * zn * a2 * a2 / (T * an * (a1 + a2))
    g_all = T * a2 / (a1 + a2)
    v1 = -dpv * L * g_low
    v2 = -dpv * L * (g_all - g_low)
    if a1 >= a2:  # convergent
        return (L * zn * (ps - (a2 * a2 / (an * a1)) * pkd) + v1,
                L * (T - zn) * (ps - (a2 / an) * pkd) + v2)  # fmt: skip
    tangent = (x1 - x2) / T  # divergent: the flow separates at zd
    zd = -0.2 * x1 / tangent if tangent != 0.0 else T
    if zd < 0.0:
        zd = 0.0
    elif zd > T:
        zd = T
    if zd <= zn:
        return L * zn * ps - L * (zn - zd + (ad / a1) * zd) * pkd + v1, L * (T - zn) * (ps - pkd) + v2
    return (L * zn * (ps - (ad * ad / (an * a1)) * pkd) + v1,
            L * (T - zn) * ps - L * ((T - zd) + (ad / an) * (zd - zn)) * pkd + v2)  # fmt: skip


@njit(cache=True, inline="always")
def titze2002_forces(ps, pe, a1, a2, x1, x2, c1, c2, L, T, zn, ae, sep, delta, rho, visc):
    """Aerodynamic forces (N) on the lower (f1) and upper (f2) masses of the triangular glottis.

    Titze (2002) is applied slice by slice along the fold.  The contact regions of the two masses
    are nested (both start at the anterior commissure), so the length splits into a part where
    both masses are open (fraction 1 - max(c1, c2); the open-glottis distribution of
    :func:`titze2002_open`), a part where only the mass with the larger contact fraction is
    closed (contact line at the nodal point: upper closed -> lower sees ps, upper sees the mean
    ph = (ps + pe)/2; lower closed -> lower sees ph, upper sees pe), and a part where both are
    closed (both see ph).  TBCM instead scales the open-glottis forces by the open fraction,
    which leaves a fully closed glottis with no force to open it.
    """
    ph = 0.5 * (ps + pe)
    cmax = c1 if c1 > c2 else c2
    cmin = c2 if c1 > c2 else c1
    phi_open = 1.0 - cmax
    phi_one = cmax - cmin
    f1 = L * zn * cmin * ph
    f2 = L * (T - zn) * cmin * ph
    if phi_open > 0.0 and a1 > delta and a2 > delta:
        o1, o2 = titze2002_open(ps, pe, a1, a2, x1, x2, L, T, zn, ae, sep, rho, visc)
        f1 += phi_open * o1
        f2 += phi_open * o2
    elif phi_open > 0.0:  # below the closed-area threshold: treat as closed
        f1 += L * zn * phi_open * ph
        f2 += L * (T - zn) * phi_open * ph
    if phi_one > 0.0:
        if c2 > c1:  # upper closed, lower open
            f1 += L * zn * phi_one * ps
            f2 += L * (T - zn) * phi_one * ph
        else:  # lower closed, upper open
            f1 += L * zn * phi_one * ph
            f2 += L * (T - zn) * phi_one * pe
    return f1, f2


@njit(cache=True, inline="always")
def surface_of(xu, xl, r, ps, pe, ae, c, rho, visc):
    """Open areas, contact fractions and aerodynamic forces with the masses at xu, xl:
    (a_upper, a_lower, c_upper, c_lower, f_lower, f_upper).  r: :class:`Rules`; c: :class:`Consts`."""
    au, cu, _, _ = mass_geometry(xu, r.xi_u, r.L)
    al, cl, _, _ = mass_geometry(xl, r.xi_l, r.L)
    f1, f2 = titze2002_forces(ps, pe, al, au, xl + 0.5 * r.xi_l, xu + 0.5 * r.xi_u, cl, cu, r.L, r.T, r.zn, ae, c.sep,
                              c.delta, rho, visc)  # fmt: skip
    return au, al, cu, cl, f1, f2


@njit(cache=True, inline="always")
def areas_of(xu, xl, r):
    """(upper open area, lower open area, contact area) with the masses at xu, xl."""
    au, cu, _, _ = mass_geometry(xu, r.xi_u, r.L)
    al, cl, _, _ = mass_geometry(xl, r.xi_l, r.L)
    return au, al, r.L * ((r.T - r.zn) * cu + r.zn * cl)


@njit(cache=True, inline="always")
def areas(y, rp):
    """(upper open area, lower open area, contact area) at state y."""
    return areas_of(y[X_U], y[X_L], rules_from(rp))


# --- per-sample constants of the mechanics (from `prepare`) --------------------------------------
P_DU, P_DL, P_DB, P_IMU, P_IML, P_IMB, P_CU, P_CL = range(8)
N_PRE = 8


@njit(cache=True, inline="always")
def mech_of(r, c):
    """Constants of one sample's mechanics (:class:`Mech`): sqrt(m k) of the three dampers
    (d = 2 zeta sqrt(m k), ST1995), reciprocal masses, and the collision stiffness per length
    h/L = 3 k / L."""
    return Mech(2.0 * math.sqrt(r.m_u * r.k_u), 2.0 * math.sqrt(r.m_l * r.k_l), 2.0 * c.zb * math.sqrt(r.m_b * r.k_b),
                1.0 / r.m_u, 1.0 / r.m_l, 1.0 / r.m_b, c.colr * r.k_u / r.L, c.colr * r.k_l / r.L)  # fmt: skip


@njit(cache=True, inline="always")
def prepare(rp, gp, pre):
    """:func:`mech_of` into the vector pre (N_PRE,)."""
    m = mech_of(rules_from(rp), consts(gp))
    for k in range(N_PRE):
        pre[k] = m[k]


@njit(cache=True, inline="always")
def aero_forces(y, rp, ps, pe, ae, gp, rho, visc):
    """Aerodynamic forces (N) on the lower and upper masses at state y (T2002, slice by slice)."""
    _, _, _, _, f1, f2 = surface_of(y[X_U], y[X_L], rules_from(rp), ps, pe, ae, consts(gp), rho, visc)
    return f1, f2


@njit(cache=True)
def observe(y, rp, ps, pe, ae, gp, rho, visc):
    """(upper open area, lower open area, contact area, mean intraglottal pressure) at state y."""
    au, al, contact = areas(y, rp)
    f1, f2 = aero_forces(y, rp, ps, pe, ae, gp, rho, visc)
    return au, al, contact, (f1 + f2) / (rp[R_L] * rp[R_T])


@njit(cache=True, inline="always")
def accelerations(xu, vu, xl, vl, xb, vb, r, m, c, fe_l, fe_u):
    """Accelerations (upper, lower, body) of the three-mass body-cover model under given
    aerodynamic forces (ST1995 eqs. 1-3 with the A2022 triangular contact): springs with cubic
    terms, coupling spring, dampers (damping ratio raised by zeta_col times the contact
    fraction), collision.  r: :class:`Rules`, m: :class:`Mech`, c: :class:`Consts`."""
    eta = c.eta
    eta_c = c.etacol
    _, cu, i1u, i3u = mass_geometry(xu, r.xi_u, r.L)
    _, cl, i1l, i3l = mass_geometry(xl, r.xi_l, r.L)
    # collision: -h/L * integral of (w + eta_col w^3) over the contacting length
    fcol_u = -m.c_u * (i1u + eta_c * i3u)
    fcol_l = -m.c_l * (i1l + eta_c * i3l)
    du = xu - xb
    dl = xl - xb
    fku = -r.k_u * (du + eta * du * du * du)
    fkl = -r.k_l * (dl + eta * dl * dl * dl)
    fkb = -r.k_b * (xb + eta * xb * xb * xb)
    fdu = -(c.zu + c.zcol * cu) * m.d_u * (vu - vb)
    fdl = -(c.zl + c.zcol * cl) * m.d_l * (vl - vb)
    fdb = -m.d_b * vb
    fkc = -r.k_c * (xl - xu)
    return ((fku + fdu - fkc + fe_u + fcol_u) * m.im_u,
            (fkl + fdl + fkc + fe_l + fcol_l) * m.im_l,
            (fkb + fdb - (fku + fdu + fkl + fdl)) * m.im_b)  # fmt: skip


@njit(cache=True, inline="always")
def mechanics(y, rp, pre, gp, fe_l, fe_u, dy):
    """dy/dt of the three-mass model (state vector y (6,) -> dy (6,)); see :func:`accelerations`."""
    m = Mech(pre[0], pre[1], pre[2], pre[3], pre[4], pre[5], pre[6], pre[7])
    au, al, ab = accelerations(y[X_U], y[V_U], y[X_L], y[V_L], y[X_B], y[V_B], rules_from(rp), m, consts(gp), fe_l,
                               fe_u)  # fmt: skip
    dy[X_U] = y[V_U]
    dy[V_U] = au
    dy[X_L] = y[V_L]
    dy[V_L] = al
    dy[X_B] = y[V_B]
    dy[V_B] = ab


@njit(cache=True, inline="always")
def step_of(xu, vu, xl, vl, xb, vb, r, c, ps, pe, ae, rho, visc, dt_s):
    """Advance the masses one sample.  Returns (x_u, v_u, x_l, v_l, x_b, v_b, f_lower, f_upper):
    the new state and the aerodynamic forces (N) that acted over the sample.

    The aerodynamic forces are evaluated once, from the state at the start of the sample and the
    pressures of the previous sample, and held over the step, since the tract exchanges pressures
    only once per sample anyway (so the coupled scheme is first order in the sample period
    whatever integrates the masses).  The mechanics (springs, dampers, collision) are integrated
    by Heun's method (explicit trapezoid, second order: ``mechanics_stages = 2``, the default) or
    by classical RK4 (``mechanics_stages = 4``, as LeTalker does).  Heun takes two evaluations
    of the accelerations instead of four; on the bundled |hi-hi-hi| and sustained voices it moves
    F0 by < 0.1 %, voicing times by < 0.5 ms and the level by < 0.05 dB against RK4
    (tests/test_hihihi.py).  Alzamendi's TBCM uses a first-order Taylor step [C-A], which moved
    F0 by 1 % here.
    """
    m = mech_of(r, c)
    _, _, _, _, fe_l, fe_u = surface_of(xu, xl, r, ps, pe, ae, c, rho, visc)
    h = dt_s
    h2 = 0.5 * dt_s
    a1u, a1l, a1b = accelerations(xu, vu, xl, vl, xb, vb, r, m, c, fe_l, fe_u)
    if c.stages < 3.0:  # Heun: Euler predictor, trapezoidal corrector
        v2u, v2l, v2b = vu + h * a1u, vl + h * a1l, vb + h * a1b
        a2u, a2l, a2b = accelerations(xu + h * vu, v2u, xl + h * vl, v2l, xb + h * vb, v2b, r, m, c, fe_l, fe_u)
        return (xu + h2 * (vu + v2u), vu + h2 * (a1u + a2u), xl + h2 * (vl + v2l), vl + h2 * (a1l + a2l),
                xb + h2 * (vb + v2b), vb + h2 * (a1b + a2b), fe_l, fe_u)  # fmt: skip
    # classical RK4
    v2u, v2l, v2b = vu + h2 * a1u, vl + h2 * a1l, vb + h2 * a1b
    a2u, a2l, a2b = accelerations(xu + h2 * vu, v2u, xl + h2 * vl, v2l, xb + h2 * vb, v2b, r, m, c, fe_l, fe_u)
    v3u, v3l, v3b = vu + h2 * a2u, vl + h2 * a2l, vb + h2 * a2b
    a3u, a3l, a3b = accelerations(xu + h2 * v2u, v3u, xl + h2 * v2l, v3l, xb + h2 * v2b, v3b, r, m, c, fe_l, fe_u)
    v4u, v4l, v4b = vu + h * a3u, vl + h * a3l, vb + h * a3b
    a4u, a4l, a4b = accelerations(xu + h * v3u, v4u, xl + h * v3l, v4l, xb + h * v3b, v4b, r, m, c, fe_l, fe_u)
    h6 = dt_s / 6.0
    return (xu + h6 * (vu + 2.0 * v2u + 2.0 * v3u + v4u), vu + h6 * (a1u + 2.0 * a2u + 2.0 * a3u + a4u),
            xl + h6 * (vl + 2.0 * v2l + 2.0 * v3l + v4l), vl + h6 * (a1l + 2.0 * a2l + 2.0 * a3l + a4l),
            xb + h6 * (vb + 2.0 * v2b + 2.0 * v3b + v4b), vb + h6 * (a1b + 2.0 * a2b + 2.0 * a3b + a4b), fe_l, fe_u)  # fmt: skip


@njit(cache=True, inline="always")
def step(y, rp, ps, pe, ae, gp, rho, visc, dt_s, pre):
    """:func:`step_of` on the state vector y (6,), in place.  Returns 0, or 1 if the state is
    not finite.  pre (N_PRE,) receives the sample's mechanics constants."""
    r = rules_from(rp)
    c = consts(gp)
    prepare(rp, gp, pre)
    xu, vu, xl, vl, xb, vb, _, _ = step_of(y[X_U], y[V_U], y[X_L], y[V_L], y[X_B], y[V_B], r, c, ps, pe, ae, rho,
                                           visc, dt_s)  # fmt: skip
    y[X_U], y[V_U], y[X_L], y[V_L], y[X_B], y[V_B] = xu, vu, xl, vl, xb, vb
    status = 0
    for i in range(N_STATE):
        if not math.isfinite(y[i]):
            status = 1
    return status
