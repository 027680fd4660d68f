"""EDF (16-bit) and BDF (24-bit) EMG files, EDF+/BDF+ included: read from the file's bytes,
write, and the check of a file whose data are not the whole records its header declares.

The format (Kemp et al. 1992, EDF; Kemp & Olivan 2003, EDF+; BioSemi's 24-bit BDF) is a
fixed-width ASCII header followed by data records of little-endian integers (exactly as many as
the header declares: a record count of -1, allowed while recording, is taken from the file
size); physical value = (digital - dig_min) (phys_max - phys_min) / (dig_max - dig_min) +
phys_min.  Written here rather than taken from a library because the whole format is a page
long and the refusals must name the field.

* **Mixed rates.**  Each signal has its own samples per record.  The slower channels are brought
  up to the fastest kept channel's rate (scipy.signal.resample_poly, an exact integer ratio),
  each with a note in the processing log.
* **EDF+D** (discontinuous; the reserved field starts "EDF+D" or "BDF+D").  Each record's onset
  is the first time-keeping TAL of the first annotation channel.  Records that follow each other
  without a gap are one segment; a file of one segment is read as continuous, one of several is
  refused, naming the segments and the first gap.
* Annotation channels ("EDF Annotations", "BDF Annotations") are otherwise skipped.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np

from ..emg import RATE_RANGE_HZ, EmgRecording, check_duration, check_size
from ..errors import ParameterError

EXTENSIONS = ("edf", "bdf")
ANNOTATIONS = ("EDF Annotations", "BDF Annotations")


def _field(raw: bytes, path, what: str) -> str:
    try:
        return raw.decode("ascii").strip()
    except UnicodeDecodeError:
        raise ParameterError(f"{path}: EDF header field '{what}' is not ASCII") from None


def _num(text: str, path, what: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ParameterError(f"{path}: EDF header field '{what}' = {text!r} is not a number") from None


def _int(text: str, path, what: str) -> int:
    x = _num(text, path, what)
    if not (math.isfinite(x) and x == int(x)):
        raise ParameterError(f"{path}: EDF header field '{what}' = {text!r} is not a whole number")
    return int(x)


def _records(path, declared: int, data_bytes: int, rec_len: int) -> int:
    """The number of data records, held to the file size: the data must be whole records, as
    many as the header declares (-1, allowed while recording: as many as the file holds)."""
    whole, part = divmod(data_bytes, rec_len)
    held = f"{whole} complete record{'' if whole == 1 else 's'}" + (f" and {part} bytes of one more" if part else "")
    if declared == -1:
        if part:
            raise ParameterError(f"{path}: truncated: the last data record is incomplete ({part} of its {rec_len} bytes; "
                                 f"the header's record count is -1, unknown while recording)")  # fmt: skip
        declared = whole
    elif declared < 0:
        raise ParameterError(
            f"{path}: EDF header field 'number of records' = {declared}: expected >= 1, or -1 while recording"
        )
    elif data_bytes < declared * rec_len:
        raise ParameterError(f"{path}: truncated: the header says {declared} data records of {rec_len} bytes, "
                             f"the file holds {held}")  # fmt: skip
    elif data_bytes > declared * rec_len:
        raise ParameterError(f"{path}: the header says {declared} data records of {rec_len} bytes but the file holds "
                             f"{held}: the record count and the file size disagree")  # fmt: skip
    if declared < 1:
        raise ParameterError(f"{path}: no data records")
    return declared


def precheck(head: bytes, size: int, path, rate, max_values, max_duration_s) -> None:
    """read()'s refusals from the header and the file's size, before its records are read."""
    read(head, path, rate, max_values, max_duration_s, size=size)


def read(blob: bytes, path, rate=None, max_values=None, max_duration_s=None, *, size=None) -> EmgRecording | None:
    """The recording of an EDF/BDF file's bytes ``blob``: its data channels at the fastest one's
    rate.  A file of more than ``max_values`` values (samples x data channels, from the header's
    record count; None: no limit) is refused before its data are decoded, and so is one longer
    than ``max_duration_s`` seconds (None: no limit).  With ``size``, the size of a file of which
    ``blob`` is the head: only the checks of the header (None)."""
    size = len(blob) if size is None else size
    if size < 256:
        raise ParameterError(f"{path}: too short for an EDF/BDF header ({size} bytes)")
    bdf = blob[0] == 0xFF
    if not bdf and blob[:8].strip() not in (b"0",):
        raise ParameterError(f"{path}: not an EDF or BDF file (version field {blob[:8]!r})")
    header_bytes = _int(_field(blob[184:192], path, "header bytes"), path, "header bytes")
    n_records = _int(_field(blob[236:244], path, "number of records"), path, "number of records")
    rec_dur = _num(_field(blob[244:252], path, "record duration"), path, "record duration")
    ns = _int(_field(blob[252:256], path, "number of signals"), path, "number of signals")
    if ns < 1 or header_bytes != 256 * (ns + 1):
        raise ParameterError(f"{path}: EDF header is inconsistent ({ns} signals, {header_bytes} header bytes)")
    if size < header_bytes:
        raise ParameterError(f"{path}: truncated: EDF header is inconsistent with the file size: {ns} signals take "
                             f"{header_bytes} header bytes, the file has {size}")  # fmt: skip
    if not (math.isfinite(rec_dur) and rec_dur > 0):
        raise ParameterError(f"{path}: EDF record duration {rec_dur} s must be a finite number > 0")
    if len(blob) < header_bytes:  # (a head shorter than the header: checked once all is read)
        return None
    h = blob[256:header_bytes]
    # the signals' header fields, each for every signal before the next: their widths (bytes)
    widths = {"label": 16, "transducer": 80, "dim": 8, "pmin": 8, "pmax": 8, "dmin": 8, "dmax": 8,
              "prefilter": 80, "nsamp": 8}  # fmt: skip
    offs = dict(zip(widths, (ns * a for a in itertools.accumulate(widths.values(), initial=0))))

    def get(name, i):
        start = offs[name] + i * widths[name]
        return _field(h[start : start + widths[name]], path, name)

    labels = [get("label", i) for i in range(ns)]
    nsamp = [_int(get("nsamp", i), path, f"samples per record of {labels[i]!r}") for i in range(ns)]
    for label, k in zip(labels, nsamp):
        if k < 1:
            raise ParameterError(f"{path}: EDF header field 'samples per record of {label!r}' = {k} must be >= 1")
    width = 3 if bdf else 2
    rec_len = sum(nsamp) * width
    notes = []
    keep = [i for i in range(ns) if labels[i] not in ANNOTATIONS]
    if not keep:
        raise ParameterError(f"{path}: no data channels (only annotations)")
    top = max(nsamp[i] for i in keep)
    lo, hi = RATE_RANGE_HZ
    for i in keep:
        r = nsamp[i] / rec_dur
        if not lo <= r <= hi:
            raise ParameterError(f"{path}: channel {labels[i]!r}: sample rate {r!r} Hz is outside the allowed range "
                                 f"[{lo:g}, {hi:g}] Hz (EDF header field 'samples per record' = {nsamp[i]}, records "
                                 f"of {rec_dur:g} s)")  # fmt: skip
    n_records = _records(path, n_records, size - header_bytes, rec_len)
    sr = top / rec_dur
    check_size(path, n_records * top, len(keep), sr, max_values)
    check_duration(path, n_records * top, sr, max_duration_s)
    if len(blob) < size:
        return None
    raw = np.frombuffer(blob, dtype=np.uint8, count=n_records * rec_len, offset=header_bytes).reshape(
        n_records, rec_len
    )
    starts = np.concatenate([[0], np.cumsum(nsamp)]) * width
    if _field(blob[192:236], path, "reserved")[:5] in ("EDF+D", "BDF+D"):
        notes += _continuous(path, raw, labels, starts, rec_dur)
    out = []
    for i in keep:
        seg = raw[:, starts[i] : starts[i + 1]].reshape(-1, width)
        if bdf:
            v = seg[:, 0].astype(np.int32) | (seg[:, 1].astype(np.int32) << 8) | (seg[:, 2].astype(np.int32) << 16)
            v = np.where(v >= 1 << 23, v - (1 << 24), v)
        else:
            v = seg.copy().view("<i2").reshape(-1).astype(np.int32)
        pmin, pmax = _num(get("pmin", i), path, "physical minimum"), _num(get("pmax", i), path, "physical maximum")
        dmin, dmax = _num(get("dmin", i), path, "digital minimum"), _num(get("dmax", i), path, "digital maximum")
        if dmax == dmin or pmax == pmin:
            raise ParameterError(f"{path}: channel {labels[i]!r}: degenerate physical or digital range")
        x = (v - dmin) * ((pmax - pmin) / (dmax - dmin)) + pmin
        if nsamp[i] != top:  # a slower channel, brought up to the fastest one's rate by an exact ratio
            from scipy.signal import resample_poly

            g = math.gcd(top, nsamp[i])
            x = resample_poly(x, top // g, nsamp[i] // g)
            notes.append(f"channel {labels[i]!r} ({nsamp[i] / rec_dur:g} Hz) resampled to {sr:g} Hz")
        out.append(x)
    if rate is not None and abs(rate - sr) > 1e-6 * sr:
        raise ParameterError(f"{path}: a sample rate of {rate} Hz was given but the EDF header says {sr:g} Hz")
    return EmgRecording(np.stack(out, axis=1), tuple(labels[i] for i in keep), float(sr), 0.0, str(path),
                        tuple(get("dim", i) for i in keep), notes=tuple(notes))  # fmt: skip


def _onset(path, record: bytes, k: int, label: str) -> float:
    """The onset (s) of data record ``k`` (from 1): the first TAL of its annotation channel
    (``+onset\\x14\\x14``, EDF+ section 2.2.4)."""
    head = record.split(b"\x14", 1)[0]
    try:
        text = head.decode("ascii")
        if text[:1] not in "+-" or not text[1:]:
            raise ValueError
        t = float(text)
    except (UnicodeDecodeError, ValueError):
        raise ParameterError(f"{path}: EDF+D record {k}: channel {label!r} does not start with a time-keeping TAL "
                             f"('+onset' and 0x14 0x14; it starts {record[:16]!r}), so the record's onset is "
                             f"unknown") from None  # fmt: skip
    if not math.isfinite(t):
        raise ParameterError(f"{path}: EDF+D record {k}: channel {label!r}: onset {text!r} is not a finite time (s)")
    return t


def _continuous(path, raw, labels, starts, rec_dur: float) -> list:
    """Check that an EDF+D file's records follow each other without a gap (a note says so), or
    refuse it naming its segments and its first gap: synth reads one continuous recording."""
    ann = [i for i, lab in enumerate(labels) if lab in ANNOTATIONS]
    if not ann:
        raise ParameterError(f"{path}: an EDF+D (discontinuous) file without an annotation channel: its records' "
                             f"onsets are unknown")  # fmt: skip
    a = ann[0]
    onsets = [_onset(path, bytes(raw[k, starts[a] : starts[a + 1]]), k + 1, labels[a]) for k in range(raw.shape[0])]
    segments = [[0, 0]]  # [first record, last record] (from 0)
    for k in range(1, len(onsets)):
        if abs(onsets[k] - (onsets[k - 1] + rec_dur)) <= 1e-6 * max(1.0, rec_dur):
            segments[-1][1] = k
        else:
            segments.append([k, k])
    if len(segments) == 1:
        return ["EDF+D without a gap between its records: read as continuous"]
    spans = [f"{onsets[a]:.3f}-{onsets[b] + rec_dur:.3f} s" for a, b in segments[:3]]
    more = f", ... {len(segments) - 3} more" if len(segments) > 3 else ""
    end = segments[0][1]
    gap = onsets[end + 1] - (onsets[end] + rec_dur)
    gap_text = f"a gap of {gap:.3f} s" if gap > 0 else f"an overlap of {-gap:.3f} s"
    raise ParameterError(f"{path}: EDF+D with {len(segments)} segments ({', '.join(spans)}{more}; {gap_text} after "
                         f"record {end + 1}): synth reads one continuous recording; export one segment (EDFbrowser "
                         f"\"Reduce\", Luna MASK/RE/WRITE)")  # fmt: skip


_RECORD_CHOICES_S = (1.0, 0.5, 0.25, 0.2, 0.125, 0.1, 0.05, 0.04, 0.025, 0.02, 0.01, 0.005, 0.002, 0.001)


def write(
    path: str | Path,
    data: np.ndarray,
    labels,
    sr_Hz: float,
    *,
    bdf: bool = False,
    units="uV",
    record_s: float | None = None,
) -> None:
    """Write channels (n, c) as EDF (16-bit) or BDF (24-bit), each scaled to its own range.

    Without ``record_s``, the longest record of 1 s down to 1 ms that divides the recording into
    whole records is used, so nothing is padded; otherwise the last record is padded by
    repeating the final sample.
    """
    data = np.asarray(data, dtype=np.float64)
    n, c = data.shape
    if record_s is None:
        record_s = 1.0
        for r in _RECORD_CHOICES_S:
            spr = r * sr_Hz
            if abs(spr - round(spr)) < 1e-9 and round(spr) > 0 and n % round(spr) == 0:
                record_s = r
                break
    spr = int(round(record_s * sr_Hz))
    if abs(spr - record_s * sr_Hz) > 1e-6:
        raise ParameterError(f"EDF record of {record_s} s does not hold a whole number of samples at {sr_Hz} Hz")
    n_rec = int(np.ceil(n / spr))
    pad = n_rec * spr - n
    if pad:
        data = np.concatenate([data, np.repeat(data[-1:], pad, axis=0)])
    dmax = (1 << 23) - 1 if bdf else 32767
    dmin = -dmax - 1
    pmin = data.min(axis=0)
    pmax = data.max(axis=0)
    pmax = np.where(pmax > pmin, pmax, pmin + 1.0)
    margin = 1e-4 * (pmax - pmin)  # the 8-character header fields round: keep every sample inside
    pmin, pmax = pmin - margin, pmax + margin

    def f(s, w):
        return str(s)[:w].ljust(w).encode("ascii")

    def num(x, w=8):
        if float(x).is_integer() and len(str(int(x))) <= w:
            return f(str(int(x)), w)
        for fmt in ("{:.6g}", "{:.4g}", "{:.2g}"):
            s = fmt.format(x)
            if len(s) <= w:
                return f(s, w)
        raise ParameterError(f"EDF: value {x} does not fit an 8-character field")

    head = (b"\xffBIOSEMI" if bdf else f("0", 8)) + f("X X X X", 80) + f("Startdate X X X X", 80)
    head += f("01.01.00", 8) + f("00.00.00", 8) + num(256 * (c + 1)) + f("24BIT" if bdf else "", 44)
    head += num(n_rec) + num(record_s) + f(c, 4)
    labels = list(labels)
    units = [units] * c if isinstance(units, str) else list(units)
    head += b"".join(f(label, 16) for label in labels) + b"".join(f("", 80) for _ in labels)
    head += b"".join(f(u, 8) for u in units)
    head += b"".join(num(x) for x in pmin) + b"".join(num(x) for x in pmax)
    # the header fields are rounded: scale with the values actually written
    pmin_w = np.array([float(num(x)) for x in pmin])
    pmax_w = np.array([float(num(x)) for x in pmax])
    head += b"".join(num(dmin) for _ in labels) + b"".join(num(dmax) for _ in labels)
    head += (
        b"".join(f("", 80) for _ in labels) + b"".join(num(spr) for _ in labels) + b"".join(f("", 32) for _ in labels)
    )
    dig = np.rint((data - pmin_w) * ((dmax - dmin) / (pmax_w - pmin_w)) + dmin)
    # record by record, in each the samples of one channel after another
    dig = np.clip(dig, dmin, dmax).astype(np.int32).reshape(n_rec, spr, c).transpose(0, 2, 1)
    if bdf:
        u = (dig & 0xFFFFFF).astype(np.uint32)
        samples = np.stack([u & 0xFF, (u >> 8) & 0xFF, (u >> 16) & 0xFF], axis=-1).astype(np.uint8).tobytes()
    else:
        samples = dig.astype("<i2").tobytes()
    Path(path).write_bytes(head + samples)


def write_recording(path: Path, rec: EmgRecording) -> None:
    """A recording as EDF or BDF (by the extension), each channel scaled to its own range."""
    write(path, rec.data, [c[:16] for c in rec.channels], rec.sr_Hz, bdf=path.suffix.lower() == ".bdf")
