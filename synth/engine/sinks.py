"""Where the engine puts each block of signals: the :class:`Sink` contract, the memory sink of
the Python API, and the block times every sink is given."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from ..exceptions import InputError
from .model import SIGNAL_KEYS, signal_row


@runtime_checkable
class Sink(Protocol):
    """Where the :class:`Engine` puts each block of signals: the contract every sink keeps
    (:class:`MemorySink` for the Python API, synth.results.sink.NpzSink for run folders).

    ``write(i0, t_s, out)`` is called once per block, in order, with the block's first sample
    index ``i0`` (global), its times ``t_s`` (s, shape (n,)) and the output rows ``out``
    (shape (SK.N_OUT, n), float64; the row of each signal is KERNEL_ROWS[key]).  ``t_s`` and
    ``out`` are valid only during the call (views into buffers the engine may reuse for the next
    block): a sink copies what it keeps.  A sink must not raise for a well-formed block; if it
    does, the run stops with that error and the sink's owner cleans up (NpzSink.abort).
    """

    def write(self, i0: int, t_s: np.ndarray, out: np.ndarray) -> None: ...


class MemorySink:
    """Collects the signals in memory (the Python API): all of them, or only ``keys``."""

    def __init__(self, n: int, keys=None, *, available=SIGNAL_KEYS):
        keys = available if keys is None else tuple(keys)
        unknown = sorted(set(keys) - set(available))
        if unknown:
            raise InputError(f"unknown signals {unknown}; the signals are {', '.join(available)}")
        self.arrays = {k: np.empty(n) for k in available if k in keys}
        self.rows = {k: signal_row(k) for k in self.arrays if k != "t_s"}

    def write(self, i0: int, t_s: np.ndarray, out: np.ndarray) -> None:
        """One block: its times and the kernel's output rows (see KERNEL_ROWS)."""
        n = t_s.size
        if "t_s" in self.arrays:
            self.arrays["t_s"][i0:i0 + n] = t_s
        for k, row in self.rows.items():
            self.arrays[k][i0:i0 + n] = out[row, :n]


class BlockTimes:
    """A block's times, (i0 + k) / sr_Hz for k < n, the bits of ``np.arange(i0, i0 + n) / sr_Hz``
    (the integers are exact in float64 below 2^53; the longest run has under 4e8 samples), into
    one buffer kept for every block: a new array of a block's length each time cost 0.05 s for
    60 s in page faults.  A sink reads them during its write only (the :class:`Sink` contract).
    One per thread that writes blocks."""

    def __init__(self):
        self.ramp = self.buf = None

    def __call__(self, i0: int, n: int, sr_Hz: float) -> np.ndarray:
        if self.buf is None or self.buf.size < n:
            self.ramp = np.arange(n, dtype=np.float64)
            self.buf = np.empty(n)
        t = self.buf[:n]
        np.add(self.ramp[:n], float(i0), out=t)
        np.divide(t, sr_Hz, out=t)
        return t
