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


# ----------------------------------------------------------------------------------------------
# glottis: Titze & Story (2002) rules, triangular body-cover model, Titze (2002) pressures
# ----------------------------------------------------------------------------------------------
def gl_rules(strain, a_ta, xi02, s_muc, s_lig, s_ta, g):
    """Body-cover parameters as a dict, from a glottis.BodyCoverParams g."""
    e = strain
    L = g.rest_length_m * (1 + e)
    T = g.rest_thickness_m / (1 + 0.8 * e)
    zn = (1 + a_ta) * T / 3
    f = g.ligament_body_fraction
    Db = (a_ta * g.depth_muscle_m + f * g.depth_ligament_m) / (1 + 0.2 * e)
    Dc = (g.depth_mucosa_m + (1 - f) * g.depth_ligament_m) / (1 + 0.2 * e)
    s_muc, s_lig, s_ta = max(s_muc, 0.0), max(s_lig, 0.0), max(s_ta, 0.0)
    sb = (f * s_lig * g.depth_ligament_m + s_ta * g.depth_muscle_m) / Db
    sc = (s_muc * g.depth_mucosa_m + (1 - f) * s_lig * g.depth_ligament_m) / Dc
    r = zn / T
    mc, mb = g.shear_cover_Pa, g.shear_body_Pa
    xi = max(xi02, 0.0)
    return {
        "L": L, "T": T, "zn": zn,
        "kl": 2 * mc * L * T / Dc * r + math.pi**2 * sc * Dc / L * zn,
        "ku": 2 * mc * L * T / Dc * (1 - r) + math.pi**2 * sc * Dc / L * T * (1 - r),
        "kc": (0.5 * mc * L * Dc / T / (1 / 3 - r * (1 - r)) - 2 * mc * L * T / Dc) * r * (1 - r),
        "ml": g.density_kg_m3 * L * T * Dc * r,
        "mu": g.density_kg_m3 * L * T * Dc * (1 - r),
        "kb": 2 * mb * L * T / Db + math.pi**2 * sb * Db / L * T,
        "mb": g.density_kg_m3 * L * T * Db,
        "xiu": xi,
        "xil": xi + T * (g.convergence_per_thickness - g.convergence_ta_per_thickness * a_ta),
    }  # fmt: skip


def gl_geometry(x, xi, L):
    """(open area of both folds, contact fraction, int w dz and int w^3 dz over the contact) for
    w(z) = x + xi (1 - z/L), through antiderivatives of the positive and negative parts."""
    w0, w1 = x + xi, x
    if w0 == w1:
        return 2 * L * max(w0, 0.0), (1.0 if w0 < 0 else 0.0), L * min(w0, 0.0), L * min(w0, 0.0) ** 3
    k = L / (w0 - w1)  # dz/dw (w decreases from w0 to w1 as z runs 0 -> L)
    pos = lambda w: max(w, 0.0) ** 2 / 2
    neg1 = lambda w: min(w, 0.0) ** 2 / 2
    neg3 = lambda w: min(w, 0.0) ** 4 / 4
    area = 2 * k * (pos(w0) - pos(w1))
    frac = (min(0.0, max(w0, w1)) - min(0.0, min(w0, w1))) / abs(w0 - w1)
    i1 = k * (neg1(w0) - neg1(w1))
    i3 = k * (neg3(w0) - neg3(w1))
    return area, frac, i1, i3


