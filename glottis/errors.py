"""Errors raised by ``glottis``.

``glottis`` is usable on its own, so it cannot import ``synth``; the ``synth`` package maps
these classes onto its single error family (``synth.InputError`` for bad input,
``synth.SimulationDiverged`` for a run whose state went non-finite).
"""


class ParameterError(ValueError):
    """Bad input: the message names the file, field or key, the value and the allowed range."""


class SimulationDiverged(RuntimeError):
    """The state went non-finite; the message gives the time and the quantity."""

    def __init__(self, message: str, *, t_s: float = float("nan"), quantity: str = ""):
        super().__init__(message)
        self.t_s = t_s
        self.quantity = quantity
