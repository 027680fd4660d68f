"""Thin drivers of the posture model: validate, allocate, call the kernels, wrap the result."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import kernels as K
from .errors import ParameterError, SimulationDiverged
from .params import MUSCLES, TISSUES, PostureParams, fold_stress, kernel_arrays, parameter_set

#: Default posture step: 0.25 ms (4 kHz), for every use (synth runs, posture-only runs, the
#: figures).  RK4 is stable up to ~0.4 ms with these constants (the CTJ translational damping,
#: d/M ~ 4000 1/s, is the stiffest part); against 0.1 ms the step responses of each muscle at
#: full activation move by < 2e-7 in strain and < 5e-9 m in xi02 (measured over 0.3 s), and a
#: synthesis's voicing times, F0 and level not at all
#: (tests/test_hihihi.py::test_posture_at_4kHz_changes_nothing_that_matters).
DEFAULT_DT_S = 2.5e-4
#: Step of the cadaveric settling (2 s from rest, no activation): 0.1 ms, the equilibrium every
#: run starts from (finer than DEFAULT_DT_S because the settling starts far from equilibrium;
#: the result is then polished by a root solve)
CADAVERIC_DT_S = 1e-4
#: The most steps :func:`simulate` takes in one call: its track holds every step (the state, 22
#: values, the derived quantities, 16, the activations, 5, and the time: 352 bytes a step), so
#: 1.2 million steps are 0.42 GB: 300 s at the default step, 1.2 s at 1e-6 s (a synth run
#: integrates 1-s blocks, so every posture.dt_s it allows fits).  Longer: a coarser dt_s, or
#: several calls, each from the last one's final_state and time (initial_state, t0_s).
MAX_STEPS = 1_200_000
#: bytes a step of the track holds (float64: state, derived, activation, time)
_BYTES_PER_STEP = 8 * (K.N_STATE + K.N_DERIVED + len(MUSCLES) + 1)


@dataclass(frozen=True)
class Activation:
    """Muscle activations 0..1 over time: a table (t_s (M,), values (M, 5) in MUSCLES order).

    Linearly interpolated between rows and held constant before the first and after the last.
    Build with :meth:`constant`, :meth:`from_arrays` or :meth:`from_breakpoints`.
    """

    t_s: np.ndarray
    values: np.ndarray

    def __post_init__(self):
        t = np.ascontiguousarray(self.t_s, dtype=np.float64).reshape(-1)
        v = np.ascontiguousarray(self.values, dtype=np.float64)
        if v.ndim != 2 or v.shape != (t.size, len(MUSCLES)):
            raise ParameterError(
                f"activation table must have shape ({t.size}, {len(MUSCLES)}), got {v.shape}"
            )
        if t.size == 0:
            raise ParameterError("activation table is empty")
        if not np.all(np.isfinite(t)):
            raise ParameterError("activation time stamps contain NaN or Inf")
        if t.size > 1 and np.any(np.diff(t) <= 0):
            k = int(np.argmax(np.diff(t) <= 0))
            raise ParameterError(
                f"activation time stamps must increase: t[{k}]={t[k]:g} s, t[{k + 1}]={t[k + 1]:g} s"
            )
        for j, m in enumerate(MUSCLES):
            col = v[:, j]
            bad = ~np.isfinite(col) | (col < 0.0) | (col > 1.0)
            if bad.any():
                k = int(np.argmax(bad))
                raise ParameterError(
                    f"activation {m}={float(col[k])!r} at t={t[k]:g} s is outside the allowed range [0, 1]"
                )
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "values", v)

    @classmethod
    def constant(cls, **levels: float) -> "Activation":
        """Constant activations, e.g. ``Activation.constant(PCA=1.0)``; muscles not named are 0."""
        return cls(np.zeros(1), np.array([[_level(levels, m) for m in MUSCLES]]))

    @classmethod
    def from_arrays(cls, t_s, **columns) -> "Activation":
        """Per-muscle arrays on a common time axis; a scalar holds that muscle constant."""
        t = np.asarray(t_s, dtype=np.float64).reshape(-1)
        unknown = set(columns) - set(MUSCLES)
        if unknown:
            raise ParameterError(f"unknown muscle name(s) {sorted(unknown)}; muscles are {MUSCLES}")
        v = np.zeros((t.size, len(MUSCLES)))
        for j, m in enumerate(MUSCLES):
            if m in columns:
                c = np.asarray(columns[m], dtype=np.float64)
                if c.ndim == 0:
                    v[:, j] = float(c)
                elif c.shape != t.shape:
                    raise ParameterError(
                        f"activation {m}: {c.size} values for {t.size} time stamps"
                    )
                else:
                    v[:, j] = c
        return cls(t, v)

    def at(self, t_s) -> np.ndarray:
        """Activations (n, 5) at times t_s, interpolated as the kernels do."""
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        if self.t_s.size == 1:
            return np.repeat(self.values, t.size, axis=0)
        if t.size == 0:
            return np.zeros((0, 5))
        # only the rows that bracket t: the same values, without copying a long (EMG) table's
        # columns for every block of a run
        lo = max(int(np.searchsorted(self.t_s, t.min(), "right")) - 1, 0)
        hi = min(int(np.searchsorted(self.t_s, t.max(), "left")) + 1, self.t_s.size)
        ts, vs = self.t_s[lo:hi], self.values[lo:hi]
        return np.stack([np.interp(t, ts, vs[:, j]) for j in range(5)], axis=1)


def _level(levels: dict, m: str) -> float:
    unknown = set(levels) - set(MUSCLES)
    if unknown:
        raise ParameterError(f"unknown muscle name(s) {sorted(unknown)}; muscles are {MUSCLES}")
    return float(levels.get(m, 0.0))


class _Column:
    """A named view of a :class:`PostureTrack`: column ``col`` of its ``array`` ("state" or
    "derived"), one value a step."""

    def __init__(self, array: str, col: int):
        self.array, self.col = array, col

    def __get__(self, track, owner=None):
        return self if track is None else getattr(track, self.array)[:, self.col]


@dataclass(frozen=True)
class PostureTrack:
    """Result of a posture run, sampled every ``1 / rate_Hz`` seconds from ``t_s[0]``.

    Positions in metres, angles in radians unless the name says ``_deg``, forces in newtons,
    stresses in pascals.  ``state`` keeps the full kernel state (n, 25) so a run can be continued.
    """

    rate_Hz: float
    t_s: np.ndarray
    state: np.ndarray
    derived: np.ndarray
    activation: np.ndarray
    params: PostureParams

    # -- named views: columns of state and derived --------------------------------------------
    xi02_m = _Column("derived", K.D_XI02)
    psi02_m = _Column("derived", K.D_PSI02)
    strain = _Column("derived", K.D_EPS)
    strain_adductory = _Column("derived", K.D_EPS_A)
    strain_rotational = _Column("derived", K.D_EPS_R)
    strain_translational = _Column("derived", K.D_EPS_T)
    xi_a_m = _Column("state", K.I_XA)
    psi_a_m = _Column("state", K.I_YA)
    theta_a_rad = _Column("state", K.I_TH)
    posterior_gap_m = _Column("derived", K.D_POST_GAP)
    posterior_area_m2 = _Column("derived", K.D_PGO_AREA)

    @property
    def glottal_angle_deg(self):
        return np.degrees(self.derived[:, K.D_ANGLE])

    def force_N(self, tissue: str):
        return self.state[:, K.I_F + TISSUES.index(tissue)]

    def stress_Pa(self, tissue: str):
        """Absolute stress of a tissue (Pa).  TA, ligament, mucosa: the stress the folds feel,
        max(0, G / A), the fold law's Kelvin force over the area (posture.params.FOLD_LAWS; what the
        glottis rules read).  LCA, IA, PCA, CT: force / area plus the strain reference, in the
        tissue's own law."""
        return self.derived[:, K.D_STRESS + TISSUES.index(tissue)]

    def as_dict(self) -> dict:
        """All signals as named arrays (what ``posture.npz`` holds)."""
        d = {
            "t_s": self.t_s,
            "rate_Hz": np.float64(self.rate_Hz),
            "xi02_m": self.xi02_m,
            "psi02_m": self.psi02_m,
            "strain": self.strain,
            "strain_adductory": self.strain_adductory,
            "strain_rotational": self.strain_rotational,
            "strain_translational": self.strain_translational,
            "xi_a_m": self.xi_a_m,
            "psi_a_m": self.psi_a_m,
            "theta_a_rad": self.theta_a_rad,
            "glottal_angle_deg": self.glottal_angle_deg,
            "posterior_gap_m": self.posterior_gap_m,
            "posterior_area_m2": self.posterior_area_m2,
        }
        for t in TISSUES:
            d[f"force_{t}_N"] = self.force_N(t)
            d[f"stress_{t}_Pa"] = self.stress_Pa(t)
        for j, m in enumerate(MUSCLES):
            d[f"activation_{m}"] = self.activation[:, j]
        return d

    @property
    def final_state(self) -> np.ndarray:
        return self.state[-1].copy()


