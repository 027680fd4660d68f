"""EMG recordings: readers for CSV/TSV, WAV, MATLAB .mat (v5 and v7.3) and EDF/BDF, writers for
the same formats, and the assignment of channels to the five intrinsic laryngeal muscles.

Every problem with a file is a :class:`ParameterError` whose message starts with the file name
and names the channel, row or field and what is wrong.  A file that holds less than its header
declares (a cut WAV, EDF/BDF or MAT file; a CSV whose last row is short) is refused, never read
short (see corpora._lengths and docs/reliability.md).
"""

from __future__ import annotations

import codecs
import csv
import io
import math
import os
from collections.abc import Mapping
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import _lengths, edf
from ._lengths import MAX_EMG_VALUES
from .errors import ParameterError

MUSCLES = ("CT", "TA", "LCA", "PCA", "IA")
#: allowed EMG sample rates (Hz): below 50 Hz nothing of an EMG survives; above 100 kHz is no EMG system
RATE_RANGE_HZ = (50.0, 100_000.0)
TIME_COLUMNS = ("t", "t_s", "time", "time_s", "seconds")
RATE_VARIABLES = ("fs", "sr", "sample_rate_hz", "sample_rate", "srate", "rate", "fs_hz")
FORMATS = ("csv", "tsv", "wav", "mat", "edf", "bdf")


@dataclass(frozen=True)
class EmgRecording:
    """Channels (n samples, c channels) sampled at ``sr_Hz`` from ``t0_s``; ``path`` for messages."""

    data: np.ndarray
    channels: tuple
    sr_Hz: float
    t0_s: float = 0.0
    path: str = "<memory>"
    units: tuple = field(default=())

    def __post_init__(self):
        d = np.asarray(self.data, dtype=np.float64)
        if d.ndim == 1:
            d = d[:, None]
        if d.ndim != 2 or d.shape[0] == 0 or d.shape[1] == 0:
            raise ParameterError(f"{self.path}: no EMG samples")
        if d.shape[0] < 2:
            raise ParameterError(f"{self.path}: only {d.shape[0]} sample; an EMG needs at least 2")
        chans = tuple(str(c) for c in self.channels)
        if len(chans) != d.shape[1]:
            raise ParameterError(f"{self.path}: {d.shape[1]} data columns but {len(chans)} channel names")
        lo, hi = RATE_RANGE_HZ
        if not (isinstance(self.sr_Hz, (int, float)) and math.isfinite(self.sr_Hz) and lo <= self.sr_Hz <= hi):
            raise ParameterError(f"{self.path}: sample rate {self.sr_Hz!r} Hz is outside the allowed range [{lo:g}, {hi:g}] Hz")
        bad = ~np.isfinite(d)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise ParameterError(
                f"{self.path}: channel {chans[j]!r} has a non-finite value ({d[i, j]}) at sample {i} "
                f"(t = {self.t0_s + i / self.sr_Hz:.4f} s)"
            )
        object.__setattr__(self, "data", d)
        object.__setattr__(self, "channels", chans)

    @property
    def n(self) -> int:
        return self.data.shape[0]

    @property
    def duration_s(self) -> float:
        return self.n / self.sr_Hz

    @property
    def t_s(self) -> np.ndarray:
        return self.t0_s + np.arange(self.n) / self.sr_Hz

    def channel(self, name: str) -> np.ndarray:
        return self.data[:, self.channels.index(name)]


