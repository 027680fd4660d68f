"""The one coupled audio-rate loop: posture drive -> rules -> glottis -> flow -> tract -> lips.

Per sample (the order of LeTalker and the TBCM):

1. interpolate the control-rate posture drive (vocal-process opening, strain, TA activation,
   layer stresses, posterior-glottis area, lung pressure) to the sample time;
2. the vocal-fold model's per-sample parameters (the body cover's: the Titze & Story 2002 rules
   give its masses and stiffnesses), computed ahead, PRE_CH samples at a time, since they depend
   on the drive alone;
3. one step of the folds (the body cover's masses: Heun; RK4 with mechanics_stages = 4) under
   the loads of the previous sample's pressures on the glottis at the start of the sample, as the
   previous sample left it (the body cover's: their mean is the output p_glottis);
4. glottal area (membranous + posterior) and the interactive flow from the incident waves
   (Titze 1984; synth.engine.coupling) with the jet's Borda-Carnot loss, and the turbulence
   noise (Stevens 1971) as a series pressure source at the glottal exit and at the supraglottal
   constriction's exit (Maeda 1982's two sources; the second stream is the first delayed by half
   a second, so the two are uncorrelated over any gesture);
5. the flow enters both tubes at the glottis junction, the tubes scatter in two half-steps
   (lossy junctions, kinetic junctions at the exits of the narrowest constriction and of the
   laryngeal tube), the lips radiate and
   lose the jet's kinetic pressure, and the lungs feed the trachea through the lower airways;
   the subglottal conus follows the glottis's posture-set area at the control rate;
6. outputs, and the aerodynamic forces for the next sample.

Nothing in the per-sample loop allocates, calls Python or draws random numbers: the noise arrives as
an array.

The vocal-fold model is the global ``fold``: a module that keeps the contract of
:mod:`glottis.contract`.  :func:`rules_ahead` and :func:`run_block` are the loop's source, compiled
once per model by :func:`synth.engine.folds.kernel_for` with ``fold`` bound to the model (numba
inlines the model's functions as it would this file's own).
"""

from __future__ import annotations

import math
from collections import namedtuple

from numba import njit

import tract.kernels as TK

from . import coupling

#: the vocal-fold model the loop's source calls: bound per model by synth.engine.folds.kernel_for
fold = None
#: the numba options of the compiled copies (synth.engine.folds.kernel_for) of rules_ahead and of
#: run_block.  The loop's: error_model="numpy": a division by zero gives inf or nan, which the
#: loop's finiteness checks report, instead of a ZeroDivisionError check before every division;
#: _nrt=False: the loop allocates nothing, so it needs none of numba's reference counting, which
#: otherwise increments and decrements every array passed to an inlined helper, sample after
#: sample (atomic operations, each a full memory barrier on x86: a quarter of the loop's time)
INLINE = {"cache": True, "inline": "always"}
LOOP = {"cache": True, "nogil": True, "error_model": "numpy", "_nrt": False}

# --- control-rate drive columns ---------------------------------------------------------------
# the first eight drive the glottis and the tract; the rest pass through to the outputs (posture
# signals and activations), interpolated to the audio rate outside the audio loop
# (:func:`interpolate_drive`) by the same helper the loop uses (:func:`drive_at`)
DR_XI02, DR_STRAIN, DR_TA, DR_SMUC, DR_SLIG, DR_STA, DR_APGO, DR_PLUNG = range(8)
DR_PSI02, DR_ANGLE, DR_CT, DR_LCA, DR_PCA, DR_IA = range(8, 14)
N_DRIVE = 14

