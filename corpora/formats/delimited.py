"""Delimited-text EMG files (CSV, TSV, TXT): read, write, and the checks of a file too large to
read (from its size and first rows) or cut short (its last row short, or its last field empty).
The time-column helpers here also serve the MAT reader."""

from __future__ import annotations

import codecs
import csv
import io
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..emg import RATE_RANGE_HZ, EmgRecording, check_duration, check_size
from ..errors import ParameterError

EXTENSIONS = ("csv", "tsv", "txt")
TIME_COLUMNS = ("t", "t_s", "time", "time_s", "seconds")
#: time columns' units by the names they take (a column "t", "time", "timestamp" with a unit after
#: "_", " ", or in brackets: "time_ms", "Time (s)", "t [ms]"; "seconds" and "ms" alone)
TIME_UNITS_S = {"s": 1.0, "sec": 1.0, "secs": 1.0, "second": 1.0, "seconds": 1.0,
                "ms": 1e-3, "msec": 1e-3, "millisecond": 1e-3, "milliseconds": 1e-3,
                "us": 1e-6, "usec": 1e-6, "\u00b5s": 1e-6, "microseconds": 1e-6}  # fmt: skip
_TIME_NAME = re.compile(r"(?:t|time|timestamp|times)(?:\s*[_ ]?\s*[(\[]\s*([^\s()\[\]]+)\s*[)\]]|[_ ]+(\S+))?",
                        re.IGNORECASE)  # fmt: skip


def time_unit_s(name: str) -> float | None:
    """The unit (s) of a time column named ``name``, or None if the name is no time column's:
    "t", "t_s", "time", "time_s", "seconds" (s), "time_ms", "t_ms", "Time (ms)", "ms" (ms), ...
    (:data:`TIME_COLUMNS` and :data:`TIME_UNITS_S`)."""
    n = str(name).strip().lower()
    if n in TIME_COLUMNS:
        return 1.0
    if n in ("seconds", "ms", "milliseconds", "msec"):
        return TIME_UNITS_S[n]
    m = _TIME_NAME.fullmatch(n)  # a unit in brackets, or after "_" or " "; none: s
    return None if m is None else TIME_UNITS_S.get(m.group(1) or m.group(2) or "s")


def _quantum(t: np.ndarray) -> float:
    """The decimal unit a time column is printed to (10^-k for the fewest decimals k that hold
    every value, to within float64's spacing of the largest), or 0 if none of 0 to 15 does."""
    big = float(np.max(np.abs(t)))
    tol = 4 * np.spacing(big) if big > 0 else 0.0
    for k in range(16):
        q = 10.0**-k
        if np.max(np.abs(t / q - np.round(t / q))) * q <= tol + 1e-12 * q:
            return q
    return 0.0


def _rounding(t: np.ndarray) -> float:
    """How far each time of a column may be from the true time by its printing alone (s of its
    unit): half its decimal unit, or a few float64 spacings of its largest value."""
    big = float(np.max(np.abs(t)))
    return max(0.5 * _quantum(t) * (1 + 1e-9), 4 * float(np.spacing(big)) if big > 0 else 0.0)


def _reproduces(t: np.ndarray, step: float, tol: float) -> bool:
    """Whether t[0] + i step gives every time of the column to within its rounding ``tol``."""
    i = np.arange(t.size, dtype=np.float64)
    big = float(np.max(np.abs(t)))
    return bool(np.max(np.abs(t - (t[0] + i * step))) <= 2 * tol + 4 * np.spacing(big))


@dataclass(frozen=True)
class TimeRate:
    """A sample rate read from a time column: ``sr_Hz``, how (``how``: "median step", "whole
    column" or "least squares", as :func:`_time_rate` found it), the median step's rate
    ``median_Hz`` and the column's rounding ``rounding`` (in its unit)."""

    sr_Hz: float
    how: str
    median_Hz: float
    rounding: float