def gl_open_forces(ps, pe, a1, a2, x1, x2, L, T, zn, ae, sep, rho, mu):
    ad = min(a2, sep * a1)
    q = min(ad / ae, 1.0)
    ke = 2 * q * (1 - q)
    rv = 12 * mu * L**2 * T * (a1 + a2) / (2 * a1**2 * a2**2) if mu > 0 else 0.0
    # dp = (1 - ke) Pkd + rv ad sqrt(2 Pkd / rho): solve the quadratic in sqrt(Pkd)
    dp = ps - pe
    beta = rv * ad * math.sqrt(2 / rho)
    s = (-beta + math.sqrt(beta**2 + 4 * (1 - ke) * abs(dp))) / (2 * (1 - ke))
    pkd = math.copysign(s * s, dp)
    dpv = math.copysign(beta * s, dp)
    an = a1 + (a2 - a1) * zn / T
    # viscous drop fraction g(z) for a linear area, integrated numerically-free:
    g_low = zn**2 * a2**2 / (T * an * (a1 + a2))
    g_up = T * a2 / (a1 + a2) - g_low
    if a1 >= a2:
        f1 = L * zn * ps - L * zn * a2**2 / (an * a1) * pkd
        f2 = L * (T - zn) * ps - L * (T - zn) * a2 / an * pkd
    else:
        tangent = (x1 - x2) / T
        zd = min(max(-0.2 * x1 / tangent, 0.0), T) if tangent != 0 else T
        if zd <= zn:
            f1 = L * zn * ps - L * (zn - zd + ad / a1 * zd) * pkd
            f2 = L * (T - zn) * (ps - pkd)
        else:
            f1 = L * zn * (ps - ad**2 / (an * a1) * pkd)
            f2 = L * (T - zn) * ps - L * ((T - zd) + ad / an * (zd - zn)) * pkd
    return f1 - dpv * L * g_low, f2 - dpv * L * g_up


def gl_forces(ps, pe, a1, a2, x1, x2, c1, c2, L, T, zn, ae, sep, delta, rho, mu):
    ph = (ps + pe) / 2
    both_closed = min(c1, c2)
    one_closed = max(c1, c2) - both_closed
    both_open = 1 - max(c1, c2)
    f1 = both_closed * L * zn * ph
    f2 = both_closed * L * (T - zn) * ph
    if both_open > 0:
        if a1 > delta and a2 > delta:
            o1, o2 = gl_open_forces(ps, pe, a1, a2, x1, x2, L, T, zn, ae, sep, rho, mu)
        else:
            o1, o2 = L * zn * ph, L * (T - zn) * ph
        f1 += both_open * o1
        f2 += both_open * o2
    if one_closed > 0:
        if c2 > c1:
            f1 += one_closed * L * zn * ps
            f2 += one_closed * L * (T - zn) * ph
        else:
            f1 += one_closed * L * zn * ph
            f2 += one_closed * L * (T - zn) * pe
    return f1, f2


def gl_aero(y, r, ps, pe, ae, g, rho, mu):
    xu, _, xl, _, _, _ = y
    L, T, zn = r["L"], r["T"], r["zn"]
    au, cu, _, _ = gl_geometry(xu, r["xiu"], L)
    al, cl, _, _ = gl_geometry(xl, r["xil"], L)
    return gl_forces(ps, pe, al, au, xl + r["xil"] / 2, xu + r["xiu"] / 2, cl, cu, L, T, zn, ae,
                     g.separation_ratio, g.closed_area_m2, rho, mu)  # fmt: skip


def gl_mechanics(y, r, g, fl, fu):
    xu, vu, xl, vl, xb, vb = y
    L = r["L"]
    _, cu, i1u, i3u = gl_geometry(xu, r["xiu"], L)
    _, cl, i1l, i3l = gl_geometry(xl, r["xil"], L)
    colu = -g.collision_ratio * r["ku"] / L * (i1u + g.eta_collision_m2 * i3u)
    coll = -g.collision_ratio * r["kl"] / L * (i1l + g.eta_collision_m2 * i3l)
    spring = lambda k, d: -k * (d + g.eta_m2 * d**3)
    fku, fkl, fkb = spring(r["ku"], xu - xb), spring(r["kl"], xl - xb), spring(r["kb"], xb)
    fdu = -2 * (g.zeta_upper + g.zeta_collision * cu) * math.sqrt(r["mu"] * r["ku"]) * (vu - vb)
    fdl = -2 * (g.zeta_lower + g.zeta_collision * cl) * math.sqrt(r["ml"] * r["kl"]) * (vl - vb)
    fdb = -2 * g.zeta_body * math.sqrt(r["mb"] * r["kb"]) * vb
    fkc = -r["kc"] * (xl - xu)
    return [vu, (fku + fdu - fkc + fu + colu) / r["mu"], vl, (fkl + fdl + fkc + fl + coll) / r["ml"],
            vb, (fkb + fdb - fku - fdu - fkl - fdl) / r["mb"]]  # fmt: skip


