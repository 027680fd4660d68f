"""Numba kernels of the Titze & Hunter (2007) posturing model.

The state vector (22 first-order variables of the paper, which counts 44 by listing each variable
and its derivative separately, TH2007 "Solution of the combined differential equations"; and
three more that only the glottis reads):

====  ===========================================================  ======
index  quantity                                                      unit
====  ===========================================================  ======
0-6    tissue forces F_i, i = LCA, IA, PCA, CT, TA, LIG, MUC (eq. 11)  N
7-11   active internal stresses sigma_i of the five muscles (eq. 12)   Pa
12,13  rotational CTJ strain eps_r and its rate (eq. 9)               1, 1/s
14,15  translational CTJ strain eps_t and its rate (eq. 10)           1, 1/s
16,17  arytenoid x-translation xi_a and its rate (eq. 6)              m, m/s
18,19  arytenoid y-translation psi_a and its rate (eq. 7)             m, m/s
20,21  arytenoid rotation theta_a and its rate (eq. 8)                rad, rad/s
22-24  the forces G_i the folds feel in TA, LIG, MUC (eq. 11 with       N
       the fold's passive law, posture.params.FOLD_LAWS): read by the
       glottis rules, never by the joints
====  ===========================================================  ======

Sign conventions (not stated in the readable text of TH2007: inferred from its eqs. 14-15 and
the muscles' roles with the signs of its Table 1, and consistent with the TBCM code of Alzamendi
et al. 2022): x is medio-lateral, positive lateral (xi02 > 0 is an open half-glottis); y is
antero-posterior, positive anterior; theta_a > 0 is counter-clockwise rotation of the right
arytenoid, which adducts the vocal process.

Choices where the sources are silent or disagree (each is tested in tests/test_posture.py;
[C-A] = as coded in Alzamendi et al.'s public TBCM code, not printed in a paper):

* LCA, IA and PCA strains follow the TBCM code, eps_i = -f gamma_i theta_a / L_i with f = 0.7
  [C-A]; a strain along the full line of action makes TA abductory and stops LCA closing the
  glottis (found in our own integrations of eqs. 6-17; the strain law is not in the readable
  text of TH2007, and the TBCM code's is an approximation).
* CT strain eps_CT = -(L0 / L_CT)(eps_t cos(phi) + (w / h) eps_r): the CT shortening that does
  the work F_4 cos(phi) d(L0 eps_t) of eq. 10 and w F_4 d(theta) of eq. 9.  (The TBCM code
  divides by cos(phi), which is not consistent with eq. 10.)
* The ligament and mucosa act on the cricothyroid joint (eqs. 9-10 with F5 + F6 + F7, as TBCM
  does) and on the arytenoid (eqs. 6-8 sum over all seven tissues) along the TA's line of
  action, having no Table 1 entry of their own (see posture.params).
* The forces are relative to the cadaveric preloads (``passive_referenced``: passive stresses
  referenced to the cadaveric strain, so that the cadaveric state is the geometric origin of
  eqs. 14-16).  A tension-only tissue never pushes: as it slackens its relative force falls to
  -A sigma_p(0), the loss of its preload (-0.54 N at TA = 1 for Palaparthi's ligament, whose
  cadaveric stress is 91 kPa).
* The glottis rules read the stress the folds feel, max(0, G_i / A_i), in the TA, ligament and
  mucosa: eq. 11 integrated a second time with each tissue's ``fold_law`` (posture.params:
  FOLD_LAWS, DEFAULT_FOLD_LAWS), the same strain, strain rate and active stress.  G never acts
  on the joints.
* Vocal-process collision (not in TH2007): a lateral force at the tip of stiffness
  20 kappa(theta) / R^2 with a cubic term, as TBCM adds; the rotational damping is raised ten
  times in contact, blended in smoothly over ``collision_smoothing_m`` of penetration.

All kernels are pure: they write into arrays they are given and return a status (0 = ok).
The helpers that take arrays (``kinematics``, ``_interp_row``) are inlined at numba's IR level
(``inline="always"``): a call between separately compiled numba functions passes each array as a
structure and counts references to it, about 10 % of the RHS; the same outputs to the bit, and no
longer to compile.  The tissue strains are written out in the RHS's loop instead: as an inlined
helper taking the arrays and returning from three branches, it made the RHS 2.5 times slower
(340 against 136 ns per evaluation; numba counts references to an inlined helper's array
arguments where it branches, see glottis.kernels).
"""