# ----------------------------------------------------------------------------------------------
# reading
# ----------------------------------------------------------------------------------------------
def read(path: str | Path, *, sample_rate_Hz: float | None = None,
         max_values: int | None = MAX_EMG_VALUES, threads: int = 1) -> EmgRecording:
    """Read an EMG file by its extension (.csv, .tsv/.txt, .wav, .mat, .edf, .bdf).

    ``sample_rate_Hz`` is needed for CSV/TSV files without a time column and for .mat files
    without a rate variable; where the file states a rate or a time column, a different
    ``sample_rate_Hz`` is an error.

    A file of more than ``max_values`` values (samples x columns read; default
    :data:`MAX_EMG_VALUES`, 50 million: a little over 10 minutes of 8 channels at 10 kHz, about
    1.8 GB of memory to read and process as CSV; None: no limit) is refused up front with one line
    that gives its size, the limit and the number of pieces to split it into: EDF/BDF from the
    header's record count, WAV from its header (or size, if streamed), MAT from its variables'
    dimensions, CSV/TSV from the file size and the length of its first rows (counted exactly
    near the limit).  The whole recording is held in memory as float64 (see
    docs/reliability.md, "Long recordings").

    ``threads = 2`` parses a large CSV/TSV in two halves at once (:func:`corpora.numtext.parse`:
    the same values); 1, the default, on the calling thread alone.
    """
    path = Path(path)
    if not path.exists():
        raise ParameterError(f"{path}: no such file")
    if path.is_dir():
        raise ParameterError(f"{path}: is a folder, not an EMG file")
    ext = path.suffix.lower().lstrip(".")
    if ext == "txt":
        ext = "tsv"
    if ext not in FORMATS:
        raise ParameterError(f"{path}: unknown EMG file type '.{ext}'; readable: {', '.join('.' + f for f in FORMATS)}")
    if path.stat().st_size == 0:
        raise ParameterError(f"{path}: the file is empty")
    reader = {"csv": _read_delimited, "tsv": _read_delimited, "wav": _read_wav, "mat": _read_mat,
              "edf": _read_edf, "bdf": _read_edf}[ext]  # fmt: skip
    if reader is _read_delimited:
        return reader(path, sample_rate_Hz, max_values, threads)
    return reader(path, sample_rate_Hz, max_values)


def _rate_from_time(t: np.ndarray, path, where: str = "row", first: int = 2) -> float:
    """Sample rate from a time column; sample i is ``where`` i + first (CSV: file row i + 2)."""
    if t.size < 2:
        raise ParameterError(f"{path}: the time column needs at least 2 rows")
    dt = np.diff(t)
    if not np.all(np.isfinite(t)):
        k = int(np.argmax(~np.isfinite(t)))
        raise ParameterError(f"{path}: time column: non-finite value at {where} {k + first}")
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0))
        raise ParameterError(
            f"{path}: time does not increase at {where} {k + 1 + first}: {t[k + 1]!r} s after {t[k]!r} s"
        )
    step = float(np.median(dt))
    if np.max(np.abs(dt - step)) > 0.01 * step + 1e-9:
        k = int(np.argmax(np.abs(dt - step)))
        raise ParameterError(
            f"{path}: time steps are not uniform ({where} {k + 1 + first}: step {dt[k]:g} s, typical {step:g} s); resample first"
        )
    return 1.0 / step


#: bytes of a CSV/TSV file's start (the header and its first rows) from which its size is estimated
_SAMPLE_BYTES = 1 << 20
_COUNT_CHUNK_BYTES = 1 << 24


def _delimiter(first: str, path: Path) -> str:
    delim = "\t" if ("\t" in first or path.suffix.lower() in (".tsv", ".txt")) else ","
    if delim == "," and ";" in first and "," not in first:
        delim = ";"
    return delim


