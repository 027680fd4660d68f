"""The sink of a run folder: each block of signals streamed into its place in ``signals.npz``
(:mod:`synth.results.npzstream`: the archive is laid out before the run, since every size is
known), so memory stays bounded for long runs and nothing is copied at the end.  In the file the
time axis ``t_s`` is float64 and every other signal float32 (24-bit mantissa: a relative
resolution of 6e-8, far below the model's own accuracy), which halves what a long run writes;
the Python API keeps float64.  The sink writes signals.npz and nothing else; what the other
outputs need of the signals during the run the taps beside it keep (:mod:`synth.results.taps`).
"""

from __future__ import annotations

import errno
from pathlib import Path

import numpy as np

from ..engine.model import SIGNAL_KEYS, signal_row
from .io import sha256
from .npzstream import NpzStream

#: dtype of every signal in signals.npz but t_s
SIGNAL_DTYPE = np.float32


class NpzSink:
    """Streams each signal into its entry of ``signals.npz`` block by block (a synth.engine.sinks
    Sink).  During a write, :attr:`block` holds the block's rows as written (float32, in the
    order of ``keys[1:]``), for the taps that read them (synth.results.taps.Fanout)."""

    def __init__(self, path: Path, n: int, keys: tuple = SIGNAL_KEYS):
        self.path = Path(path)
        self.keys = tuple(keys)
        self.npz = NpzStream(self.path, {k: (np.float64 if k == "t_s" else SIGNAL_DTYPE, n) for k in self.keys})
        self.rows = np.array([signal_row(k) for k in self.keys[1:]])
        self.buf = self.block = None

    def write(self, i0: int, t_s: np.ndarray, out: np.ndarray) -> None:
        m = t_s.size
        self.npz.append("t_s", t_s)
        if self.buf is None or self.buf.shape[1] < m:  # one float32 buffer for every block
            self.buf = np.empty((len(self.rows), m), dtype=SIGNAL_DTYPE)
        x = self.block = self.buf[:, :m]  # (keys, m), in self.keys order
        for j, row in enumerate(self.rows):  # row by row: a third of the time of out[rows].astype()
            x[j] = out[row]
        for k, row in zip(self.keys[1:], x):
            self.npz.append(k, row)

    def close(self) -> None:
        """Finish signals.npz.  A write that the file system cut short without an error (a
        file-size limit or a full disk reached inside the last write) leaves the archive without
        its end: refused."""
        import zipfile

        self.npz.close()
        try:
            with zipfile.ZipFile(self.path) as z:
                ok = len(z.infolist()) == len(self.keys)
        except (zipfile.BadZipFile, OSError, EOFError):
            ok = False
        if not ok:
            raise OSError(errno.EIO, "the file came out short: is the disk full?", str(self.path))

    def abort(self) -> None:
        self.npz.abort()


def write_stored(folder: Path, stored: dict, texts: dict) -> dict:
    """The source's files into the run folder ``folder``: each of ``stored`` (name -> {array
    name: array}) by ``np.savez``, each of ``texts`` (name -> text) in UTF-8.  Returns {name:
    SHA-256} of the .npz files, read back in pieces (the archive made in memory first would hold
    a long EMG's control-rate tables twice: 240 MB for 3000 s)."""
    digests = {}
    for name, arrays in stored.items():
        np.savez(folder / name, **arrays)
        digests[name] = sha256(folder / name)
    for name, text in texts.items():
        (folder / name).write_text(text, encoding="utf-8")
    return digests