from __future__ import annotations

import math


from numba import njit

from .params import SCALAR_FIELDS, Scalars  # noqa: F401 (Scalars: the kernels' type, named here too)

# --- state layout ------------------------------------------------------------------------------
N_STATE = 25
I_F = 0  # forces 0..6
I_SIG = 7  # active stresses 7..11
I_ER, I_DER, I_ET, I_DET = 12, 13, 14, 15
I_XA, I_DXA, I_YA, I_DYA, I_TH, I_DTH = 16, 17, 18, 19, 20, 21
I_G = 22  # the forces the folds feel, 22..24 (TA, LIG, MUC): tissue i's at I_G + i - T_TA
T_LCA, T_IA, T_PCA, T_CT, T_TA, T_LIG, T_MUC = 0, 1, 2, 3, 4, 5, 6

# --- derived outputs (columns of `derived`) ----------------------------------------------------
D_XI02, D_PSI02, D_EPS, D_EPS_A, D_EPS_R, D_EPS_T = 0, 1, 2, 3, 4, 5
D_ANGLE, D_POST_GAP, D_PGO_AREA = 6, 7, 8
D_STRESS = 9  # absolute stresses 9..15: LCA..CT F_i / A_i + sigma_ref_i; TA, LIG, MUC max(0, G_i / A_i)
N_DERIVED = 16

# --- scalar parameters: params.Scalars, a named tuple of floats whose fields are
# params.SCALAR_FIELDS (the PostureParams fields, and the three damping coefficients formed from
# them), made by params.kernel_arrays: the kernels read scal.x_caj_m, not an index into a vector

# --- tissue matrix columns (order of params.TISSUE_COLUMNS) -------------------------------------
C_L, C_A, C_S0, C_S2, C_E1, C_E2, C_BEXP, C_SM = 0, 1, 2, 3, 4, 5, 6, 7
C_EM, C_BLEN, C_EDM, C_TA, C_TP, C_TS = 8, 9, 10, 11, 12, 13
C_ALPHA, C_BETA, C_GAMMA, C_SREF = 14, 15, 16, 17
C_FS0, C_FS2, C_FE1, C_FE2, C_FB, C_FOFF = 18, 19, 20, 21, 22, 23  # the law the folds feel (+ offset)
N_TISSUE_COLUMNS = 24

STATUS_OK = 0
STATUS_NONFINITE = 1


@njit(cache=True)
def passive_law(eps, s0, s2, e1, e2, B):
    """Passive stress (Pa) and tangent modulus (Pa) at strain eps.

    Titze (2006) eqs. 2.62-2.63; Hunter, Titze & Alipour (2004) eqs. 13-14:
    0 below eps1; linear -(s0/e1)(eps - e1) up to eps2; plus s2 [exp(B x) - B x - 1], x = eps - eps2.
    """
    if eps < e1:
        return 0.0, 0.0
    modulus = -s0 / e1
    stress = modulus * (eps - e1)
    if eps > e2:
        x = eps - e2
        ex = math.exp(B * x)
        stress += s2 * (ex - B * x - 1.0)
        modulus += s2 * B * (ex - 1.0)
    return stress, modulus


