"""Vocal folds: a self-oscillating triangular body-cover model (Story & Titze 1995; Alzamendi et
al. 2022) whose parameters follow the posture through the rules of Titze & Story (2002), with
the driving pressures of Titze (2002)."""

from .errors import ParameterError, SimulationDiverged
from .params import BodyCoverParams

__all__ = ["BodyCoverParams", "ParameterError", "SimulationDiverged"]