def _time_rate(t: np.ndarray, path, where: str = "row", first: int = 2, unit_s: float = 1.0) -> TimeRate:
    """The sample rate of a time column (its values in units of ``unit_s`` s; sample i is
    ``where`` i + ``first``), as a lab's export writes one: rounded to a few decimals (LabChart,
    Excel: 4), or in full.  The column must increase, and be uniform to within its rounding:
    every step within 1 % of the median step, or of the mean step by 1 % and twice the column's
    rounding (a 2048-Hz column of 4 decimals steps by 0.0004 and 0.0005 s).  The rate is the
    median step's where that reproduces every time of the column to within its rounding, else
    :func:`_whole_column_rate`'s."""
    if t.size < 2:
        raise ParameterError(f"{path}: the time column needs at least 2 rows")
    if not np.all(np.isfinite(t)):
        k = int(np.argmax(~np.isfinite(t)))
        raise ParameterError(f"{path}: time column: non-finite value at {where} {k + first}")
    u = "s" if unit_s == 1.0 else {1e-3: "ms", 1e-6: "us"}.get(unit_s, f"x {unit_s:g} s")
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0))
        raise ParameterError(
            f"{path}: time does not increase at {where} {k + 1 + first}: {t[k + 1]!r} {u} after {t[k]!r} {u}"
        )
    step = float(np.median(dt))
    tol = _rounding(t)
    mean = float(t[-1] - t[0]) / (t.size - 1)
    dev = np.abs(dt - step)
    if np.max(dev) > 0.01 * step + 1e-9 / unit_s and np.max(np.abs(dt - mean)) > 0.01 * mean + 2 * tol:
        k = int(np.argmax(dev))
        rounded = f", the column rounded to {2 * tol:g} {u}" if tol > 8 * np.spacing(float(np.max(np.abs(t)))) else ""
        raise ParameterError(
            f"{path}: time steps are not uniform ({where} {k + 1 + first}: step {dt[k]:g} {u}, typical {step:g} {u}"
            f"{rounded}); resample first"
        )
    median_Hz = 1.0 / (step * unit_s)
    lo, hi = RATE_RANGE_HZ
    if lo <= median_Hz <= hi and _reproduces(t, step, tol):
        return TimeRate(median_Hz, "median step", median_Hz, tol)
    sr, how = _whole_column_rate(t, unit_s, tol)
    return TimeRate(sr if sr is not None else median_Hz, how if sr is not None else "median step", median_Hz, tol)


def _whole_column_rate(t: np.ndarray, unit_s: float, tol: float):
    """(rate Hz, how) of a uniform time column ``t`` (in units of ``unit_s`` s) from all of it:
    the least-squares slope of t against the sample number, snapped to the roundest rate (whole
    Hz, then 1 to 9 decimals) that reproduces every time in the column to within its rounding
    ``tol`` ("whole column"), else the slope's own rate ("least squares"); (None, "") if the
    slope is not positive.

    The median step of a rounded column is off by the rounding of its times: a 2048-Hz column of
    6 decimals steps by 0.000488 s (2049.18 Hz) or 0.000489 s; one of 4 decimals by 0.0005 s; a
    long column's steps by the rounding of its large times (50 Hz over 3000 s from t = 5000 s
    gives 49.999999998909 Hz).  The whole column averages the rounding out."""
    ic = np.arange(t.size, dtype=np.float64) - 0.5 * (t.size - 1)
    slope = float(np.dot(ic, t - t[0]) / np.dot(ic, ic))
    if not (math.isfinite(slope) and slope > 0):
        return None, ""
    for digits in range(10):
        cand = round(1.0 / (slope * unit_s), digits)
        if cand > 0 and _reproduces(t, 1.0 / (cand * unit_s), tol):
            return float(cand), "whole column"
    return 1.0 / (slope * unit_s), "least squares"


#: bytes of a CSV/TSV file's start (the header and its first rows) from which its size is estimated
_SAMPLE_BYTES = 1 << 20


def _delimiter(first: str, path: Path) -> str:
    delim = "\t" if ("\t" in first or path.suffix.lower() in (".tsv", ".txt")) else ","
    if delim == "," and ";" in first and "," not in first:
        delim = ";"
    return delim


def precheck(data: bytes, size: int, path: Path, rate, limit, max_duration_s) -> None:
    """Refuse a CSV/TSV file of ``size`` bytes (``data``: all of them, or its first ones) of more
    than ``limit`` values (rows x columns), or longer than ``max_duration_s``, before it is read:
    its rows estimated from ``size`` and the mean length of the lines in its first MiB, and
    counted (its line ends, once all is read) where the estimate is within a factor of 2 of the
    limit.  A file under 2 ``limit`` bytes is never refused (a value takes two: a digit and a
    delimiter or line end), nor one it cannot make out (the reader then names the problem)."""
    if limit is None or size < 2 * limit:
        return
    head = data[:_SAMPLE_BYTES]
    lines = head.split(b"\n")
    if len(head) < size:
        lines = lines[:-1]  # the last is cut by the sample
    pos, first, stated = 0, None, None
    for k, raw in enumerate(lines):
        line = (raw[3:] if k == 0 and raw.startswith(b"\xef\xbb\xbf") else raw).decode("utf-8", "replace")
        pos += len(raw) + 1
        if line.strip() and not line.lstrip().startswith("#"):
            first, body = line.rstrip("\r"), lines[k + 1 :]
            break
        try:
            stated = _rate_statement(line, k + 1, path, stated)
        except ParameterError:
            pass  # the reader names it
    if first is None or not body:
        return
    delim = _delimiter(first, path)
    header = [h.strip() for h in next(csv.reader([first], delimiter=delim))]
    ncol = len(header)
    rows = int(math.ceil((size - pos) * len(body) / sum(len(b) + 1 for b in body)))
    estimated = "the file size and its first rows"
    if limit / 2 < rows * ncol <= 2 * limit:  # near the limit: count the lines (once all are read)
        if len(data) < size:
            return
        rows, estimated = data.count(b"\n", pos), ""
        rows += data[-1:] != b"\n" and size > pos  # no final newline
    sr = rate if rate is not None else stated[0] if stated is not None else None
    tcol = [(j, u) for j, h in enumerate(header) if (u := time_unit_s(h)) is not None]
    if sr is None and tcol:
        t = []
        for b in body[:1000]:
            try:
                t.append(float(b.split(delim.encode())[tcol[0][0]]))
            except (ValueError, IndexError):
                continue
        dt = np.diff(t)
        if dt.size and np.median(dt) > 0:
            sr = 1.0 / (float(np.median(dt)) * tcol[0][1])
    check_size(path, rows, ncol, sr, limit, estimated=estimated)
    check_duration(path, rows, sr, max_duration_s, estimated=estimated)