@njit(cache=True)
def velocity_factor(x):
    """Hill-type stress-velocity factor g(x), x = strain rate / maximum strain rate.

    Titze's posture.for (Hunter et al. 2004 eqs. 18-20): shortening (x <= 0)
    g = max(0, (x + 1)/(1 - 3x)); lengthening g = (x + 1/9)/((5/9) x + 1/9), which tends to 1.8.
    """
    if x <= 0.0:
        g = (x + 1.0) / (1.0 - 3.0 * x)
        return g if g > 0.0 else 0.0
    return (x + 1.0 / 9.0) / ((5.0 / 9.0) * x + 1.0 / 9.0)


@njit(cache=True)
def hardening(x, quad, quart, limit):
    """Nonlinear stiffness factor 1 + quad x^2 + H(|x| - limit) quart (|x| - limit)^4 (Titze 2006 3.14-3.19)."""
    ax = abs(x)
    f = 1.0 + quad * x * x
    if ax > limit:
        d = ax - limit
        f += quart * d * d * d * d
    return f


@njit(cache=True)
def smoothstep(u):
    """0 for u <= 0, 1 for u >= 1, 3u^2 - 2u^3 between (C1)."""
    if u <= 0.0:
        return 0.0
    if u >= 1.0:
        return 1.0
    return u * u * (3.0 - 2.0 * u)


@njit(cache=True, inline="always")
def kinematics(y, scal):
    """Vocal-process position and vocal-fold strain from the joint state.

    Returns (xi02, psi02, eps, eps_a, deps_dt, dxi02_dt, cos th, sin th) following TH2007 eqs. 13-17
    (the cosine and sine of the rotation too, so that the collision need not recompute them):
    xi02 = xCAJ - (xCAJ - x02) cos(th) + yCAJ sin(th) + xi_a                      (14)
    psi02 = yCAJ (1 - cos th) - (xCAJ - x02) sin th + psi_a - L0 (eps_r + eps_t)   (15)
    eps = -psi02 / L0 = eps_a + eps_r + eps_t                                       (16, 13)
    eps_a = -[yCAJ (1 - cos th) - (xCAJ - x02) sin th + psi_a] / L0                 (17)
    """
    xc = scal.x_caj_m
    yc = scal.y_caj_m
    x0 = scal.x02_rest_m
    L0 = scal.fold_length_m
    th = y[I_TH]
    dth = y[I_DTH]
    c = math.cos(th)
    s = math.sin(th)
    eps_a = -(yc * (1.0 - c) - (xc - x0) * s + y[I_YA]) / L0
    deps_a = -(yc * s * dth - (xc - x0) * c * dth + y[I_DYA]) / L0
    eps = eps_a + y[I_ER] + y[I_ET]
    deps = deps_a + y[I_DER] + y[I_DET]
    xi02 = xc - (xc - x0) * c + yc * s + y[I_XA]
    dxi02 = (xc - x0) * s * dth + yc * c * dth + y[I_DXA]
    psi02 = -L0 * eps
    return xi02, psi02, eps, eps_a, deps, dxi02, c, s


