"""EMG file formats, one module each (delimited text, sound, MATLAB, EDF/BDF), in one registry.

Each module has ``EXTENSIONS``, ``read(data, path, rate, max_values, max_duration_s)`` (the
recording of the file's bytes), ``write_recording(path, rec)`` and the checks by which a file
cut short, or too long to read at once, is refused from its header or size before its samples
are decoded.  A file is opened once (:func:`open_bytes`): its bytes are read and hashed in one
pass, and parsed from memory, so run.json's sha256 is of the very bytes that were read.

Adding a format is one module here and one entry in :data:`REGISTRY`.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from ..emg import MAX_EMG_VALUES, EmgRecording, check_duration
from ..errors import ParameterError
from . import delimited, edf, mat, sound

#: file extension -> the module that reads and writes it (.txt reads as tab-separated text)
REGISTRY = {ext: m for m in (delimited, sound, mat, edf) for ext in m.EXTENSIONS}
#: the extensions messages list
FORMATS = tuple(ext for ext in REGISTRY if ext != "txt")
#: the bytes of a file read first, for its format's checks of its length (an EDF header of 9999 signals)
HEAD_BYTES = 4 << 20


def _module(path: Path, verb: str):
    ext = path.suffix.lower().lstrip(".")
    if ext not in REGISTRY or (verb == "write" and ext == "txt"):
        able = "readable" if verb == "read" else "writable"
        what = f"unknown EMG file type '.{ext}'" if verb == "read" else f"cannot write '.{ext}'"
        raise ParameterError(f"{path}: {what}; {able}: {', '.join('.' + f for f in FORMATS)}")
    return REGISTRY[ext]


def open_bytes(
    path,
    *,
    sample_rate_Hz: float | None = None,
    max_values: int | None = MAX_EMG_VALUES,
    max_duration_s: float | None = None,
) -> tuple[bytes, str]:
    """(the bytes of the EMG file ``path``, their SHA-256 in hex): one open, a regular file only
    (corpora.files: a device, a FIFO or a folder is refused before anything is read), of a type
    in :data:`REGISTRY` (refused by its name before it is read).  A format with a precheck
    (EDF/BDF, CSV/TSV) refuses a file too long to read (:func:`read`'s limits) from its first
    :data:`HEAD_BYTES` and its size, before the rest is read."""
    from ..files import open_regular

    path = Path(path)
    with open_regular(path, max_bytes=None, what="EMG file") as f:
        module = _module(path, "read")
        try:
            size = os.fstat(f.fileno()).st_size
            if size > HEAD_BYTES and hasattr(module, "precheck"):
                module.precheck(f.read(HEAD_BYTES), size, path, sample_rate_Hz, max_values, max_duration_s)
                f.seek(0)
            data = f.read()
        except OSError as exc:
            raise ParameterError(f"{path}: cannot read ({exc.strerror})") from None
    return data, hashlib.sha256(data).hexdigest()


def read(
    path,
    *,
    sample_rate_Hz: float | None = None,
    max_values: int | None = MAX_EMG_VALUES,
    max_duration_s: float | None = None,
) -> EmgRecording:
    """Read an EMG file by its extension (.csv, .tsv/.txt, .wav, .mat, .edf, .bdf).

    ``sample_rate_Hz`` is needed for CSV/TSV files without a time column and for .mat files
    without a rate variable; where the file states a rate or a time column, a different
    ``sample_rate_Hz`` is an error.

    A file of more than ``max_values`` values (samples x columns read; default
    :data:`MAX_EMG_VALUES`; None: no limit) is refused before its samples are decoded, with one
    line that gives its size, the limit and the number of pieces to split it into: EDF/BDF from
    the header's record count, WAV from its header (or size, if streamed), MAT from its
    variables' dimensions, CSV/TSV from the file size and the length of its first rows (counted
    exactly near the limit).  The whole recording is held in memory as float64 (see
    docs/reliability.md, "Long recordings").  A recording longer than ``max_duration_s``
    seconds (None, the default: no limit) is refused too, from its header where the header
    gives its length and rate (EDF/BDF, WAV), else once it is read."""
    data, _sha = open_bytes(path, sample_rate_Hz=sample_rate_Hz, max_values=max_values, max_duration_s=max_duration_s)
    return read_bytes(path, data, sample_rate_Hz=sample_rate_Hz, max_values=max_values, max_duration_s=max_duration_s)


def read_bytes(
    path,
    data: bytes,
    *,
    sample_rate_Hz: float | None = None,
    max_values: int | None = MAX_EMG_VALUES,
    max_duration_s: float | None = None,
) -> EmgRecording:
    """:func:`read` of the bytes ``data`` of the file ``path`` (its name: the format, and the
    messages)."""
    path = Path(path)
    module = _module(path, "read")
    if not data:
        raise ParameterError(f"{path}: the file is empty")
    rec = module.read(data, path, sample_rate_Hz, max_values, max_duration_s)
    check_duration(path, rec.n, rec.sr_Hz, max_duration_s)
    return rec


def write(path, rec: EmgRecording, *, wav_subtype: str = "FLOAT") -> None:
    """Write a recording in the format given by the extension.  CSV/TSV carry a
    ``# sample_rate_Hz = ...`` line (the rate, to the bit) and a time column, every value in
    Python's shortest round-trip form (read back to the same bits); .mat (v5) and the MATLAB
    v7.3 variant (``*.v73.mat``) one vector per channel plus fs; WAV (``wav_subtype``) loses the
    channel names; EDF/BDF scale each channel to its own range."""
    path = Path(path)
    module = _module(path, "write")
    module.write_recording(path, rec, **({"wav_subtype": wav_subtype} if module is sound else {}))