# --- the coupling's constants (not the glottis's, the tract's or the posture's) -------------------
#: made once per run by synth.engine.engine.KernelState; the class names are the attribute names
#: (numba's cache pickles the types by reference)
Coupling = namedtuple("Coupling", [
    "rho", "c",  # air density (kg/m^3), sound speed (m/s)
    "mu",  # the air viscosity in the glottis model (Pa s; 0: Bernoulli flow only)
    "r_lung",  # the lungs' reflection (R_aw - Z) / (R_aw + Z) (tract.kernels.lungs)
    "noise_gain",  # the turbulence source's gain (Pa s^3/m^4; Stevens 1971)
    "mic_m",  # the microphone's distance (m)
    "sr",  # the sample rate (Hz, a float)
    "sup_n", "sub_n",  # the tubes' sections (int)
    "n_kin",  # the supraglottal kinetic junctions of the static tube (int)
    "n_conus",  # the subglottal sections that follow the glottis's rest opening (int)
    "lip_mode",  # tract.kernels LIPS_* (int)
    "rad_R", "rad_L", "kappa",  # the lips' radiation and kinetic loss (tract.model.lip_constants)
    "al_sup0", "al_sub0", "al_lip", "al_lung",  # attenuation of the end sections (1 for the walls model)
    "sup_mode", "sub_mode",  # the tubes' tract.kernels LOSS_* codes (int)
    "art",  # True: the supraglottal areas follow the score's control-rate table (a time-varying tract)
    "a_floor",  # the tube's area floor (m^2, TractParams.min_area_m2)
    "lip_noise",  # True: the lips are the static tube's narrowest constriction (its noise source there)
    "k_exit",  # the glottal jet's kinetic loss, a fraction of Borda-Carnot's (glottal_exit_loss_coefficient)
    "h_b0", "h_b1", "h_a1",  # the head's diffraction at the microphone: a first-order shelf (tract.radiation)
])  # fmt: skip
#: the supraglottal tube: its buffer (waves, junction states and coefficients, node sources:
#: tract.model.Tube.kernel_buffer), kinetic junctions, areas, lip radiation state, constants and
#: kinetic flags (tract.kernels layouts)
SupTube = namedtuple("SupTube", ["buffer", "kin", "area", "rad", "tc", "is_kinetic"])
#: the subglottal tube: its buffer, areas, preset areas (the conus opens from them), constants and
#: kinetic flags
SubTube = namedtuple("SubTube", ["buffer", "area", "area0", "tc", "is_kinetic"])

# --- carried scalars (between blocks) ----------------------------------------------------------
M_PS, M_PE, M_U, M_ULIP, M_JDRIVE, M_UC = range(6)  # M_UC: the flow through the supraglottal constriction
M_FL, M_FU, M_FT = 6, 7, 8  # the aerodynamic forces for the next sample (generalised lower, upper; total)
# a scored run's tube between blocks: kinetic junctions in use, the narrowest section, the lips as
# the noise source, the section whose pressure is p_oral
M_NKIN, M_KNARROW, M_LIPNOISE, M_KORAL = 9, 10, 11, 12
M_PFREE, M_POUT = 13, 14  # the last free-field pressure rho/(4 pi r) dU/dt and p_out (the head's shelf)
N_MEM = 15

# --- per-sample outputs: rows of out (N_OUT, n) -------------------------------------------------
O_CONTACT, O_AREA, O_FLOW, O_DFLOW, O_POUT, O_PMOUTH, O_PEPI, O_PGLOT, O_PSUB = range(9)
O_XI02, O_PSI02, O_STRAIN, O_ANGLE, O_CT, O_TA, O_LCA, O_PCA, O_IA = range(9, 18)  # drive pass-through
O_MEMB, O_POST = 18, 19
O_AMIN, O_PORAL = 20, 21  # a scored run's narrowest supraglottal area and the pressure just behind it
O_PCONTACT = 22  # the contact pressure (fold.contact_pressure; the body cover's: at mid-length)
N_OUT = 23
#: (output row, drive column) of the signals that pass through from the posture drive
PASS_THROUGH = ((O_XI02, DR_XI02), (O_PSI02, DR_PSI02), (O_STRAIN, DR_STRAIN), (O_ANGLE, DR_ANGLE), (O_CT, DR_CT),
                (O_TA, DR_TA), (O_LCA, DR_LCA), (O_PCA, DR_PCA), (O_IA, DR_IA))  # fmt: skip

