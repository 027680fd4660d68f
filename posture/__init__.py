"""Vocal-fold posturing: the two-dimensional biomechanical model of Titze & Hunter (2007).

Muscle activations (CT, TA, LCA, PCA, IA, 0..1) drive Kelvin-model muscle forces; these move the
arytenoid cartilage on the cricoarytenoid joint (x, y, rotation) and the thyroid on the
cricothyroid joint (rotation, translation); the result is the vocal-process position
(xi02, psi02) and the vocal-fold strain over time.

    >>> import posture
    >>> track = posture.simulate(posture.Activation.constant(PCA=1.0), 0.3)
    >>> track.xi02_m[-1] > track.xi02_m[0]
    True

Reference: I. R. Titze and E. J. Hunter, "A two-dimensional biomechanical model of vocal fold
posturing," J. Acoust. Soc. Am. 121(4), 2254-2260 (2007).
"""

from .errors import ParameterError, SimulationDiverged
from .model import DEFAULT_DT_S, Activation, PostureTrack, cadaveric_state, simulate
from .params import (
    DEFAULT_SET,
    MUSCLES,
    PARAMETER_SETS,
    TISSUES,
    PostureParams,
    TissueParams,
    parameter_set,
)

__all__ = [
    "Activation",
    "DEFAULT_DT_S",
    "DEFAULT_SET",
    "MUSCLES",
    "PARAMETER_SETS",
    "ParameterError",
    "PostureParams",
    "PostureTrack",
    "SimulationDiverged",
    "TISSUES",
    "TissueParams",
    "cadaveric_state",
    "parameter_set",
    "simulate",
]