def _check_delimited_size(path: Path, rate, limit) -> None:
    """Refuse a CSV/TSV file of more than ``limit`` values (rows x columns) before it is read:
    the rows estimated from the file size and the mean length of the lines in its first MiB,
    and counted exactly (line ends, in chunks) where the estimate is within a factor of 2 of
    the limit.  Never refuses a file smaller than 2 ``limit`` bytes (a value takes at least two:
    a digit and a delimiter or line end); says nothing about a file it cannot make out (the
    reader then names the problem)."""
    if limit is None:
        return
    try:
        size = path.stat().st_size
        if size < 2 * limit:
            return
        with open(path, "rb") as f:
            head = f.read(_SAMPLE_BYTES)
    except OSError:
        return  # the reader reports it
    lines = head.split(b"\n")
    if len(head) < size:
        lines = lines[:-1]  # the last is cut by the sample
    pos, first = 0, None
    for k, raw in enumerate(lines):
        line = (raw[3:] if k == 0 and raw.startswith(b"\xef\xbb\xbf") else raw).decode("utf-8", "replace")
        pos += len(raw) + 1
        if line.strip() and not line.lstrip().startswith("#"):
            first, body = line.rstrip("\r"), lines[k + 1:]
            break
    if first is None or not body:
        return
    delim = _delimiter(first, path)
    header = [h.strip() for h in next(csv.reader([first], delimiter=delim))]
    ncol = len(header)
    rows = int(math.ceil((size - pos) * len(body) / sum(len(b) + 1 for b in body)))
    estimated = "the file size and its first rows"
    if limit / 2 < rows * ncol <= 2 * limit:  # near the limit: count the lines
        rows, estimated, last = 0, "", b"\n"
        try:
            with open(path, "rb") as f:
                f.seek(pos)
                while chunk := f.read(_COUNT_CHUNK_BYTES):
                    rows += chunk.count(b"\n")
                    last = chunk[-1:]
        except OSError:
            return  # the reader reports it
        rows += last != b"\n"  # no final newline
    sr = rate
    tcol = [j for j, h in enumerate(header) if h.lower() in TIME_COLUMNS]
    if sr is None and tcol:
        t = []
        for b in body[:1000]:
            try:
                t.append(float(b.split(delim.encode())[tcol[0]]))
            except (ValueError, IndexError):
                continue
        dt = np.diff(t)
        if dt.size and np.median(dt) > 0:
            sr = 1.0 / float(np.median(dt))
    _lengths.check_size(path, rows, ncol, sr, limit, estimated=estimated)