@njit(cache=True, _nrt=False)
def rhs(y, act, scal, tis, dydt):
    """dy/dt of the posture state y (shape (25,)) for muscle activations act (shape (5,)).

    Writes dydt in place.  Equations of TH2007: Kelvin model (11)-(12), CAJ (6)-(8), CTJ (9)-(10),
    coupled by the adductory strain (13)-(17).
    """
    xi02, psi02, eps, eps_a, deps, dxi02, cos_th, sin_th = kinematics(y, scal)

    # ---- Kelvin force and active stress of every tissue (eqs. 11-12) -----------------------
    for i in range(7):
        # strain and strain rate of tissue i (see the module docstring for the choices), written
        # out here (as an inlined helper it made the RHS 2.5 times slower)
        L = tis[i, C_L]
        if i < 3:  # LCA, IA, PCA: rotation of the arytenoid
            k = -scal.rotation_strain_factor * tis[i, C_GAMMA] / L
            e = k * y[I_TH]
            de = k * y[I_DTH]
        elif i == T_CT:
            k = -scal.fold_length_m / L
            wh = scal.ct_moment_arm_m / scal.ta_moment_arm_m
            cphi = scal.ct_cos_phi
            e = k * (y[I_ET] * cphi + wh * y[I_ER])
            de = k * (y[I_DET] * cphi + wh * y[I_DER])
        else:  # TA, ligament, mucosa: along the fold
            r = scal.fold_length_m / L
            e = eps * r
            de = deps * r
        sp, E = passive_law(e, tis[i, C_S0], tis[i, C_S2], tis[i, C_E1], tis[i, C_E2], tis[i, C_BEXP])
        sp -= tis[i, C_SREF]
        sig = 0.0
        if i < 5:
            sig = y[I_SIG + i]
            # (12)  t_a dsigma/dt + sigma = a sigma_m f(eps) g(eps_dot)
            de_m = e - tis[i, C_EM]
            f = 1.0 - tis[i, C_BLEN] * de_m * de_m
            if f < 0.0:
                f = 0.0
            g = velocity_factor(de / tis[i, C_EDM])
            dydt[I_SIG + i] = (act[i] * tis[i, C_SM] * f * g - sig) / tis[i, C_TA]
        # (11)  t_s dF/dt + F = A [sigma_p(eps) + t_p E(eps) eps_dot + sigma]
        dydt[I_F + i] = (tis[i, C_A] * (sp + tis[i, C_TP] * E * de + sig) - y[I_F + i]) / tis[i, C_TS]
        if i >= T_TA:
            # (11) again with the fold's passive law (posture.params.FOLD_LAWS): the force the
            # folds feel, which the joints never read
            sf, Ef = passive_law(e, tis[i, C_FS0], tis[i, C_FS2], tis[i, C_FE1], tis[i, C_FE2], tis[i, C_FB])
            g = I_G + i - T_TA
            dydt[g] = (tis[i, C_A] * (sf + tis[i, C_FOFF] + tis[i, C_TP] * Ef * de + sig) - y[g]) / tis[i, C_TS]

    # ---- muscle forces on the arytenoid (sums of eqs. 6-8) ------------------------------------
    fx = 0.0
    fy = 0.0
    torque = 0.0
    for i in range(7):
        F = y[I_F + i]
        fx += tis[i, C_ALPHA] * F
        fy += tis[i, C_BETA] * F
        torque += tis[i, C_GAMMA] * F

    # ---- vocal-process collision (TBCM addition) ------------------------------------------------
    th = y[I_TH]
    xc = scal.x_caj_m
    yc = scal.y_caj_m
    x0 = scal.x02_rest_m
    kappa = scal.kappa_N_m_rad * hardening(th, scal.kappa_quad_1_rad2, scal.kappa_quart_1_rad4, scal.kappa_limit_rad)
    damp_r = scal.damp_r_N_m_s_rad
    pen = -xi02
    if pen > 0.0:
        R2 = yc * yc + (xc - x0) * (xc - x0)
        kcol = scal.collision_factor * kappa / R2
        fcol = kcol * pen * (1.0 + scal.collision_cubic * pen * pen / R2)
        # tip position relative to the CAJ centre, y component (eq. 15 without translations)
        ry = -yc * cos_th - (xc - x0) * sin_th
        fx += fcol
        torque += -ry * fcol
        damp_r *= 1.0 + (scal.contact_damping_factor - 1.0) * smoothstep(pen / scal.collision_smoothing_m)

    # ---- cricoarytenoid joint (eqs. 6-8) ----------------------------------------------------------
    xa = y[I_XA]
    ya = y[I_YA]
    kx = scal.kx_N_m * hardening(xa, scal.k_trans_quad_1_m2, scal.k_trans_quart_1_m4, scal.k_trans_limit_m)
    ky = scal.ky_N_m * hardening(ya, scal.k_trans_quad_1_m2, scal.k_trans_quart_1_m4, scal.k_trans_limit_m)
    dydt[I_XA] = y[I_DXA]
    dydt[I_DXA] = (fx - scal.damp_x_N_s_m * y[I_DXA] - kx * xa) / scal.arytenoid_mass_kg
    dydt[I_YA] = y[I_DYA]
    dydt[I_DYA] = (fy - scal.damp_y_N_s_m * y[I_DYA] - ky * ya) / scal.arytenoid_mass_kg
    dydt[I_TH] = y[I_DTH]
    dydt[I_DTH] = (torque - damp_r * y[I_DTH] - kappa * th) / scal.arytenoid_inertia_kg_m2

    # ---- cricothyroid joint (eqs. 9-10) -------------------------------------------------------------
    L0 = scal.fold_length_m
    h = scal.ta_moment_arm_m
    d_r = L0 * y[I_ER]
    d_t = L0 * y[I_ET]
    th_ct = d_r / h
    kr = scal.kr_N_m_rad * (1.0 + scal.kr_trans_1_m * abs(d_t)) * hardening(
        th_ct, scal.kr_quad_1_rad2, scal.kr_quart_1_rad4, scal.kr_limit_rad
    )
    kt = (
        scal.kt_N_m
        * (1.0 + scal.kt_rot_coef * abs(d_r) / (math.pi * h))
        * hardening(d_t, scal.kt_quad_1_m2, scal.kt_quart_1_m4, scal.kt_limit_m)
    )
    f_ct = y[I_F + T_CT]
    f_vf = y[I_F + T_TA] + y[I_F + T_LIG] + y[I_F + T_MUC]
    # (9)  (Ir L0/h) eps_r'' = w F4 - h (F5+F6+F7) - kr (L0/h) eps_r - d_r (L0/h) eps_r'
    Ieff = scal.ctj_inertia_kg_m2 * L0 / h
    dydt[I_ER] = y[I_DER]
    dydt[I_DER] = (
        scal.ct_moment_arm_m * f_ct - h * f_vf - kr * (L0 / h) * y[I_ER] - scal.ctj_rot_damping_N_m_s_rad * (L0 / h) * y[I_DER]
    ) / Ieff
    # (10) Mt L0 eps_t'' = F4 cos(phi) - (F5+F6+F7) - kt L0 eps_t - d_t L0 eps_t'
    Meff = scal.ctj_mass_kg * L0
    dydt[I_ET] = y[I_DET]
    dydt[I_DET] = (
        f_ct * scal.ct_cos_phi - f_vf - kt * L0 * y[I_ET] - scal.ctj_trans_damping_N_s_m * L0 * y[I_DET]
    ) / Meff