def cadaveric_state(params: PostureParams | None = None) -> np.ndarray:
    """The state at rest with no activation (the paper's cadaveric position).

    With referenced passive stresses (the default set) this is the origin exactly: every force
    is zero at zero strain.  Otherwise it is found by settling the unactivated model for 2 s
    and polishing the static equilibrium with a root finder.
    """
    params = params or parameter_set()
    y = np.zeros(K.N_STATE)
    if params.passive_referenced:
        # the forces the folds feel at rest: the fold law's stress at eps = 0 (FOLD_LAWS)
        for i, t in enumerate(TISSUES[K.T_TA:]):
            y[K.I_G + i] = params.tissue(t).area_m2 * fold_stress(params.tissue(t), 0.0)
        return y
    scal, tis = kernel_arrays(params)
    act_t = np.zeros(1)
    act_v = np.zeros((1, 5))
    n = int(round(2.0 / CADAVERIC_DT_S))
    out = np.empty((n + 1, K.N_STATE))
    status, k = K.integrate(y, 0.0, CADAVERIC_DT_S, n, act_t, act_v, scal, tis, out, np.empty((K.N_WORK, K.N_STATE)))
    if status != K.STATUS_OK:
        raise SimulationDiverged(
            f"posture: cadaveric settling went non-finite at t={k * CADAVERIC_DT_S:.4f} s",
            t_s=k * CADAVERIC_DT_S,
            quantity=_state_name(int(np.argmax(~np.isfinite(out[k])))),
        )
    from scipy.optimize import root

    a0 = np.zeros(5)
    d = np.empty(K.N_STATE)

    def f(x):
        K.rhs(x, a0, scal, tis, d)
        return d.copy()

    sol = root(f, y, method="hybr", tol=1e-14)
    return sol.x if sol.success and np.all(np.isfinite(sol.x)) else y


