"""Slow, plain-Python twins of the numba kernels, written again from the equations.

Each twin reads the frozen parameter dataclasses directly (not the flattened kernel arrays), so
an indexing or flattening mistake in a kernel shows up as a disagreement.
"""

from __future__ import annotations

import math

# ----------------------------------------------------------------------------------------------
# posture: Titze & Hunter (2007) eqs. 6-17
# ----------------------------------------------------------------------------------------------


def _passive(t, e):
    if e < t.eps1:
        return 0.0, 0.0
    s = -(t.sigma0_Pa / t.eps1) * (e - t.eps1)
    E = -(t.sigma0_Pa / t.eps1)
    if e > t.eps2:
        s += t.sigma2_Pa * (math.exp(t.B * (e - t.eps2)) - t.B * (e - t.eps2) - 1)
        E += t.sigma2_Pa * t.B * (math.exp(t.B * (e - t.eps2)) - 1)
    return s, E


def _g(x):
    if x <= 0:
        return max(0.0, (x + 1) / (1 - 3 * x))
    return (x + 1 / 9) / (5 / 9 * x + 1 / 9)


def _hard(x, q, qq, lim):
    return 1 + q * x**2 + (qq * (abs(x) - lim) ** 4 if abs(x) > lim else 0.0)


def posture_rhs(p, y, act):
    """dy/dt as a list, for PostureParams p, state y (22) and activations act (LCA, IA, PCA, CT, TA)."""
    names = ["LCA", "IA", "PCA", "CT", "TA", "LIG", "MUC"]
    F = dict(zip(names, y[0:7]))
    sig = dict(zip(names[:5], y[7:12]))
    a = dict(zip(names[:5], act))
    er, der, et, det, xa, dxa, ya, dya, th, dth = y[12:22]
    L0 = p.fold_length_m
    xc, yc, x0 = p.x_caj_m, p.y_caj_m, p.x02_rest_m
    # eqs. 13-17
    eps_a = -(yc * (1 - math.cos(th)) - (xc - x0) * math.sin(th) + ya) / L0
    deps_a = -(yc * math.sin(th) - (xc - x0) * math.cos(th)) * dth / L0 - dya / L0
    eps = eps_a + er + et
    deps = deps_a + der + det
    xi02 = xc - (xc - x0) * math.cos(th) + yc * math.sin(th) + xa

    dF, dsig = {}, {}
    for n in names:
        t = p.tissue(n)
        if n in ("LCA", "IA", "PCA"):
            e = -p.rotation_strain_factor * t.gamma_m * th / t.rest_length_m
            de = -p.rotation_strain_factor * t.gamma_m * dth / t.rest_length_m
        elif n == "CT":
            r = p.ct_moment_arm_m / p.ta_moment_arm_m
            e = -(L0 / t.rest_length_m) * (et * p.ct_cos_phi + r * er)
            de = -(L0 / t.rest_length_m) * (det * p.ct_cos_phi + r * der)
        else:
            e = eps * L0 / t.rest_length_m
            de = deps * L0 / t.rest_length_m
        sp, E = _passive(t, e)
        if p.passive_referenced:
            sp -= _passive(t, 0.0)[0]
        s_act = sig.get(n, 0.0)
        dF[n] = (t.area_m2 * (sp + t.t_par_s * E * de + s_act) - F[n]) / t.t_ser_s
        if n in sig:
            f = max(0.0, 1 - t.b * (e - t.eps_m) ** 2)
            dsig[n] = (a[n] * t.sigma_max_Pa * f * _g(de / t.strain_rate_max_1_s) - sig[n]) / t.t_act_s

    fx = sum(p.tissue(n).alpha * F[n] for n in names)
    fy = sum(p.tissue(n).beta * F[n] for n in names)
    tq = sum(p.tissue(n).gamma_m * F[n] for n in names)
    kappa = p.kappa_N_m_rad * _hard(th, p.kappa_quad_1_rad2, p.kappa_quart_1_rad4, p.kappa_limit_rad)
    dr = p.kappa_ref_N_m_rad * p.t_ar_s
    if xi02 < 0:
        pen = -xi02
        R2 = yc**2 + (xc - x0) ** 2
        fc = p.collision_factor * kappa / R2 * pen * (1 + p.collision_cubic * pen**2 / R2)
        fx += fc
        tq += (yc * math.cos(th) + (xc - x0) * math.sin(th)) * fc
        u = min(1.0, pen / p.collision_smoothing_m)
        dr *= 1 + (p.contact_damping_factor - 1) * (3 * u**2 - 2 * u**3)
    kx = p.kx_N_m * _hard(xa, p.k_trans_quad_1_m2, p.k_trans_quart_1_m4, p.k_trans_limit_m)
    ky = p.ky_N_m * _hard(ya, p.k_trans_quad_1_m2, p.k_trans_quart_1_m4, p.k_trans_limit_m)
    ddxa = (fx - p.kx_ref_N_m * p.t_ax_s * dxa - kx * xa) / p.arytenoid_mass_kg
    ddya = (fy - p.ky_ref_N_m * p.t_ay_s * dya - ky * ya) / p.arytenoid_mass_kg
    ddth = (tq - dr * dth - kappa * th) / p.arytenoid_inertia_kg_m2

    h, w = p.ta_moment_arm_m, p.ct_moment_arm_m
    d_r, d_t = L0 * er, L0 * et
    kr = p.kr_N_m_rad * (1 + p.kr_trans_1_m * abs(d_t)) * _hard(d_r / h, p.kr_quad_1_rad2, p.kr_quart_1_rad4, p.kr_limit_rad)
    kt = p.kt_N_m * (1 + p.kt_rot_coef * abs(d_r) / (math.pi * h)) * _hard(d_t, p.kt_quad_1_m2, p.kt_quart_1_m4, p.kt_limit_m)
    fvf = F["TA"] + F["LIG"] + F["MUC"]
    dder = (w * F["CT"] - h * fvf - kr * L0 / h * er - p.ctj_rot_damping_N_m_s_rad * L0 / h * der) / (p.ctj_inertia_kg_m2 * L0 / h)
    ddet = (F["CT"] * p.ct_cos_phi - fvf - kt * L0 * et - p.ctj_trans_damping_N_s_m * L0 * det) / (p.ctj_mass_kg * L0)

    return ([dF[n] for n in names] + [dsig[n] for n in names[:5]]
            + [der, dder, det, ddet, dxa, ddxa, dya, ddya, dth, ddth])  # fmt: skip
