"""A run's model: the resolved configuration turned into parameter objects, tubes and the
activation table (:func:`build_model`), and the layout of its signals (signals.npz's keys and
the kernel's output row of each)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import posture
import tract

from . import folds
from . import kernels as SK
from ..exceptions import translating

#: Keys of signals.npz, in order.
SIGNAL_KEYS = (
    "t_s", "contact_area_m2", "glottal_area_m2", "membranous_area_m2", "posterior_area_m2", "flow_m3_s",
    "dflow_m3_s2", "p_out_Pa", "p_mouth_Pa", "p_epi_Pa", "p_glottis_Pa", "p_sub_Pa", "xi02_m", "psi02_m", "strain",
    "glottal_angle_deg", "activation_CT", "activation_TA", "activation_LCA", "activation_PCA", "activation_IA",
    "contact_pressure_Pa",
)  # fmt: skip
#: signals.npz key -> row of the kernel's output block (every key but t_s)
KERNEL_ROWS = {
    "contact_area_m2": SK.O_CONTACT, "glottal_area_m2": SK.O_AREA, "membranous_area_m2": SK.O_MEMB,
    "posterior_area_m2": SK.O_POST, "flow_m3_s": SK.O_FLOW,
    "dflow_m3_s2": SK.O_DFLOW, "p_out_Pa": SK.O_POUT, "p_mouth_Pa": SK.O_PMOUTH, "p_epi_Pa": SK.O_PEPI,
    "p_glottis_Pa": SK.O_PGLOT, "p_sub_Pa": SK.O_PSUB, "xi02_m": SK.O_XI02, "psi02_m": SK.O_PSI02,
    "strain": SK.O_STRAIN, "glottal_angle_deg": SK.O_ANGLE, "activation_CT": SK.O_CT, "activation_TA": SK.O_TA,
    "activation_LCA": SK.O_LCA, "activation_PCA": SK.O_PCA, "activation_IA": SK.O_IA,
    "contact_pressure_Pa": SK.O_PCONTACT,
}  # fmt: skip
assert set(KERNEL_ROWS) | {"t_s"} == set(SIGNAL_KEYS)
#: the signals a scored run (a time-varying tract) adds to signals.npz, and their kernel rows
ARTICULATION_ROWS = {"min_tract_area_m2": SK.O_AMIN, "p_oral_Pa": SK.O_PORAL}


def signal_keys(model) -> tuple:
    """The keys of this model's signals.npz: SIGNAL_KEYS, and ARTICULATION_ROWS's for a scored run."""
    return SIGNAL_KEYS + tuple(ARTICULATION_ROWS) if getattr(model, "score", None) is not None else SIGNAL_KEYS


def signal_row(key: str) -> int:
    """The kernel output row of a signals.npz key (every key but t_s)."""
    return KERNEL_ROWS[key] if key in KERNEL_ROWS else ARTICULATION_ROWS[key]


@dataclass(frozen=True)
class Model:
    """Everything a run needs, resolved from a configuration."""

    sr_Hz: int
    duration_s: float
    seed: int
    posture_params: posture.PostureParams
    posture_dt_s: float
    posture_start: str
    hold_xi02_m: float | None
    glottis_params: object  # the vocal-fold model's Params (glottis.BodyCoverParams for the body cover)
    tract_params: tract.TractParams
    supra: tract.Tube
    sub: tract.Tube
    activation: posture.Activation
    lung_breakpoints: tuple  # ((t_s, Pa), ...) or ((0, Pa),)
    lung_onset_s: float
    config: dict = field(default_factory=dict)
    score: object = None  # tract.articulation.Score of a time-varying tract, or None (a static vowel)
    score_targets: np.ndarray | None = None  # the score's targets on the tube's sections
    glottis_model: str = "bodycover"  # the registered vocal-fold model (synth.engine.folds)

    def tube_areas(self, t_s: np.ndarray) -> np.ndarray:
        """A scored run's supraglottal areas (len(t_s), sections) at the times ``t_s``."""
        dz = self.supra.section_length_m
        return np.ascontiguousarray(self.score.areas(t_s, dz, self.tract_params.min_area_m2, self.score_targets))

    @property
    def n_samples(self) -> int:
        return int(round(self.duration_s * self.sr_Hz))

    def lung_pressure_Pa(self, t_s) -> np.ndarray:
        t = np.asarray(t_s, dtype=np.float64)
        bp = np.asarray(self.lung_breakpoints, dtype=np.float64)
        p = np.interp(t, bp[:, 0], bp[:, 1]) if bp.shape[0] > 1 else np.full_like(t, bp[0, 1])
        if self.lung_onset_s > 0:  # a raised-cosine onset ramp over lung_onset_s
            p = p * (0.5 * (1.0 - np.cos(np.pi * np.clip(t / self.lung_onset_s, 0.0, 1.0))))
        return p