@njit(cache=True, inline="always")
def _interp_row(t, act_t, act_v, j, out):
    """Linear interpolation of the activation table at time t (held beyond its ends).

    j is a search hint (index of the segment used last); the new hint is returned.
    """
    m = act_t.shape[0]
    if m == 1 or t <= act_t[0]:
        for k in range(5):
            out[k] = act_v[0, k]
        return 0
    if t >= act_t[m - 1]:
        for k in range(5):
            out[k] = act_v[m - 1, k]
        return m - 2
    if j > m - 2:
        j = m - 2
    while j > 0 and act_t[j] > t:
        j -= 1
    while act_t[j + 1] < t:
        j += 1
    w = (t - act_t[j]) / (act_t[j + 1] - act_t[j])
    for k in range(5):
        out[k] = act_v[j, k] + w * (act_v[j + 1, k] - act_v[j, k])
    return j


#: rows of integrate's work array (N_WORK, N_STATE): the four RK4 stages, the stage state, and
#: the interpolated activations (the first 5 columns of the last row)
N_WORK = 6


# _nrt=False (and rhs's): nothing here allocates (the work array comes from the caller), so numba's
# reference counting, an atomic increment and decrement of every array handed to an inlined helper
# at every step, is left out
@njit(cache=True, nogil=True, _nrt=False)
def integrate(y, t0_s, dt_s, n_steps, act_t, act_v, scal, tis, out, work):
    """Fixed-step classical RK4 (TH2007 "Solution of the combined differential equations").

    y (25,) is the state at t0_s, advanced in place.  out (n_steps + 1, 25) receives the state at
    t0_s + k dt_s, k = 0..n_steps.  act_t (M,), act_v (M, 5): activation table, linearly
    interpolated.  work (N_WORK, 25): scratch.  Returns (status, k): status 0, or 1 with k the
    first step whose state is not finite.
    """
    n = y.shape[0]
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    tmp = work[4]
    a = work[5, :5]
    j = 0
    for i in range(n):
        out[0, i] = y[i]
    for step in range(n_steps):
        t = t0_s + step * dt_s
        j = _interp_row(t, act_t, act_v, j, a)
        rhs(y, a, scal, tis, k1)
        for i in range(n):
            tmp[i] = y[i] + 0.5 * dt_s * k1[i]
        j = _interp_row(t + 0.5 * dt_s, act_t, act_v, j, a)
        rhs(tmp, a, scal, tis, k2)
        for i in range(n):
            tmp[i] = y[i] + 0.5 * dt_s * k2[i]
        rhs(tmp, a, scal, tis, k3)
        for i in range(n):
            tmp[i] = y[i] + dt_s * k3[i]
        j = _interp_row(t + dt_s, act_t, act_v, j, a)
        rhs(tmp, a, scal, tis, k4)
        ok = True
        for i in range(n):
            y[i] += dt_s / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            out[step + 1, i] = y[i]
            if not math.isfinite(y[i]):
                ok = False
        if not ok:
            return STATUS_NONFINITE, step + 1
    return STATUS_OK, n_steps


