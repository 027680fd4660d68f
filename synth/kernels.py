"""The one coupled audio-rate loop: posture drive -> rules -> glottis -> flow -> tract -> lips.

Per sample (the order of LeTalker and the TBCM):

1. interpolate the control-rate posture drive (vocal-process opening, strain, TA activation,
   layer stresses, posterior-glottis area, lung pressure) to the sample time;
2. the Titze & Story (2002) rules give the body-cover masses and stiffnesses;
3. one RK4 step of the masses under the pressures of the previous sample;
4. glottal area (membranous + posterior) and the interactive flow from the incident waves
   (Titze 1984), plus aspiration noise above the critical Reynolds number;
5. the flow enters both tubes at the glottis junction, the tubes scatter in two half-steps,
   the lips radiate and the lungs feed the trachea;
6. outputs.

Nothing here allocates, calls Python or draws random numbers: the noise arrives as an array.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import glottis.kernels as GK
import tract.kernels as TK

# --- control-rate drive columns ---------------------------------------------------------------
DR_XI02, DR_STRAIN, DR_ATA, DR_SMUC, DR_SLIG, DR_STA, DR_APGO, DR_PLUNG = range(8)
N_DRIVE = 8

# --- constants vector --------------------------------------------------------------------------
C_RHO, C_C, C_MU, C_RLUNG, C_REC, C_NGAIN, C_MIC, C_SR, C_VISC = range(9)
N_CONST = 9

# --- carried scalars (between blocks) ----------------------------------------------------------
M_PS, M_PE, M_U, M_ULIP = range(4)
N_MEM = 4

# --- per-sample outputs ---------------------------------------------------------------------------
O_CONTACT, O_AREA, O_FLOW, O_DFLOW, O_POUT, O_PMOUTH, O_PEPI, O_PGLOT, O_PSUB, O_XU, O_XL = range(11)
N_OUT = 11

STATUS_OK = 0
STATUS_GLOTTIS = 1
STATUS_FLOW = 2
STATUS_TRACT = 3


@njit(cache=True, nogil=True)
def run_block(i0, n, drive, drive_t0_s, drive_rate_Hz, gp, gstate, rp,
              sup_area, sup_refl, sup_alpha, sup_out, sup_in,
              sub_area, sub_refl, sub_alpha, sub_out, sub_in,
              lip_mode, lip_coefs, rad_state, const, noise, mem, out, work):
    """Synthesize samples i0 .. i0 + n - 1 (global indices) into out[0:n].

    drive (m, N_DRIVE): posture drive sampled at drive_rate_Hz from drive_t0_s, covering the
    block.  gstate (6,), rp (12,), waves, rad_state (2,), mem (N_MEM,) carry over between
    blocks.  work: (6, >= 8) scratch for the RK4 stages (row 5: the mechanics' constants).
    Returns (status, k): 0, or the code of the stage that went non-finite at block sample k.
    """
    sr = const[C_SR]
    dt = 1.0 / sr
    rho = const[C_RHO]
    c = const[C_C]
    z_sup = rho * c / sup_area[0]
    z_sub = rho * c / sub_area[0]
    z_lip = rho * c / sup_area[sup_area.shape[0] - 1]
    n_sup = sup_area.shape[0]
    n_sub = sub_area.shape[0]
    m = drive.shape[0]
    a2, a1, b2, b1 = lip_coefs[0], lip_coefs[1], lip_coefs[2], lip_coefs[3]
    rad_gain = rho / (2.0 * math.pi * const[C_MIC])
    rec2 = const[C_REC] * const[C_REC]
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    tmp = work[4]
    pre = work[5]
    mu = const[C_MU] * const[C_VISC]  # air viscosity in the glottis model (0: Bernoulli flow only)
    for s in range(n):
        # ---- 1. posture drive at this sample (linear interpolation) -------------------------
        u = ((i0 + s) * dt - drive_t0_s) * drive_rate_Hz
        j = int(math.floor(u))
        if j < 0:
            j = 0
        if j > m - 2:
            j = m - 2
        w = u - j
        if w < 0.0:
            w = 0.0
        if w > 1.0:
            w = 1.0
        xi02 = drive[j, DR_XI02] + w * (drive[j + 1, DR_XI02] - drive[j, DR_XI02])
        eps = drive[j, DR_STRAIN] + w * (drive[j + 1, DR_STRAIN] - drive[j, DR_STRAIN])
        a_ta = drive[j, DR_ATA] + w * (drive[j + 1, DR_ATA] - drive[j, DR_ATA])
        s_muc = drive[j, DR_SMUC] + w * (drive[j + 1, DR_SMUC] - drive[j, DR_SMUC])
        s_lig = drive[j, DR_SLIG] + w * (drive[j + 1, DR_SLIG] - drive[j, DR_SLIG])
        s_ta = drive[j, DR_STA] + w * (drive[j + 1, DR_STA] - drive[j, DR_STA])
        a_pgo = drive[j, DR_APGO] + w * (drive[j + 1, DR_APGO] - drive[j, DR_APGO])
        p_lung = drive[j, DR_PLUNG] + w * (drive[j + 1, DR_PLUNG] - drive[j, DR_PLUNG])

        # ---- 2. Titze & Story (2002) rules ------------------------------------------------------
        GK.rules(eps, a_ta, xi02, s_muc, s_lig, s_ta, gp, rp)

        # ---- 3. masses, under last sample's pressures ------------------------------------------
        ps = mem[M_PS]
        pe = mem[M_PE]
        if GK.step(gstate, rp, ps, pe, sup_area[0], gp, rho, mu, dt, k1, k2, k3, k4, tmp, pre) != 0:
            return STATUS_GLOTTIS, s
        au, al, contact, pg = GK.observe(gstate, rp, ps, pe, sup_area[0], gp, rho, mu)
        ag = au if au < al else al

        # ---- 4. interactive glottal flow (Titze 1984) + aspiration noise ---------------------
        a_flow = ag + a_pgo
        p_inc_sub = sub_alpha[0] * sub_in[0]
        p_inc_epi = sup_alpha[0] * sup_in[0]
        r_visc = 0.0
        if a_flow > 0.0 and mu > 0.0:
            r_visc = GK.slit_viscous_resistance(al + a_pgo, au + a_pgo, rp[GK.R_L], rp[GK.R_T], mu)
        U = TK.glottal_flow(p_inc_sub, p_inc_epi, a_flow, sub_area[0], sup_area[0], rho, c, r_visc)
        re = rho * abs(U) / (const[C_MU] * rp[GK.R_L])
        if re * re > rec2:
            U += const[C_NGAIN] * (re * re - rec2) * noise[s]
        if not math.isfinite(U):
            return STATUS_FLOW, s

        # ---- 5. tubes: glottis junction, two half-steps, lips and lungs -------------------------
        sup_out[0] = p_inc_epi + z_sup * U
        sub_out[0] = p_inc_sub - z_sub * U
        p_sub = p_inc_sub + sub_out[0]
        p_epi = p_inc_epi + sup_out[0]
        TK.scatter(sup_out, sup_in, sup_refl, sup_alpha, 0)
        TK.scatter(sub_out, sub_in, sub_refl, sub_alpha, 0)
        f_lip = 0.0
        b_lip = 0.0
        if n_sup % 2 == 0:
            f_lip, b_lip = TK.lips(sup_out, sup_in, sup_alpha, lip_mode, a2, a1, b2, b1, rad_state)
        if n_sub % 2 == 0:
            TK.lungs(sub_out, sub_in, sub_alpha, p_lung, const[C_RLUNG])
        TK.scatter(sup_out, sup_in, sup_refl, sup_alpha, 1)
        TK.scatter(sub_out, sub_in, sub_refl, sub_alpha, 1)
        if n_sup % 2 == 1:
            f_lip, b_lip = TK.lips(sup_out, sup_in, sup_alpha, lip_mode, a2, a1, b2, b1, rad_state)
        if n_sub % 2 == 1:
            TK.lungs(sub_out, sub_in, sub_alpha, p_lung, const[C_RLUNG])

        # ---- 6. outputs ---------------------------------------------------------------------------
        u_lip = (f_lip - b_lip) / z_lip
        p_out = rad_gain * (u_lip - mem[M_ULIP]) * sr  # p = rho/(2 pi r) dU/dt
        if not math.isfinite(p_out):
            return STATUS_TRACT, s
        out[s, O_CONTACT] = contact
        out[s, O_AREA] = a_flow
        out[s, O_FLOW] = U
        out[s, O_DFLOW] = (U - mem[M_U]) * sr
        out[s, O_POUT] = p_out
        out[s, O_PMOUTH] = f_lip + b_lip
        out[s, O_PEPI] = p_epi
        out[s, O_PGLOT] = pg
        out[s, O_PSUB] = p_sub
        out[s, O_XU] = gstate[GK.X_U]
        out[s, O_XL] = gstate[GK.X_L]
        mem[M_PS] = p_sub
        mem[M_PE] = p_epi
        mem[M_U] = U
        mem[M_ULIP] = u_lip
    return STATUS_OK, n


def _guard_cache():
    from . import _cache

    _cache.guard(run_block, [GK.__file__, TK.__file__])


_guard_cache()