# --- the rules' pre-pass: run_block's work array (pre_size(fold),) -------------------------------
# The fold model's per-sample parameters (the body cover's: the Titze & Story rules and the
# mechanics constants) depend on the posture drive only, not on the state of the folds or the
# tract, so run_block computes them ahead for PRE_CH samples at a time (:func:`rules_ahead`): the
# same operations on the same interpolated drive, hence the same bits.  The body cover's twenty
# divisions and square roots, a sixth of the loop's time one sample at a time (the divider's
# throughput), then run four samples to an AVX2 instruction.  Rows: the model's fold.N_PRE
# fields (fold.pack), then the interpolated drive of the rules.
PRE_CH = 128
N_PRE_IN = 6  # the interpolated drive of the rules, rows fold.N_PRE .. fold.N_PRE + 5 of the work array


def pre_size(model) -> int:
    """The length of the pre-pass's work array for the vocal-fold model ``model``."""
    return (model.N_PRE + N_PRE_IN) * PRE_CH

STATUS_OK = 0
STATUS_GLOTTIS = 1
STATUS_FLOW = 2
STATUS_TRACT = 3


@njit(cache=True, inline="always")
def drive_at(i, dt, drive_t0_s, drive_rate_Hz, m):
    """(j, w): the drive row j and the weight w of row j + 1 for global sample i, the posture
    drive sampled at drive_rate_Hz from drive_t0_s with m rows (linear interpolation, held at
    the ends).  The one interpolation of the drive: the audio loop and :func:`interpolate_drive`
    both use it, so that a signal passed through equals the value the physics saw."""
    u = (i * dt - drive_t0_s) * drive_rate_Hz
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
    return j, w


@njit(cache=True, inline="always")
def drive_value(drive, j, w, col):
    """Column ``col`` of the drive at the place (j, w) that :func:`drive_at` gives."""
    return drive[j, col] + w * (drive[j + 1, col] - drive[j, col])


def rules_ahead(i0, n, dt, drive, drive_t0_s, drive_rate_Hz, m, gc, pre):
    """The fold model's per-sample parameters (fold.params) of global samples i0 .. i0 + n - 1
    (n <= PRE_CH) into pre (pre_size(fold),): field f of sample i0 + k at pre[f * PRE_CH + k]
    (fold.pack).  The loop's source: compiled per model (synth.engine.folds.kernel_for)."""
    c = PRE_CH
    d = fold.N_PRE * c  # the interpolated drive, after the outputs
    for k in range(n):
        j, w = drive_at(i0 + k, dt, drive_t0_s, drive_rate_Hz, m)
        pre[d + k] = drive_value(drive, j, w, DR_XI02)
        pre[d + c + k] = drive_value(drive, j, w, DR_STRAIN)
        pre[d + 2 * c + k] = drive_value(drive, j, w, DR_TA)
        pre[d + 3 * c + k] = drive_value(drive, j, w, DR_SMUC)
        pre[d + 4 * c + k] = drive_value(drive, j, w, DR_SLIG)
        pre[d + 5 * c + k] = drive_value(drive, j, w, DR_STA)
    for k in range(n):  # elementwise, rows a compile-time distance apart: vectorised
        p = fold.params(gc, pre[d + c + k], pre[d + 2 * c + k], pre[d + k], pre[d + 3 * c + k], pre[d + 4 * c + k],
                        pre[d + 5 * c + k])  # fmt: skip
        fold.pack(gc, pre, k, c, p)


@njit(cache=True, nogil=True)
def interpolate_drive(i0, n, drive, drive_t0_s, drive_rate_Hz, sr, rows, cols, out):
    """The drive columns ``cols`` at samples i0 .. i0 + n - 1 into the rows ``rows`` of out."""
    dt = 1.0 / sr
    m = drive.shape[0]
    for s in range(n):
        j, w = drive_at(i0 + s, dt, drive_t0_s, drive_rate_Hz, m)
        for k in range(rows.size):
            c = cols[k]
            out[rows[k], s] = drive_value(drive, j, w, c)


