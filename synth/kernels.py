"""The one coupled audio-rate loop: posture drive -> rules -> glottis -> flow -> tract -> lips.

Per sample (the order of LeTalker and the TBCM):

1. interpolate the control-rate posture drive (vocal-process opening, strain, TA activation,
   layer stresses, posterior-glottis area, lung pressure) to the sample time;
2. the Titze & Story (2002) rules give the body-cover masses and stiffnesses;
3. one step of the masses (Heun; RK4 with mechanics_stages = 4) under the aerodynamic forces
   of the previous sample's pressures on the glottis at the start of the sample (their mean is
   the output p_glottis);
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
# the first eight drive the glottis and the tract; the rest are only interpolated to the audio
# rate for the outputs (posture signals and activations)
DR_XI02, DR_STRAIN, DR_ATA, DR_SMUC, DR_SLIG, DR_STA, DR_APGO, DR_PLUNG = range(8)
DR_PSI02, DR_ANGLE, DR_ACT, DR_ALCA, DR_APCA, DR_AIA = range(8, 14)
N_DRIVE = 14

# --- constants vector --------------------------------------------------------------------------
C_RHO, C_C, C_MU, C_RLUNG, C_REC, C_NGAIN, C_MIC, C_SR, C_VISC = range(9)
C_ASUP, C_ASUB, C_ALIP = 9, 10, 11  # areas (m^2) of the first supraglottal, first subglottal, last section
N_CONST = 12

# --- carried scalars (between blocks) ----------------------------------------------------------
M_PS, M_PE, M_U, M_ULIP = range(4)
N_MEM = 4

# --- per-sample outputs: rows of out (N_OUT, n) -------------------------------------------------
O_CONTACT, O_AREA, O_FLOW, O_DFLOW, O_POUT, O_PMOUTH, O_PEPI, O_PGLOT, O_PSUB = range(9)
O_XI02, O_PSI02, O_STRAIN, O_ANGLE, O_ACT, O_ATA, O_ALCA, O_APCA, O_AIA = range(9, 18)
N_OUT = 18

STATUS_OK = 0
STATUS_GLOTTIS = 1
STATUS_FLOW = 2
STATUS_TRACT = 3


@njit(cache=True, nogil=True)
def run_block(i0, n, drive, drive_t0_s, drive_rate_Hz, gp, gstate, sup_n, sup_co, sup_w, sub_n, sub_co, sub_w,
              lip_mode, lip_coefs, rad_state, const, noise, mem, out):
    """Synthesize samples i0 .. i0 + n - 1 (global indices) into out[:, 0:n].

    drive (m, N_DRIVE): posture drive sampled at drive_rate_Hz from drive_t0_s, covering the
    block.  gstate (6,), the split waves sup_w and sub_w (tract.kernels layout),
    rad_state (2,), mem (N_MEM,) carry over between blocks; sup_co and sub_co are the tubes'
    split coefficients, sup_n and sub_n their numbers of sections.  The glottis state is carried
    in scalars within the block (glottis.kernels: value types keep the loop free of reference
    counting).
    Returns (status, k): 0, or the code of the stage that went non-finite at block sample k.
    """
    sr = const[C_SR]
    dt = 1.0 / sr
    rho = const[C_RHO]
    c = const[C_C]
    a_sup = const[C_ASUP]
    a_sub = const[C_ASUB]
    z_sup = rho * c / a_sup
    z_sub = rho * c / a_sub
    z_lip = rho * c / const[C_ALIP]
    m = drive.shape[0]
    a2, a1, b2, b1 = lip_coefs[0], lip_coefs[1], lip_coefs[2], lip_coefs[3]
    rad_gain = rho / (2.0 * math.pi * const[C_MIC])
    rec2 = const[C_REC] * const[C_REC]
    r_lung = const[C_RLUNG]
    a_sup_in0 = sup_co[TK.C_AE, 0]  # attenuation of the first sections (the in-waves reaching the glottis)
    a_sub_in0 = sub_co[TK.C_AE, 0]
    mu = const[C_MU] * const[C_VISC]  # air viscosity in the glottis model (0: Bernoulli flow only)
    gc = GK.consts(gp)
    xu, vu, xl, vl, xb, vb = (gstate[GK.X_U], gstate[GK.V_U], gstate[GK.X_L], gstate[GK.V_L], gstate[GK.X_B],
                              gstate[GK.V_B])  # fmt: skip
    status = STATUS_OK
    done = n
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
        r = GK.rules_of(eps, a_ta, xi02, s_muc, s_lig, s_ta, gc)

        # ---- 3. masses, under last sample's pressures ------------------------------------------
        ps = mem[M_PS]
        pe = mem[M_PE]
        xu, vu, xl, vl, xb, vb, f_l, f_u = GK.step_of(xu, vu, xl, vl, xb, vb, r, gc, ps, pe, a_sup, rho, mu, dt)
        if not (math.isfinite(xu) and math.isfinite(vu) and math.isfinite(xl) and math.isfinite(vl)
                and math.isfinite(xb) and math.isfinite(vb)):  # fmt: skip
            status, done = STATUS_GLOTTIS, s
            break
        pg = (f_l + f_u) / (r.L * r.T)  # mean intraglottal pressure over the sample
        au, al, contact = GK.areas_of(xu, xl, r)  # the glottis at the end of the sample
        ag = au if au < al else al

        # ---- 4. interactive glottal flow (Titze 1984) + aspiration noise ---------------------
        a_flow = ag + a_pgo
        p_inc_sub = a_sub_in0 * sub_w[TK.W_IE, 0]
        p_inc_epi = a_sup_in0 * sup_w[TK.W_IE, 0]
        r_visc = 0.0
        if a_flow > 0.0 and mu > 0.0:
            r_visc = GK.slit_viscous_resistance(al + a_pgo, au + a_pgo, r.L, r.T, mu)
        U = TK.glottal_flow(p_inc_sub, p_inc_epi, a_flow, a_sub, a_sup, rho, c, r_visc)
        re = rho * abs(U) / (const[C_MU] * r.L)
        if re * re > rec2:
            U += const[C_NGAIN] * (re * re - rec2) * noise[s]
        if not math.isfinite(U):
            status, done = STATUS_FLOW, s
            break

        # ---- 5. tubes: glottis junction, two half-steps, lips and lungs -------------------------
        o_epi = p_inc_epi + z_sup * U
        o_sub = p_inc_sub - z_sub * U
        sup_w[TK.W_OE, 0] = o_epi
        sub_w[TK.W_OE, 0] = o_sub
        p_epi = p_inc_epi + o_epi
        p_sub = p_inc_sub + o_sub
        TK.scatter_even(sup_w, sup_co, sup_n)
        TK.scatter_even(sub_w, sub_co, sub_n)
        f_lip = 0.0
        b_lip = 0.0
        if sup_n % 2 == 0:
            f_lip, b_lip = TK.lips(sup_w, sup_co, sup_n, lip_mode, a2, a1, b2, b1, rad_state)
        if sub_n % 2 == 0:
            TK.lungs(sub_w, sub_co, sub_n, p_lung, r_lung)
        TK.scatter_odd(sup_w, sup_co, sup_n)
        TK.scatter_odd(sub_w, sub_co, sub_n)
        if sup_n % 2 == 1:
            f_lip, b_lip = TK.lips(sup_w, sup_co, sup_n, lip_mode, a2, a1, b2, b1, rad_state)
        if sub_n % 2 == 1:
            TK.lungs(sub_w, sub_co, sub_n, p_lung, r_lung)

        # ---- 6. outputs ---------------------------------------------------------------------------
        u_lip = (f_lip - b_lip) / z_lip
        p_out = rad_gain * (u_lip - mem[M_ULIP]) * sr  # p = rho/(2 pi r) dU/dt
        if not math.isfinite(p_out):
            status, done = STATUS_TRACT, s
            break
        out[O_CONTACT, s] = contact
        out[O_AREA, s] = a_flow
        out[O_FLOW, s] = U
        out[O_DFLOW, s] = (U - mem[M_U]) * sr
        out[O_POUT, s] = p_out
        out[O_PMOUTH, s] = f_lip + b_lip
        out[O_PEPI, s] = p_epi
        out[O_PGLOT, s] = pg
        out[O_PSUB, s] = p_sub
        out[O_XI02, s] = xi02
        out[O_STRAIN, s] = eps
        out[O_ATA, s] = a_ta
        out[O_PSI02, s] = drive[j, DR_PSI02] + w * (drive[j + 1, DR_PSI02] - drive[j, DR_PSI02])
        out[O_ANGLE, s] = drive[j, DR_ANGLE] + w * (drive[j + 1, DR_ANGLE] - drive[j, DR_ANGLE])
        out[O_ACT, s] = drive[j, DR_ACT] + w * (drive[j + 1, DR_ACT] - drive[j, DR_ACT])
        out[O_ALCA, s] = drive[j, DR_ALCA] + w * (drive[j + 1, DR_ALCA] - drive[j, DR_ALCA])
        out[O_APCA, s] = drive[j, DR_APCA] + w * (drive[j + 1, DR_APCA] - drive[j, DR_APCA])
        out[O_AIA, s] = drive[j, DR_AIA] + w * (drive[j + 1, DR_AIA] - drive[j, DR_AIA])
        mem[M_PS] = p_sub
        mem[M_PE] = p_epi
        mem[M_U] = U
        mem[M_ULIP] = u_lip
    gstate[GK.X_U], gstate[GK.V_U], gstate[GK.X_L], gstate[GK.V_L], gstate[GK.X_B], gstate[GK.V_B] = xu, vu, xl, vl, xb, vb
    return status, done


def _guard_cache():
    from . import _cache

    _cache.guard(run_block, [GK.__file__, TK.__file__])


_guard_cache()