@njit(cache=True, nogil=True)
def derive(states, scal, tis, out):
    """Derived quantities for each row of states (n, 25) into out (n, N_DERIVED).

    Glottal angle = 2 atan(xi02 / L0) from the vocal-process opening and the fold's rest length
    (TH2007 relate their 60-80 degrees to "a glottal length of 1.0 cm"; synth computes its
    glottal_angle_deg the same way with the glottis model's rest length).  The
    posterior (cartilaginous) glottis is a trapezoid of length ``posterior_length_m`` between
    the vocal-process half-width xi02 and a posterior half-gap g0 + xi_a (TBCM's PGO [C-A]).
    It follows translation only: TH2007 (after Selbie et al. 1998) note that the arytenoid does
    not really rotate about a vertical axis; the "effective rotation" is the projection of a
    rocking that moves the vocal process, not the posterior wall.
    """
    L0 = scal.fold_length_m
    for r in range(states.shape[0]):
        y = states[r]
        xi02, psi02, eps, eps_a, deps, dxi02, _, _ = kinematics(y, scal)
        out[r, D_XI02] = xi02
        out[r, D_PSI02] = psi02
        out[r, D_EPS] = eps
        out[r, D_EPS_A] = eps_a
        out[r, D_EPS_R] = y[I_ER]
        out[r, D_EPS_T] = y[I_ET]
        half = xi02 if xi02 > 0.0 else 0.0
        out[r, D_ANGLE] = 2.0 * math.atan2(half, L0)
        post = scal.posterior_half_gap_m + y[I_XA]
        if post < 0.0:
            post = 0.0
        out[r, D_POST_GAP] = 2.0 * post
        out[r, D_PGO_AREA] = scal.posterior_length_m * (half + post)
        for i in range(T_TA):
            out[r, D_STRESS + i] = y[I_F + i] / tis[i, C_A] + tis[i, C_SREF]
        for i in range(T_TA, 7):
            # the tension the folds feel (posture.params.FOLD_LAWS); a tension-only tissue
            s = y[I_G + i - T_TA] / tis[i, C_A]
            out[r, D_STRESS + i] = s if s > 0.0 else 0.0
    return STATUS_OK