def run_block(i0, n, drive, drive_t0_s, drive_rate_Hz, gc, gstate, sup, sub, q, noise, mem, out, sup_table, pre):
    """Synthesize samples i0 .. i0 + n - 1 (global indices) into out[:, 0:n] (the physics rows;
    the PASS_THROUGH rows are :func:`interpolate_drive`'s).

    drive (m, N_DRIVE): posture drive sampled at drive_rate_Hz from drive_t0_s, covering the
    block.  sup (:data:`SupTube`) and sub (:data:`SubTube`): the two tubes; q
    (:data:`Coupling`): the coupling's constants;
    gc: the fold model's constants (fold.consts); gstate (fold.N_STATE,), the buffers, the
    subglottal areas and mem (N_MEM,) carry over between blocks.  The folds' state is a value
    type within the block (fold.load: value types keep the loop free of reference counting).
    sup_table (m, N): with q.art, the supraglottal areas at the drive rows (tract.articulation), taken up at each control step
    by tract.kernels.retune_tube; the kinetic junction, the lip radiation and the constriction's
    noise source follow the narrowest section.  Rows O_AMIN and O_PORAL are written then only.
    pre (pre_size(fold),): scratch of the pre-pass (:func:`rules_ahead`).  The loop's source:
    compiled per fold model (synth.engine.folds.kernel_for).
    Returns (status, k): 0, or the code of the stage that went non-finite at block sample k.
    """
    sup_b, sup_kin, sup_area, rad_state = sup.buffer, sup.kin, sup.area, sup.rad
    sup_tc, sup_iskin = sup.tc, sup.is_kinetic
    sub_b, sub_area, sub_area0, sub_tc, sub_iskin = sub.buffer, sub.area, sub.area0, sub.tc, sub.is_kinetic
    sup_w, sup_jc, sup_ws, sup_src = TK.buffer_views(sup_b)
    sub_w, sub_jc, sub_ws, _sub_src = TK.buffer_views(sub_b)
    sr = q.sr
    dt = 1.0 / sr
    rho = q.rho
    c = q.c
    sup_n = q.sup_n
    sub_n = q.sub_n
    n_kin = q.n_kin
    n_conus = q.n_conus
    lip_mode = q.lip_mode
    sup_mode = q.sup_mode
    sub_mode = q.sub_mode
    rad_R = q.rad_R
    rad_L = q.rad_L
    kappa = q.kappa
    a_sup = sup_area[0]
    z_sup = rho * c / a_sup
    z_lip = rho * c / sup_area[sup_n - 1]
    m = drive.shape[0]
    art = q.art
    a_floor = q.a_floor
    lip_noise = q.lip_noise
    k_exit = q.k_exit
    k_narrow = 0
    k_oral = 0
    if art:  # the tube as the last block left it
        n_kin = int(mem[M_NKIN])
        k_narrow = int(mem[M_KNARROW])
        k_oral = int(mem[M_KORAL])
        lip_noise = mem[M_LIPNOISE] > 0.0
        rad_R, rad_L, _z0 = TK.lip_radiation_coefficients(sup_area[sup_n - 1], sr, c)
    # the microphone's pressure: a simple source in free space, p = rho/(4 pi r) dU/dt, then the
    # head's on-axis diffraction (a point source on a rigid sphere, Morse & Ingard 1968 sec. 7.2;
    # Flanagan 1960's 9 cm head) as a first-order shelf, +1.0 dB at low frequencies to +5.9 dB
    # (tract.radiation)
    rad_gain = rho / (4.0 * math.pi * q.mic_m)
    h_b0 = q.h_b0
    h_b1 = q.h_b1
    h_a1 = q.h_a1
    g_noise = q.noise_gain
    r_lung = q.r_lung
    al_sup0 = q.al_sup0
    al_sub0 = q.al_sub0
    al_lip = q.al_lip
    al_lung = q.al_lung
    mu = q.mu  # air viscosity in the glottis model (0: Bernoulli flow only)
    st = fold.load(gc, gstate)
    j_prev = int(mem[M_JDRIVE])
    j_off = int(drive_t0_s * drive_rate_Hz + 0.5)  # the block's first drive row, as a global row
    a_sub = sub_area[0]
    z_sub = rho * c / a_sub
    status = STATUS_OK
    done = n
    kc = PRE_CH  # the sample's place in the rules' chunk
    for s in range(n):
        # ---- 1. posture drive at this sample (linear interpolation) -------------------------
        # (the drive of the rules: in their pre-pass, step 2)
        j, w = drive_at(i0 + s, dt, drive_t0_s, drive_rate_Hz, m)
        a_pgo = drive_value(drive, j, w, DR_APGO)
        p_lung = drive_value(drive, j, w, DR_PLUNG)

        # ---- 1b. the conus elasticus opens with the folds (at the control rate) ------------------
        if j + j_off != j_prev and (n_conus > 0 or art):
            j_prev = j + j_off
            if art:  # ---- 1c. the supraglottal tube follows the score (tract.articulation)
                n_kin, k_narrow = TK.retune_tube(sup_table[j], sup_w, sup_area, sup_jc, sup_ws, sup_tc, sup_iskin,
                                                 sup_kin, rad_state, a_floor, sup_src, drive_rate_Hz)  # fmt: skip
                lip_noise = k_narrow == sup_n - 1
                # p_oral: the first section behind the constriction that is at least twice as wide
                k_oral = k_narrow - 1 if k_narrow > 0 else 0
                while k_oral > 0 and sup_area[k_oral] < 2.0 * sup_area[k_narrow]:
                    k_oral -= 1
                a_sup = sup_area[0]
                z_sup = rho * c / a_sup
                z_lip = rho * c / sup_area[sup_n - 1]
                rad_R, rad_L, _z0 = TK.lip_radiation_coefficients(sup_area[sup_n - 1], sr, c)
            if n_conus > 0:
                a_rest = fold.rest_area(gc, drive[j, DR_XI02], drive[j, DR_STRAIN], drive[j, DR_APGO])
                changed = False
                for k in range(n_conus):
                    a_k = sub_area0[k] if sub_area0[k] > a_rest else a_rest
                    if TK.set_section_area(sub_w, sub_area, k, a_k):
                        changed = True
                if changed:
                    for jj in range(1, n_conus + 1):
                        TK.refill_junction(sub_area, sub_tc, sub_jc, sub_ws, jj, sub_iskin)
                    a_sub = sub_area[0]
                    z_sub = rho * c / a_sub

        # ---- 2. the folds' parameters (the body cover's: Titze & Story 2002 rules and the
        # mechanics' constants), PRE_CH samples ahead
        if kc == PRE_CH:
            rules_ahead(i0 + s, min(PRE_CH, n - s), dt, drive, drive_t0_s, drive_rate_Hz, m, gc, pre)
            kc = 0
        p = fold.unpack(gc, pre, kc, PRE_CH)
        kc += 1

        # ---- 3. the folds, under the loads of the glottis and pressures at the end of the last sample
        u_prev = mem[M_U]
        st = fold.step(gc, st, p, mem[M_FL], mem[M_FU], dt)
        if not fold.finite(gc, st):
            status, done = STATUS_GLOTTIS, s
            break
        pg = fold.pressure(gc, p, mem[M_FT])  # mean intraglottal pressure over the sample
        # the glottis at the end of the sample, and the flow path's viscous resistance
        geo = fold.geometry(gc, st, p, mu, a_pgo)
        ag, contact, r_visc = geo.a_memb, geo.contact, geo.r_visc

        # ---- 4. interactive glottal flow (Titze 1984) with the turbulence source -------------
        a_flow = ag + a_pgo
        p_inc_sub = al_sub0 * sub_w[TK.W_IE, 0]
        p_inc_epi = al_sup0 * sup_w[TK.W_IE, 0]
        p_src = 0.0
        if a_flow > 0.0:
            ua = abs(u_prev)
            # Stevens (1971): source pressure ~ U^3 A^-2.5, from the last sample's flow
            p_src = g_noise * ua * ua * ua / (a_flow * a_flow * math.sqrt(a_flow)) * noise[0, s]
        c_src = 0.0  # the same source at the supraglottal constriction's exit (Maeda 1982)
        if n_kin > 0:
            uc = abs(mem[M_UC])
            ac = sup_kin[0, TK.K_AC]
            c_src = g_noise * uc * uc * uc / (ac * ac * math.sqrt(ac)) * noise[1, s]
        l_src = 0.0  # ... or at the lips, when they are the narrowest constriction
        if lip_noise:
            uc = abs(mem[M_UC])
            ac = sup_area[sup_n - 1]
            l_src = g_noise * uc * uc * uc / (ac * ac * math.sqrt(ac)) * noise[1, s]
        U = coupling.glottal_flow(p_inc_sub, p_inc_epi, a_flow, a_sub, a_sup, rho, c, r_visc, p_src, a_sub, k_exit)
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
        f_lip = 0.0
        b_lip = 0.0
        for par in range(2):  # even junctions, then odd; the far ends in the half-step of their parity
            if par == 0:
                TK.scatter_even(sup_b, sup_n, sup_mode, sup_tc)
                TK.scatter_even(sub_b, sub_n, sub_mode, sub_tc)
            else:
                TK.scatter_odd(sup_b, sup_n, sup_mode)
                TK.scatter_odd(sub_b, sub_n, sub_mode)
            for k in range(n_kin):  # row 0: the narrowest constriction, the one with a noise source
                if int(sup_kin[k, TK.K_J]) % 2 == par:
                    if k == 0:
                        mem[M_UC] = TK.kinetic_junction(sup_w, sup_jc, sup_kin, 0, c_src)
                    else:
                        TK.kinetic_junction(sup_w, sup_jc, sup_kin, k, 0.0)
            if sup_n % 2 == par:
                f_lip, b_lip = TK.lips(sup_w, sup_n, al_lip, lip_mode, rad_R, rad_L, kappa, rad_state, l_src)
            if sub_n % 2 == par:
                TK.lungs(sub_w, sub_n, al_lung, p_lung, r_lung)

        # ---- 6. outputs ---------------------------------------------------------------------------
        u_lip = (f_lip - b_lip) / z_lip
        p_free = rad_gain * (u_lip - mem[M_ULIP]) * sr  # p = rho/(4 pi r) dU/dt
        p_out = h_b0 * p_free + h_b1 * mem[M_PFREE] - h_a1 * mem[M_POUT]  # the head's shelf
        mem[M_PFREE] = p_free
        mem[M_POUT] = p_out
        if not math.isfinite(p_out):
            status, done = STATUS_TRACT, s
            break
        out[O_CONTACT, s] = contact
        out[O_PCONTACT, s] = fold.contact_pressure(gc, st, p) if contact > 0.0 else 0.0
        out[O_AREA, s] = a_flow
        out[O_MEMB, s] = ag
        out[O_POST, s] = a_pgo
        out[O_FLOW, s] = U
        out[O_DFLOW, s] = (U - mem[M_U]) * sr
        out[O_POUT, s] = p_out
        out[O_PMOUTH, s] = f_lip + b_lip
        out[O_PEPI, s] = p_epi
        out[O_PGLOT, s] = pg
        out[O_PSUB, s] = p_sub
        mem[M_PS] = p_sub
        mem[M_PE] = p_epi
        mem[M_U] = U
        mem[M_ULIP] = u_lip
        if lip_noise:
            mem[M_UC] = u_lip
        if art:
            out[O_AMIN, s] = sup_area[k_narrow]
            if k_narrow > 0:
                kb = k_oral
                if kb % 2 == 0:
                    out[O_PORAL, s] = sup_w[TK.W_OE, kb // 2] + sup_w[TK.W_IE, kb // 2]
                else:
                    out[O_PORAL, s] = sup_w[TK.W_OO, kb // 2] + sup_w[TK.W_IO, kb // 2]
            else:
                out[O_PORAL, s] = p_epi
        # the forces for the next sample: the subglottal total pressure and the static pressure
        # above the glottis on the glottis as it is now
        pe_static = p_epi - 0.5 * rho * U * U / (a_sup * a_sup)  # static = total - rho u^2 / 2, either way
        mem[M_FL], mem[M_FU], mem[M_FT] = fold.forces(gc, geo, st, p, p_sub, pe_static, a_sup, rho)
    fold.store(gc, gstate, st)
    mem[M_JDRIVE] = j_prev
    if art:
        mem[M_NKIN] = n_kin
        mem[M_KNARROW] = k_narrow
        mem[M_KORAL] = k_oral
        mem[M_LIPNOISE] = 1.0 if lip_noise else 0.0
    return status, done