def _read_delimited(path: Path, rate, max_values=None, threads: int = 1):
    _check_delimited_size(path, rate, max_values)
    raw = path.read_bytes().removeprefix(codecs.BOM_UTF8)
    if raw.isascii() and b"\r" not in raw:  # the text is its bytes: no decoding (nor encoding for the parser)
        text, nl_ = raw, b"\n"
    else:  # as read_text(encoding="utf-8-sig") reads it: line ends made "\n"
        try:
            text = raw.decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")
        except UnicodeDecodeError:
            raise ParameterError(f"{path}: not UTF-8 text") from None
        nl_ = "\n"
    del raw
    # the header is the first line that is neither blank nor a comment; the data follow it
    pos = 0
    first = None
    while pos < len(text):
        nl = text.find(nl_, pos)
        end = len(text) if nl < 0 else nl
        line = text[pos:end]
        pos = end + 1
        line = _as_str(line)  # (str's whitespace: bytes' has no \x1c-\x1f)
        if line.strip() and not line.lstrip().startswith("#"):
            first = line
            break
    if first is None:
        raise ParameterError(f"{path}: no data rows (only comments or blank lines)")
    body = text[pos:]
    del text
    delim = _delimiter(first, path)
    header = [h.strip() for h in next(csv.reader([first], delimiter=delim))]

    def is_number(s):
        try:
            float(s)
            return True
        except ValueError:
            return False

    if all(is_number(h) for h in header if h):
        raise ParameterError(f"{path}: the first row must name the channels (e.g. time,PCA,CT,TA,LCA)")
    if len(set(h.lower() for h in header)) != len(header):
        raise ParameterError(f"{path}: duplicate column names in the header {header}")
    vals = _fast_numeric(body, delim, len(header), threads)
    if vals is None:  # not a clean numeric table: the careful parser finds and names the problem
        body = _as_str(body)
        lines = [first] + [ln for ln in body.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
        rows = list(csv.reader(io.StringIO("\n".join(lines)), delimiter=delim))
        vals = _careful_numeric(path, rows, header)
    return _delimited_recording(path, vals, header, rate)


def _as_str(text) -> str:
    """The text of ``text``: a str as it is, ASCII bytes decoded."""
    return text if isinstance(text, str) else text.decode("ascii")


def _fast_numeric(body, delim: str, ncol: int, threads: int = 1):
    """All data rows at once: by :mod:`corpora.numtext` when the text is plain, else by numpy's C
    parser (``numpy.loadtxt``: comment and blank lines skipped); None if anything is irregular
    (then the careful parser names the problem).  ``body``: str, or ASCII bytes."""
    quotes = '"\'' if isinstance(body, str) else (b'"', b"'")
    if not body or body.isspace() or any(c in body for c in quotes):  # (isspace stops at the first non-space)
        return None
    from . import numtext

    vals = numtext.parse(body, delim, ncol, threads)  # the plain case, in one compiled pass
    if vals is not None:
        return vals
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            vals = np.loadtxt(io.StringIO(_as_str(body)), delimiter=delim, comments="#", ndmin=2, dtype=np.float64)
        except (ValueError, TypeError):
            return None
    if vals.ndim != 2 or vals.shape[1] != ncol or vals.shape[0] == 0:
        return None
    return vals


def _careful_numeric(path, rows, header):
    body = rows[1:]
    if not body:
        raise ParameterError(f"{path}: a header but no data rows")
    vals = np.empty((len(body), len(header)))
    last = len(body) - 1
    for i, r in enumerate(body):
        if i == last and (len(r) < len(header) or (len(r) == len(header) and not r[-1].strip())):
            # the last row short, or ending in an empty field: the file was cut (not a ragged table)
            given = len(r) - (0 if r[-1].strip() else 1)
            missing = ", ".join(repr(h) for h in header[given:])
            raise ParameterError(f"{path}: the file is cut short: row {i + 2}, the last, has {given} fields, the header "
                                 f"has {len(header)} (no value for {missing})")  # fmt: skip
        if len(r) != len(header):
            raise ParameterError(f"{path}: row {i + 2} has {len(r)} fields, the header has {len(header)}")
        for j, x in enumerate(r):
            try:
                vals[i, j] = float(x)
            except ValueError:
                cut = " (the last value of the last row: the file may be cut short)" if i == last and j == len(r) - 1 else ""
                raise ParameterError(f"{path}: row {i + 2}, column {header[j]!r}: {x!r} is not a number{cut}") from None
    return vals


def _delimited_recording(path, vals, header, rate):
    tcol = [j for j, h in enumerate(header) if h.lower() in TIME_COLUMNS]
    if tcol:
        j = tcol[0]
        sr = _rate_from_time(vals[:, j], path)
        if rate is not None and abs(rate - sr) > 1e-6 * sr:
            raise ParameterError(f"{path}: a sample rate of {rate} Hz was given but the time column says {sr:g} Hz")
        t0 = float(vals[0, j])
        keep = [k for k in range(len(header)) if k != j]
    else:
        if rate is None:
            raise ParameterError(
                f"{path}: no time column ({'/'.join(TIME_COLUMNS)}); give the sample rate (--emg-rate HZ or "
                f"[emg] sample_rate_Hz)"
            )
        sr, t0, keep = float(rate), 0.0, list(range(len(header)))
    if not keep:
        raise ParameterError(f"{path}: only a time column, no channels")
    return EmgRecording(vals[:, keep], tuple(header[k] for k in keep), sr, t0, str(path))


def _read_wav(path: Path, rate, max_values=None):
    import soundfile as sf

    try:
        declared = _lengths.sound(path)
        source = str(path)
        zero = _lengths.zero_data_size(path)
        if max_values is not None:
            _check_sound_size(path, declared, zero, max_values)
        if zero is not None:  # streamed, data size 0: libsndfile reads to the end only for 0xFFFFFFFF
            blob = bytearray(path.read_bytes())
            blob[zero:zero + 4] = b"\xff\xff\xff\xff"
            source = io.BytesIO(bytes(blob))
    except OSError as exc:
        raise ParameterError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        data, sr = sf.read(source, dtype="float64", always_2d=True)
    except Exception as exc:  # any failure of libsndfile on this file means the file is bad
        if declared is not None and declared.missing_bytes:
            _cut_sound(path, declared, declared.present_frames)
        raise ParameterError(f"{path}: not a readable WAV file ({_one_line(exc)})") from None
    if declared is not None:
        _cut_sound(path, declared, data.shape[0])
    if rate is not None and abs(rate - sr) > 1e-6 * sr:
        raise ParameterError(f"{path}: a sample rate of {rate} Hz was given but the WAV header says {sr} Hz")
    if data.shape[0] == 0:
        raise ParameterError(f"{path}: the WAV file holds no samples")
    return EmgRecording(data, tuple(f"channel {i + 1}" for i in range(data.shape[1])), float(sr), 0.0, str(path))


#: bytes a sample of each libsndfile subtype takes at least (the others: 1, the least)
_SUBTYPE_BYTES = {"PCM_16": 2, "PCM_24": 3, "PCM_32": 4, "FLOAT": 4, "DOUBLE": 8}


def _check_sound_size(path, declared, zero, limit) -> None:
    """Refuse a sound file of more than ``limit`` values (frames x channels) before its samples
    are read: the frames its header declares, or, for a streamed file (length unknown when its
    header was written), the most its size can hold."""
    import soundfile as sf

    try:
        info = sf.info(str(path))
    except Exception:  # noqa: BLE001 - not readable: the reader names the problem
        return
    frames, how = info.frames, ""
    if declared is not None and declared.frames:
        frames = declared.frames
    elif zero is not None or info.format in ("WAV", "WAVEX", "RF64"):  # streamed: at most what its bytes hold
        width = _SUBTYPE_BYTES.get(info.subtype, 1)
        frames = max(frames, os.path.getsize(path) // (width * max(1, info.channels)))
        how = "the file size (a streamed file declares no length)"
    _lengths.check_size(path, int(frames), int(info.channels), float(info.samplerate), limit, estimated=how)


def _cut_sound(path, declared, present) -> None:
    """ParameterError if a sound file holds less than its header declares (libsndfile reads a cut
    file as far as it goes, without a word): ``present`` frames were read (None: unknown)."""
    short = declared.frames is not None and present is not None and present < declared.frames
    if not (declared.missing_bytes or short):
        return
    if declared.frames is None:
        what = (f"its header declares {declared.data_bytes} data bytes, "
                f"{declared.data_bytes - declared.missing_bytes} are present")  # fmt: skip
    else:
        what = f"its header declares {declared.frames} frames"
        if present is not None:
            what += f", {present} are present"
        if declared.missing_bytes and declared.data_bytes is not None:
            what += f" ({declared.missing_bytes} of its {declared.data_bytes} data bytes are missing)"
    raise ParameterError(f"{path}: the {declared.container} file is cut short: {what}")


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return (text[:160] + "...") if len(text) > 160 else text or type(exc).__name__


def _mat_v73(path: Path) -> bool:
    with open(path, "rb") as f:
        head = f.read(128)
    return b"MATLAB 7.3" in head or head[:8] == b"\x89HDF\r\n\x1a\n"


def _read_mat(path: Path, rate, max_values=None):
    from . import _isolated, _lengths

    try:
        v73 = _mat_v73(path)
        cut = _lengths.hdf5_cut(path) if v73 else _lengths.mat5_cut(path)  # the readers would not say so, or not always
    except OSError as exc:
        raise ParameterError(f"{path}: cannot read ({exc.strerror})") from None
    what = "MATLAB v7.3 (HDF5) file" if v73 else "MATLAB file"
    if cut:
        raise ParameterError(f"{path}: not a readable {what}: it is cut short: {cut}")
    variables = _isolated.call("_load_mat73" if v73 else "_load_mat5", path, what, max_values)
    return _from_mat_variables(variables, path, rate)


def _check_mat_size(path, shapes, limit) -> None:
    """Refuse a MAT file whose numeric variables (``shapes``: their dimensions, from the file's
    headers) hold more than ``limit`` values, before they are loaded (scalars, e.g. fs, are not
    counted); samples are the longest dimension."""
    shapes = [tuple(int(d) for d in s) for s in shapes if math.prod(s) >= 2]
    if limit is None or not shapes:
        return
    values = sum(math.prod(s) for s in shapes)
    samples = max(max(s) for s in shapes)
    columns = sum(math.prod(s) // max(s) for s in shapes)  # a matrix (samples, c) counts c
    _lengths.check_size(path, samples, columns, None, limit, values=values)


def _load_mat5(path, max_values=None) -> dict:
    """The variables of a MAT v5 file (runs in a child process: see corpora._isolated); more
    than ``max_values`` values are refused from the variables' headers (scipy.io.whosmat)."""
    import scipy.io

    if max_values is not None:
        numeric = ("double", "single", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64")
        try:
            shapes = [s for _n, s, c in scipy.io.whosmat(str(path)) if c in numeric]
        except Exception:  # noqa: BLE001 - a damaged file: loadmat below names the problem, as it always did
            shapes = []
        _check_mat_size(path, shapes, max_values)
    raw = scipy.io.loadmat(str(path), squeeze_me=True, chars_as_strings=True)
    out = {}
    for k, v in raw.items():
        if k.startswith("__"):
            continue
        a = np.asarray(v)
        if a.dtype == object:  # cell arrays: keep what can be a list of strings
            try:
                out[k] = [str(x) for x in np.ravel(a)]
            except Exception:  # noqa: BLE001 - an odd cell array is just not used
                continue
        else:
            out[k] = a
    return out


def _load_mat73(path, max_values=None) -> dict:
    """The variables of a MAT v7.3 (HDF5) file (runs in a child process: see corpora._isolated);
    more than ``max_values`` values are refused from the datasets' shapes."""
    import h5py

    out = {}
    with h5py.File(path, "r") as f:
        if max_values is not None:
            _check_mat_size(path, [v.shape for v in f.values() if isinstance(v, h5py.Dataset) and v.dtype.kind in "fiu"],
                            max_values)  # fmt: skip
        for k, v in f.items():
            if not isinstance(v, h5py.Dataset):
                continue
            a = v[()]
            if v.attrs.get("MATLAB_class", b"") in (b"char", "char"):
                out[k] = "".join(chr(int(c)) for c in np.ravel(a))
            elif v.dtype == object:  # a cell array of strings: references to char datasets
                out[k] = ["".join(chr(int(c)) for c in np.ravel(f[r][()])) for r in np.ravel(a)]
            else:
                out[k] = np.asarray(a).T  # MATLAB stores column-major
    return out


def _from_mat_variables(var: dict, path, rate):
    lower = {k.lower(): k for k in var}
    sr = None
    for name in RATE_VARIABLES:
        if name in lower:
            try:
                sr = float(np.ravel(var[lower[name]])[0])
            except (TypeError, ValueError, IndexError):
                raise ParameterError(f"{path}: variable {lower[name]!r} is not a number") from None
            break
    if sr is not None and rate is not None and abs(rate - sr) > 1e-6 * sr:
        raise ParameterError(f"{path}: a sample rate of {rate} Hz was given but the file says {sr:g} Hz")
    t = None
    for name in TIME_COLUMNS:
        if name in lower:
            t = np.ravel(np.asarray(var[lower[name]], dtype=np.float64))
            break
    if t is not None:
        tsr = _rate_from_time(t, path, "sample", 0)
        if sr is not None and abs(tsr - sr) > 1e-3 * sr:
            raise ParameterError(f"{path}: the time vector says {tsr:g} Hz but {sr:g} Hz is stated")
        sr = tsr
    if sr is None:
        sr = rate
    if sr is None:
        raise ParameterError(f"{path}: no sample rate: add a variable fs (Hz) or a time vector t, or give --emg-rate")
    skip = {lower.get(n) for n in RATE_VARIABLES + TIME_COLUMNS} | {None}
    # a matrix with channel labels ...
    for mname in ("emg", "data"):
        if mname in lower:
            m = np.asarray(var[lower[mname]], dtype=np.float64)
            if m.ndim == 1:
                m = m[:, None]
            labels = None
            for lname in ("channels", "labels", "names"):
                if lname in lower:
                    labels = [str(x).strip() for x in np.ravel(var[lower[lname]])]
            if m.shape[0] < m.shape[1]:
                m = m.T
            if labels is None:
                labels = [f"channel {i + 1}" for i in range(m.shape[1])]
            if len(labels) != m.shape[1]:
                raise ParameterError(f"{path}: {m.shape[1]} EMG columns but {len(labels)} channel labels")
            t0 = float(t[0]) if t is not None else 0.0
            return EmgRecording(m, tuple(labels), float(sr), t0, str(path))
    # ... or one vector per channel
    chans, cols = [], []
    for k, v in var.items():
        if k in skip or k.lower() in ("channels", "labels", "names"):
            continue
        a = np.asarray(v)
        if a.dtype.kind not in "fiu" or a.size < 2:
            continue
        if a.ndim == 2 and 1 in a.shape:
            a = a.ravel()
        if a.ndim != 1:
            raise ParameterError(f"{path}: variable {k!r} has shape {a.shape}; expected one vector per channel")
        chans.append(k)
        cols.append(a.astype(np.float64))
    if not cols:
        raise ParameterError(f"{path}: no EMG channels (vectors named after the muscles, or a matrix 'emg')")
    n = {c.size for c in cols}
    if len(n) != 1:
        raise ParameterError(f"{path}: channels have different lengths {sorted(n)}")
    t0 = float(t[0]) if t is not None else 0.0
    if t is not None and t.size != cols[0].size:
        raise ParameterError(f"{path}: time vector has {t.size} samples, channels {cols[0].size}")
    return EmgRecording(np.stack(cols, axis=1), tuple(chans), float(sr), t0, str(path))


def _read_edf(path: Path, rate, max_values=None):
    data, labels, sr, units = edf.read(path, max_values=max_values)
    if rate is not None and abs(rate - sr) > 1e-6 * sr:
        raise ParameterError(f"{path}: a sample rate of {rate} Hz was given but the EDF header says {sr:g} Hz")
    return EmgRecording(data, tuple(labels), float(sr), 0.0, str(path), tuple(units))


# ----------------------------------------------------------------------------------------------
# writing (export, and the format-equivalence tests)
# ----------------------------------------------------------------------------------------------
def write(path: str | Path, rec: EmgRecording, *, wav_subtype: str = "FLOAT") -> None:
    """Write a recording in the format given by the extension.  CSV/TSV carry a time column;
    .mat (v5) and the MATLAB v7.3 variant (``*.v73.mat``) one vector per channel plus fs; WAV
    loses the channel names; EDF/BDF scale each channel to its own range."""
    path = Path(path)
    ext = path.suffix.lower().lstrip(".")
    if ext in ("csv", "tsv"):
        delim = "," if ext == "csv" else "\t"
        with open(path, "w", encoding="utf-8", newline="") as f:
            f.write(delim.join(("t_s",) + rec.channels) + "\n")
            for i, row in enumerate(rec.data):
                f.write(delim.join([repr(float(rec.t0_s + i / rec.sr_Hz))] + [repr(float(x)) for x in row]) + "\n")
    elif ext == "wav":
        import soundfile as sf

        sf.write(str(path), rec.data, int(round(rec.sr_Hz)), subtype=wav_subtype)
    elif ext == "mat" and path.name.lower().endswith(".v73.mat"):
        _write_mat73(path, rec)
    elif ext == "mat":
        import scipy.io

        scipy.io.savemat(str(path), {**{_matname(c): rec.data[:, j] for j, c in enumerate(rec.channels)},
                                     "fs": rec.sr_Hz})  # fmt: skip
    elif ext in ("edf", "bdf"):
        edf.write(path, rec.data, [c[:16] for c in rec.channels], rec.sr_Hz, bdf=(ext == "bdf"))
    else:
        raise ParameterError(f"{path}: cannot write '.{ext}'; writable: {', '.join('.' + f for f in FORMATS)}")


def _matname(c: str) -> str:
    n = re.sub(r"\W", "_", c)
    return n if n[:1].isalpha() else f"ch_{n}"


def _write_mat73(path: Path, rec: EmgRecording) -> None:
    """A MATLAB 7.3 file: HDF5 behind a 512-byte MATLAB header, one double vector per channel."""
    import h5py

    with h5py.File(path, "w", userblock_size=512) as f:
        for j, c in enumerate(rec.channels):
            d = f.create_dataset(_matname(c), data=rec.data[:, j][None, :])
            d.attrs["MATLAB_class"] = np.bytes_("double")
        d = f.create_dataset("fs", data=np.array([[rec.sr_Hz]]))
        d.attrs["MATLAB_class"] = np.bytes_("double")
    head = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Thu Jan  1 00:00:00 1970 HDF5 schema 1.00 ."
    head = head.ljust(116) + b"\x00" * 8 + b"\x00\x02IM"
    with open(path, "r+b") as f:
        f.write(head.ljust(512, b"\x00"))


# ----------------------------------------------------------------------------------------------
# channels -> muscles
# ----------------------------------------------------------------------------------------------
def _tokens(name: str) -> set:
    return {t.upper() for t in re.split(r"[^A-Za-z0-9]+", name) if t}


def assign_channels(rec: EmgRecording, mapping=None) -> dict:
    """{muscle: channel index}.

    Without a mapping, a channel belongs to a muscle when one of the words of its name is the
    muscle's abbreviation (case-insensitive: "PCA", "r_pca", "EMG CT").  ``mapping`` is either a
    list in channel order (``["PCA", "CT", "-", "TA"]``; "-" skips a channel) or a dict
    ``{muscle: channel name}``.
    """
    out = {}
    if mapping is None:
        for j, name in enumerate(rec.channels):
            hits = _tokens(name) & set(MUSCLES)
            if len(hits) > 1:
                raise ParameterError(f"{rec.path}: channel {name!r} names several muscles {sorted(hits)}; give a mapping")
            if hits:
                m = hits.pop()
                if m in out:
                    raise ParameterError(
                        f"{rec.path}: channels {rec.channels[out[m]]!r} and {name!r} both look like {m}; give a mapping"
                    )
                out[m] = j
        if not out:
            raise ParameterError(
                f"{rec.path}: no channel is named after a muscle ({', '.join(MUSCLES)}); channels are "
                f"{list(rec.channels)}: give a mapping, e.g. --channels {','.join(['PCA', 'CT', 'TA', 'LCA'][:len(rec.channels)])}"
            )
        return out
    if isinstance(mapping, str):
        mapping = [m.strip() for m in mapping.split(",")]
    if isinstance(mapping, Mapping):
        for m, ch in mapping.items():
            mu = str(m).upper()
            if mu not in MUSCLES:
                raise ParameterError(f"{rec.path}: channel mapping: unknown muscle {m!r}; muscles are {', '.join(MUSCLES)}")
            lower = [c.lower() for c in rec.channels]
            if str(ch).lower() not in lower:
                raise ParameterError(f"{rec.path}: the mapping names channel {ch!r}, which is not in the file {list(rec.channels)}")
            out[mu] = lower.index(str(ch).lower())
        return out
    mapping = list(mapping)
    if len(mapping) > len(rec.channels):
        raise ParameterError(
            f"{rec.path}: the mapping names {len(mapping)} channels ({','.join(mapping)}) but the file has {len(rec.channels)}"
        )
    for j, m in enumerate(mapping):
        if m in ("-", "", "_"):
            continue
        mu = m.upper()
        if mu not in MUSCLES:
            raise ParameterError(f"{rec.path}: channel mapping: unknown muscle {m!r} for channel {j + 1}; muscles are {', '.join(MUSCLES)} (or - to skip)")
        if mu in out:
            raise ParameterError(f"{rec.path}: channel mapping: {mu} is given twice")
        out[mu] = j
    return out