def _breakpoints(value):
    if isinstance(value, list):
        return tuple((float(t), float(v)) for t, v in value)
    return ((0.0, float(value)),)


def activation_from_config(act_cfg: dict) -> posture.Activation:
    """Constant levels or breakpoints per muscle -> one posture.Activation table."""
    times = {0.0} | {float(t) for v in act_cfg.values() if isinstance(v, list) for t, _ in v}
    t = np.array(sorted(times))
    cols = {}
    for m in posture.MUSCLES:
        bp = np.asarray(_breakpoints(act_cfg.get(m, 0.0)), dtype=np.float64)
        cols[m] = np.interp(t, bp[:, 0], bp[:, 1]) if bp.shape[0] > 1 else bp[0, 1]
    return posture.Activation.from_arrays(t, **cols)


@translating
def build_model(cfg: dict, activation: posture.Activation | None = None) -> Model:
    """Resolve a (validated) configuration into a Model.  ``activation`` overrides the config's
    [activation] (the EMG front end passes its activations here)."""
    tp = tract.TractParams(**{k: v for k, v in cfg["tract"].items() if k != "subglottal"})
    sr = int(cfg["sample_rate_Hz"])
    score = score_from_config(cfg)
    targets = None
    if score is None:
        supra = tract.prepare(tract.load(cfg["vowel"]), sr, tp)
    else:
        dz = tp.section_length_m(sr)
        targets = score.target_table(dz)
        a0 = score.areas(np.zeros(1), dz, tp.min_area_m2, targets)[0]
        supra = tract.prepare(tract.AreaFunction(a0, dz, "score"), sr, tp)
    sub = tract.prepare(tract.load(cfg["tract"]["subglottal"]), sr, tp, supraglottal=False)
    act = activation if activation is not None else activation_from_config(cfg["activation"])
    return Model(
        sr_Hz=sr,
        duration_s=float(cfg["duration_s"]),
        seed=int(cfg["seed"]),
        posture_params=posture.parameter_set(cfg["posture"]["parameter_set"]),
        posture_dt_s=float(cfg["posture"]["dt_s"]),
        posture_start=cfg["posture"]["start"],
        hold_xi02_m=cfg["posture"].get("hold_xi02_m"),
        glottis_params=folds.params_for(cfg["glottis"].get("model", folds.DEFAULT), cfg["glottis"]),
        tract_params=tp,
        supra=supra,
        sub=sub,
        activation=act,
        lung_breakpoints=_breakpoints(cfg["lungs"]["pressure_Pa"]),
        lung_onset_s=float(cfg["lungs"]["onset_s"]),
        config=cfg,
        score=score,
        score_targets=targets,
        glottis_model=cfg["glottis"].get("model", folds.DEFAULT),
    )


def score_from_config(cfg: dict):
    """The run's tract.articulation.Score (vowel breakpoints, [[constriction]] tables and
    [articulation]), or None for a static vowel without constrictions."""
    from tract.articulation import Constriction, Score

    vowel = cfg["vowel"]
    cons = cfg.get("constriction", [])
    if isinstance(vowel, str) and not cons:
        return None
    art = cfg.get("articulation", {})
    shift = float(art.get("shift_s", 0.0))
    vowels = ((0.0, vowel),) if isinstance(vowel, str) else tuple((float(t) + shift, v) for t, v in vowel)
    cs = tuple(Constriction(**{**c, "closing_s": c["closing_s"] + shift, "release_s": c["release_s"] + shift})
               for c in cons)  # fmt: skip
    return Score(vowels, cs, art.get("transition", "linear"), float(art.get("time_constant_s", 0.012)))