_STATE_NAMES = (
    [f"force_{t}_N" for t in TISSUES]
    + [f"active_stress_{m}_Pa" for m in MUSCLES]
    + ["eps_r", "deps_r_dt", "eps_t", "deps_t_dt", "xi_a_m", "dxi_a_dt", "psi_a_m", "dpsi_a_dt",
       "theta_a_rad", "dtheta_a_dt"]
    + [f"fold_force_{t}_N" for t in TISSUES[K.T_TA:]]
)  # fmt: skip


def _state_name(i: int) -> str:
    return _STATE_NAMES[i]


def simulate(
    activation: Activation,
    duration_s: float,
    params: PostureParams | None = None,
    *,
    dt_s: float = DEFAULT_DT_S,
    initial_state: np.ndarray | None = None,
    t0_s: float = 0.0,
) -> PostureTrack:
    """Integrate the posture model by fixed-step RK4 from ``t0_s`` for ``duration_s``.

    Parameters
    ----------
    activation : Activation
        Muscle activations 0..1 (held at their first value before the table starts).
    duration_s : float > 0
    params : PostureParams, optional
        Defaults to the ``"titze_hunter_2007"`` set.
    dt_s : float
        RK4 step (s); the track is sampled at this step.
    initial_state : array (25,), optional
        Defaults to the cadaveric equilibrium.
    t0_s : float
        Time (s) of the initial state, on the activation's clock: the track's times start here.

    Raises
    ------
    ParameterError
        For a duration or step out of range, or more than :data:`MAX_STEPS` steps (refused
        before anything is allocated).
    SimulationDiverged
        If the state goes non-finite; the message gives the time and the quantity.
    """
    params = params or parameter_set()
    if not isinstance(activation, Activation):
        raise ParameterError(f"activation must be a posture.Activation, got {type(activation).__name__}")
    if not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s) and 0 < duration_s <= 36000):
        raise ParameterError(f"duration_s={duration_s!r} s is outside the allowed range (0, 36000] s")
    if not (math.isfinite(dt_s) and 1e-7 <= dt_s <= 1e-3):
        raise ParameterError(f"dt_s={dt_s!r} s is outside the allowed range [1e-7, 1e-3] s")
    n = int(round(duration_s / dt_s))
    if n < 1:
        raise ParameterError(f"duration_s={duration_s} s is shorter than one step dt_s={dt_s} s")
    if n > MAX_STEPS:
        raise ParameterError(f"duration_s={duration_s:g} s at dt_s={dt_s:g} s is {n} posture steps, over the limit of "
                             f"{MAX_STEPS} (posture.model.MAX_STEPS: the track holds every step, "
                             f"{n * _BYTES_PER_STEP / 1e9:.3g} GB); allowed: duration_s up to "
                             f"{MAX_STEPS * dt_s:g} s at this dt_s, or a longer dt_s")
    y = cadaveric_state(params) if initial_state is None else np.array(initial_state, dtype=np.float64)
    if y.shape != (K.N_STATE,) or not np.all(np.isfinite(y)):
        raise ParameterError(f"initial_state must be {K.N_STATE} finite numbers")
    scal, tis = kernel_arrays(params)
    states = np.empty((n + 1, K.N_STATE))
    status, k = K.integrate(y, float(t0_s), float(dt_s), n, activation.t_s, activation.values, scal, tis, states,
                            np.empty((K.N_WORK, K.N_STATE)))  # fmt: skip
    t = t0_s + dt_s * np.arange(n + 1)
    if status != K.STATUS_OK:
        bad = int(np.argmax(~np.isfinite(states[k])))
        raise SimulationDiverged(
            f"posture model diverged: {_state_name(bad)} became non-finite at t={t[k]:.5f} s",
            t_s=float(t[k]),
            quantity=_state_name(bad),
        )
    derived = np.empty((n + 1, K.N_DERIVED))
    K.derive(states, scal, tis, derived)
    return PostureTrack(
        rate_Hz=1.0 / dt_s,
        t_s=t,
        state=states,
        derived=derived,
        activation=activation.at(t),
        params=params,
    )


def rhs_function(params: PostureParams, activation: Activation):
    """f(t, y) of the posture ODE for scipy's solve_ivp (used by the tests as an oracle)."""
    scal, tis = kernel_arrays(params)
    d = np.empty(K.N_STATE)

    def f(t, y):
        K.rhs(np.ascontiguousarray(y), activation.at(t)[0], scal, tis, d)
        return d.copy()

    return f


def derived_from_states(params: PostureParams, states: np.ndarray) -> np.ndarray:
    """Derived quantities (n, N_DERIVED) for states (n, 25)."""
    scal, tis = kernel_arrays(params)
    st = np.ascontiguousarray(states, dtype=np.float64)
    out = np.empty((st.shape[0], K.N_DERIVED))
    K.derive(st, scal, tis, out)
    return out