def gl_rk4(y, r, ps, pe, ae, g, rho, mu, h):
    """One sample: aerodynamic forces from the state at its start, held; RK4 on the mechanics."""
    fl, fu = gl_aero(y, r, ps, pe, ae, g, rho, mu)
    f = lambda s: gl_mechanics(s, r, g, fl, fu)
    k1 = f(y)
    k2 = f([a + h / 2 * b for a, b in zip(y, k1)])
    k3 = f([a + h / 2 * b for a, b in zip(y, k2)])
    k4 = f([a + h * b for a, b in zip(y, k3)])
    return [a + h / 6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(y, k1, k2, k3, k4)]


def gl_heun(y, r, ps, pe, ae, g, rho, mu, h):
    """One sample: aerodynamic forces from the state at its start, held; Heun (explicit
    trapezoid) on the mechanics."""
    fl, fu = gl_aero(y, r, ps, pe, ae, g, rho, mu)
    f = lambda s: gl_mechanics(s, r, g, fl, fu)
    k1 = f(y)
    k2 = f([a + h * b for a, b in zip(y, k1)])
    return [a + h / 2 * (b + c) for a, b, c in zip(y, k1, k2)]


def gl_step(y, r, ps, pe, ae, g, rho, mu, h):
    """The integrator the parameters name (``mechanics_stages``)."""
    return (gl_rk4 if g.mechanics_stages == 4 else gl_heun)(y, r, ps, pe, ae, g, rho, mu, h)


# ----------------------------------------------------------------------------------------------
# tract: Kelly-Lochbaum junctions, lips, lungs, interactive flow
# ----------------------------------------------------------------------------------------------
def kl_junction(f_in, b_in, a_left, a_right):
    """Pressure-wave scattering written from continuity of pressure and volume velocity:
    f_in + b_out = f_out + b_in and a_left (f_in - b_out) = a_right (f_out - b_in)."""
    f_out = (2 * a_left * f_in + (a_right - a_left) * b_in) / (a_left + a_right)
    b_out = f_out + b_in - f_in
    return f_out, b_out


def flow_naive(ps_inc, pe_inc, a, a_sub, a_epi, rho, c, r_visc):
    """Solve dp(U) = 2 (ps_inc - pe_inc) - rho c (1/a_sub + 1/a_epi) U by bisection."""
    if a <= 0:
        return 0.0
    q = min(a / a_epi, 1.0)
    kt = 1 - 2 * q * (1 - q)
    target = 2 * (ps_inc - pe_inc)

    def resid(U):
        return kt * rho * U * abs(U) / (2 * a * a) + r_visc * U + rho * c * (1 / a_sub + 1 / a_epi) * U - target

    lo, hi = -1.0, 1.0
    for _ in range(200):
        mid = (lo + hi) / 2
        if resid(mid) > 0:
            hi = mid
        else:
            lo = mid
    return (lo + hi) / 2