def read(data: bytes, path: Path, rate, max_values=None, max_duration_s=None) -> EmgRecording:
    """The recording of a CSV/TSV file's bytes ``data``: a header row naming the channels, a
    time column or a stated rate, one row per sample."""
    precheck(data, len(data), path, rate, max_values, max_duration_s)
    raw = data.removeprefix(codecs.BOM_UTF8)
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
    pos, lineno, first = 0, 0, None
    stated = None  # a "# sample_rate_Hz = ..." line before the header: (rate, its line number)
    while pos < len(text):
        end = text.find(nl_, pos)
        end = len(text) if end < 0 else end
        line, pos = _as_str(text[pos:end]), end + 1  # (str's whitespace: bytes' has no \x1c-\x1f)
        lineno += 1
        if line.strip() and not line.lstrip().startswith("#"):
            first = line
            break
        stated = _rate_statement(line, lineno, path, stated)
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
    seen = {}  # name -> its first column
    j = next((j for j, h in enumerate(header) if seen.setdefault(h.lower(), j) != j), None)
    if j is not None:
        i = seen[header[j].lower()]
        raise ParameterError(f"{path}: duplicate column names in the header: {header[i]!r} (column {i + 1}) and "
                             f"{header[j]!r} (column {j + 1})")  # fmt: skip
    vals = _fast_numeric(body, delim, len(header))
    if vals is None:  # not a clean numeric table: the careful parser finds and names the problem
        body = _as_str(body)
        lines = [first] + [ln for ln in body.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
        rows = list(csv.reader(io.StringIO("\n".join(lines)), delimiter=delim))
        vals = _careful_numeric(path, rows, header)
    return _delimited_recording(path, vals, header, rate, stated)


def _as_str(text) -> str:
    """The text of ``text``: a str as it is, ASCII bytes decoded."""
    return text if isinstance(text, str) else text.decode("ascii")


def _fast_numeric(body, delim: str, ncol: int):
    """All data rows at once: by :mod:`corpora.numtext` when the text is plain, else by numpy's C
    parser (``numpy.loadtxt``: comment and blank lines skipped); None if anything is irregular
    (then the careful parser names the problem).  ``body``: str, or ASCII bytes."""
    quotes = "\"'" if isinstance(body, str) else (b'"', b"'")
    if not body or body.isspace() or any(c in body for c in quotes):  # (isspace stops at the first non-space)
        return None
    from .. import numtext

    vals = numtext.parse(body, delim, ncol)  # the plain case, in one compiled pass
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
                at_end = i == last and j == len(r) - 1
                cut = " (the last value of the last row: the file may be cut short)" if at_end else ""
                raise ParameterError(f"{path}: row {i + 2}, column {header[j]!r}: {x!r} is not a number{cut}") from None
    return vals


#: a comment line that states the sample rate: "# sample_rate_Hz = 2048" (also sample_rate,
#: sampling_rate, fs, sr, srate; "=" or ":"; "Hz" after the number or not; any case)
_RATE_LINE = re.compile(r"\s*#\s*(sample[_ ]?rate(?:[_ ]?hz)?|sampling[_ ]?rate(?:[_ ]?hz)?|fs(?:[_ ]?hz)?|srate|sr)"
                        r"\s*[=:]\s*(\S+?)\s*(?:hz)?\s*", re.IGNORECASE)  # fmt: skip


def _rate_statement(line: str, lineno: int, path, stated):
    """``stated`` updated by a comment line before a CSV/TSV header: (rate Hz, line number) if
    the line states the sample rate (:data:`_RATE_LINE`); a value that is no number, or a second
    statement of another rate, is refused naming the line."""
    m = _RATE_LINE.fullmatch(line.rstrip("\r"))
    if m is None:
        return stated
    try:
        sr = float(m.group(2))
    except ValueError:
        raise ParameterError(f"{path}: line {lineno}: {m.group(1)} = {m.group(2)!r} is not a number (Hz)") from None
    if not math.isfinite(sr):
        raise ParameterError(f"{path}: line {lineno}: {m.group(1)} = {m.group(2)!r}: expected a sample rate in Hz")
    if stated is not None and stated[0] != sr:
        raise ParameterError(f"{path}: line {lineno} states a sample rate of {sr:g} Hz, line {stated[1]} one of "
                             f"{stated[0]:g} Hz")  # fmt: skip
    return (sr, lineno) if stated is None else stated


def _delimited_recording(path, vals, header, rate, stated=None):
    """The recording of a CSV/TSV table: its first time column (:func:`time_unit_s`) gives the
    start and, with no ``# sample_rate_Hz = ...`` line (``stated``: (rate, line)), the rate
    (:func:`_time_rate`); a stated rate must reproduce the time column to within its rounding,
    and is the rate.  Other time columns are dropped, each with a note."""
    times = [(j, u) for j, h in enumerate(header) if (u := time_unit_s(h)) is not None]
    notes = []
    if times:
        j, unit = times[0]
        name = header[j]
        tr = _time_rate(vals[:, j], path, unit_s=unit)
        uname = {1.0: "s", 1e-3: "ms", 1e-6: "us"}.get(unit, f"{unit:g} s")
        if stated is not None:
            sr = stated[0]
            if abs(tr.sr_Hz - sr) > 1e-9 * sr and not _reproduces(vals[:, j], 1.0 / (sr * unit), tr.rounding):
                raise ParameterError(f"{path}: line {stated[1]} states a sample rate of {sr:g} Hz but the time column "
                                     f"{name!r} says {tr.sr_Hz:.6g} Hz")  # fmt: skip
            notes.append(f"sample rate {sr:g} Hz as line {stated[1]} states (the time column {name!r} agrees)")
            what = f"line {stated[1]} states"
        else:
            sr = tr.sr_Hz
            what = "the time column says"
            rounded = f"{2 * tr.rounding:.3g} {uname}"
            if tr.how == "whole column":
                notes.append(f"sample rate {sr:.10g} Hz from the whole time column {name!r} (its times rounded to "
                             f"{rounded}; its median step would give {tr.median_Hz:.6g} Hz)")  # fmt: skip
            elif tr.how == "least squares":
                notes.append(f"sample rate {sr:.10g} Hz: the least-squares rate of the whole time column {name!r} (no "
                             f"round rate gives its times to within their rounding, {rounded}; its median step would "
                             f"give {tr.median_Hz:.6g} Hz)")  # fmt: skip
        if unit != 1.0:
            notes.append(f"time column {name!r} in {uname}")
        t0 = float(vals[0, j]) * unit
        notes += [f"column {header[k]!r}: a second time column, not a channel; ignored" for k, _u in times[1:]]
        drop = {k for k, _u in times}
        keep = [k for k in range(len(header)) if k not in drop]
    else:
        if stated is not None:
            sr, what = stated[0], f"line {stated[1]} states"
            notes.append(f"sample rate {sr:g} Hz as line {stated[1]} states (no time column: starting at 0 s)")
        elif rate is None:
            raise ParameterError(
                f"{path}: no time column ({'/'.join(TIME_COLUMNS)}, time_ms, ...) and no '# sample_rate_Hz = ...' line; "
                f"give the sample rate (--emg-rate HZ or [emg] sample_rate_Hz)"
            )
        else:
            sr, what = float(rate), "it is"  # (the rate given: the check below holds)
        t0, keep = 0.0, list(range(len(header)))
    if rate is not None and abs(rate - sr) > 1e-6 * sr:
        raise ParameterError(f"{path}: a sample rate of {rate} Hz was given but {what} {sr:g} Hz")
    if not keep:
        raise ParameterError(f"{path}: only a time column, no channels")
    return EmgRecording(vals[:, keep], tuple(header[k] for k in keep), float(sr), t0, str(path), notes=tuple(notes))


def write_recording(path: Path, rec: EmgRecording) -> None:
    """A ``# sample_rate_Hz = ...`` line (the rate, to the bit), a time column and the channels,
    every value in Python's shortest round-trip form (read back to the same bits)."""
    delim = "," if path.suffix.lower() == ".csv" else "\t"
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write(f"# sample_rate_Hz = {float(rec.sr_Hz)!r}\n")  # the rate itself, not the time column's estimate
        f.write(delim.join(("t_s",) + rec.channels) + "\n")
        for i, row in enumerate(rec.data):
            f.write(delim.join([repr(float(rec.t0_s + i / rec.sr_Hz))] + [repr(float(x)) for x in row]) + "\n")