def coupled_naive(n, drive, drive_rate, g, tp, sup_area, sub_area, sr, noise, lip_mode="radiation"):
    """The whole audio-rate loop of synth.kernels.run_block, in plain Python, from rest.

    drive: rows of (xi02, strain, a_ta, s_muc, s_lig, s_ta, a_pgo, p_lung) at drive_rate from t = 0.
    Returns a dict of per-sample lists."""
    rho, c, mu = tp.air_density_kg_m3, tp.sound_speed_m_s, tp.air_viscosity_Pa_s if tp.viscous_flow else 0.0
    dz = c / (2 * sr)
    alpha_sup = [max(0.0, 1 - tp.supraglottal_loss * dz / math.sqrt(a)) for a in sup_area]
    alpha_sub = [max(0.0, 1 - tp.subglottal_loss * dz / math.sqrt(a)) for a in sub_area]
    N, M = len(sup_area), len(sub_area)
    so, si = [0.0] * N, [0.0] * N  # supraglottal waves (away from / towards the glottis)
    bo, bi = [0.0] * M, [0.0] * M  # subglottal
    y = [0.0] * 6
    ps = pe = u_prev = ulip_prev = 0.0
    # lip radiation (bilinear transform of R || L, written out again)
    R = 128 / (9 * math.pi**2)
    Lr = 2 * sr * 8 * math.sqrt(sup_area[-1] / math.pi) / (3 * math.pi * c)
    f_prev = b_prev = 0.0
    out = {k: [] for k in ("contact", "area", "flow", "p_out", "p_mouth", "p_epi", "p_sub", "p_glot")}

    def half_step(o, i, alpha, area, parity):
        for j in range(2 if parity == 0 else 1, len(area), 2):
            f_out, b_out = kl_junction(alpha[j - 1] * o[j - 1], alpha[j] * i[j], area[j - 1], area[j])
            o[j], i[j - 1] = f_out, b_out

    for s in range(n):
        u = s / sr * drive_rate
        j = min(max(int(math.floor(u)), 0), len(drive) - 2)
        w = min(max(u - j, 0.0), 1.0)
        d = [drive[j][k] + w * (drive[j + 1][k] - drive[j][k]) for k in range(8)]
        r = gl_rules(d[1], d[2], d[0], d[3], d[4], d[5], g)
        f1, f2 = gl_aero(y, r, ps, pe, sup_area[0], g, rho, mu)  # the forces over the sample: its p_glottis
        y = gl_step(y, r, ps, pe, sup_area[0], g, rho, mu, 1 / sr)
        au, cu, _, _ = gl_geometry(y[0], r["xiu"], r["L"])
        al, cl, _, _ = gl_geometry(y[2], r["xil"], r["L"])
        a_flow = min(au, al) + d[6]
        rv = 12 * mu * r["L"] ** 2 * r["T"] * ((al + d[6]) + (au + d[6])) / (2 * (al + d[6]) ** 2 * (au + d[6]) ** 2) if a_flow > 0 and mu > 0 else 0.0
        ps_inc, pe_inc = alpha_sub[0] * bi[0], alpha_sup[0] * si[0]
        U = flow_naive(ps_inc, pe_inc, a_flow, sub_area[0], sup_area[0], rho, c, rv)
        re = rho * abs(U) / (tp.air_viscosity_Pa_s * r["L"])
        if re > tp.aspiration_reynolds_critical:
            U += tp.aspiration_gain_m3_s * (re**2 - tp.aspiration_reynolds_critical**2) * noise[s]
        so[0] = pe_inc + rho * c / sup_area[0] * U
        bo[0] = ps_inc - rho * c / sub_area[0] * U
        p_sub, p_epi = ps_inc + bo[0], pe_inc + so[0]
        lip = None
        for parity in (0, 1):
            half_step(so, si, alpha_sup, sup_area, parity)
            half_step(bo, bi, alpha_sub, sub_area, parity)
            if N % 2 == parity:
                f = alpha_sup[-1] * so[-1]
                if lip_mode == "radiation":
                    b = ((-R - Lr + R * Lr) * f + (-R + Lr - R * Lr) * f_prev + (-R + Lr + R * Lr) * b_prev) / (R + Lr + R * Lr)
                else:
                    b = -f
                f_prev, b_prev = f, b
                si[-1] = b
                lip = (f, b)
            if M % 2 == parity:
                bi[-1] = tp.lung_reflection * alpha_sub[-1] * bo[-1] + (1 - tp.lung_reflection) / 2 * d[7]
        f, b = lip
        ulip = (f - b) * sup_area[-1] / (rho * c)
        out["p_out"].append(rho / (2 * math.pi * tp.mic_distance_m) * (ulip - ulip_prev) * sr)
        out["contact"].append(r["L"] * ((r["T"] - r["zn"]) * cu + r["zn"] * cl))
        out["area"].append(a_flow)
        out["flow"].append(U)
        out["p_mouth"].append(f + b)
        out["p_epi"].append(p_epi)
        out["p_sub"].append(p_sub)
        out["p_glot"].append((f1 + f2) / (r["L"] * r["T"]))
        ps, pe, u_prev, ulip_prev = p_sub, p_epi, U, ulip
    return out
