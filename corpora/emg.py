"""EMG recordings (:class:`EmgRecording`), the limits on how long a file may be, and the
assignment of channels to the five intrinsic laryngeal muscles.  The readers and writers of the
file formats are corpora.formats.

Every problem with a file is a :class:`ParameterError` whose message starts with the file name
and names the channel, row or field and what is wrong.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .errors import ParameterError

MUSCLES = ("CT", "TA", "LCA", "PCA", "IA")
#: allowed EMG sample rates (Hz): below 50 Hz nothing of an EMG survives; above 100 kHz is no EMG system
RATE_RANGE_HZ = (50.0, 100_000.0)
#: The most values (samples x columns read, a CSV's time column included) an EMG file may hold
#: for a reader to take it: 50 million, a little over 10 minutes of 8 channels at 10 kHz (48
#: million).  A reader holds the whole recording in memory as float64 and the processing filters
#: each channel at its full rate, so the peak memory of reading and processing grows with the
#: values: about 35 bytes a value for CSV/TSV (the text, the parsed table, the channels), 18 for
#: EDF (benchmarks/bench_long_emg.py: 11.4 GB and 5.2 GB for an hour of 8 channels at 10 kHz),
#: i.e. about 1.8 GB for a CSV at the limit.  What comes after
#: (activations at 1 kHz, the synthesis streaming to disk a block at a time) holds far less.  A
#: file over the limit is refused from its header or its size, before a sample is decoded.
MAX_EMG_VALUES = 50_000_000


@dataclass(frozen=True)
class EmgRecording:
    """Channels (n samples, c channels) sampled at ``sr_Hz`` from ``t0_s``; ``path`` for messages;
    ``notes``: what the reader noticed, for the processing log."""

    data: np.ndarray
    channels: tuple
    sr_Hz: float
    t0_s: float = 0.0
    path: str = "<memory>"
    units: tuple = field(default=())
    #: what the reader noticed and did (a rate from a rounded time column, a time column in ms,
    #: a column dropped): lines of the processing log (corpora.activations)
    notes: tuple = field(default=(), compare=False)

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
            raise ParameterError(
                f"{self.path}: sample rate {self.sr_Hz!r} Hz is outside the allowed range [{lo:g}, {hi:g}] Hz"
            )
        bad = ~np.isfinite(d)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise ParameterError(
                f"{self.path}: channel {chans[j]!r} has a non-finite value ({d[i, j]}) at sample {i} "
                f"(t = {self.t0_s + i / self.sr_Hz:.4f} s)"
            )
        object.__setattr__(self, "data", d)
        object.__setattr__(self, "channels", chans)
        object.__setattr__(self, "notes", tuple(str(n) for n in self.notes))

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


def _seconds(x: float) -> str:
    return f"{x:.0f} s" if x >= 100 else f"{x:.3g} s"


def too_long(
    path,
    samples: int,
    columns: int,
    sr_Hz: float | None,
    limit: int | None,
    *,
    estimated: str = "",
    values: int | None = None,
) -> str | None:
    """The message refusing a file of ``samples`` x ``columns`` values (or ``values``, where the
    columns differ in length: a MAT file's variables) over ``limit`` (None: no limit), or None if
    it is within the limit.  ``sr_Hz`` (None if unknown) turns samples into seconds;
    ``estimated`` says how the count was found when the header does not give it."""
    exact = values is None
    values = samples * columns if exact else values
    if limit is None or values <= limit:
        return None
    per_piece = max(1, limit * samples // values)  # samples a piece may hold
    pieces = -(-samples // per_piece)
    what = f"{samples} samples x {columns} columns = {values} values"
    if not exact:
        what = f"{values} values in {columns} columns, the longest {samples} samples"
    if sr_Hz:
        size = f"{_seconds(samples / sr_Hz)} at {sr_Hz:g} Hz ({what})"
        piece = f"{_seconds(math.floor(per_piece / sr_Hz))}" if per_piece >= sr_Hz else _seconds(per_piece / sr_Hz)
        piece = f"at most {piece} ({per_piece} samples)"
    else:
        size, piece = what, f"at most {per_piece} samples"
    est = f"about {size}, estimated from {estimated}" if estimated else size
    why = " (MAX_EMG_VALUES: a whole recording is read and processed in memory)" if limit == MAX_EMG_VALUES else ""
    return (
        f"{path}: too long to read at once: {est}, over the limit of {limit} values{why}; split it into "
        f'{pieces} pieces of {piece} and run each (with [emg] normalise = "mvc" the pieces share one scale)'
    )


def check_size(path, samples: int, columns: int, sr_Hz: float | None, limit: int | None, **counted) -> None:
    """ParameterError (the :func:`too_long` message) if the file is over ``limit`` values;
    ``counted``: how the count was found and the values of unequal columns, as :func:`too_long`
    takes them."""
    msg = too_long(path, samples, columns, sr_Hz, limit, **counted)
    if msg is not None:
        raise ParameterError(msg)


def check_duration(path, samples: int, sr_Hz: float | None, max_duration_s: float | None, *, estimated: str = ""):
    """ParameterError if a recording of ``samples`` at ``sr_Hz`` lasts longer than
    ``max_duration_s`` (None: no limit); ``estimated`` says how the count was found when the
    header does not give it."""
    if max_duration_s is None or not sr_Hz or samples / sr_Hz <= max_duration_s:
        return
    per_piece = max(1, int(math.floor(max_duration_s * sr_Hz)))
    pieces = -(-samples // per_piece)
    est = f", estimated from {estimated}" if estimated else ""
    raise ParameterError(
        f"{path}: too long: {_seconds(samples / sr_Hz)} at {sr_Hz:g} Hz ({samples} samples{est}), over the limit of "
        f"{max_duration_s:g} s for one EMG file; split it into {pieces} pieces of at most "
        f"{_seconds(per_piece / sr_Hz)} ({per_piece} samples) and run each"
    )


# ----------------------------------------------------------------------------------------------
# channels -> muscles
# ----------------------------------------------------------------------------------------------
def shown_channels(channels, most: int = 12) -> str:
    """The channel names for a message: a list as repr shows it, the first ``most`` of a longer
    one and how many more (a file of a million columns gets a line, not megabytes)."""
    names = list(channels)
    if len(names) <= most:
        return repr(names)
    return repr(names[:most])[:-1] + f", ... and {len(names) - most} more]"


#: words of a channel name that say nothing of the muscle: its side, the signal, units, numbering
_SIDE_WORDS = {"r", "l", "rt", "lt", "right", "left", "re", "li", "dx", "sx", "rechts", "links", "side", "bilateral"}
_NOISE_WORDS = {"emg", "m", "mm", "mus", "musc", "muscle", "musculus", "ch", "chan", "channel", "raw", "env", "envelope",
                "rect", "rectified", "rms", "signal", "uv", "mv", "v", "the", "of", "and", "or"}  # fmt: skip
#: anatomical names (the words of a channel name other than side and noise, joined): each a
#: regular expression, matched whole; "cricoarytenoid" alone (lateral or posterior?) matches none
_ANATOMY = {
    "CT": r"crico-?thyr[eo]?oid(eus|ei|eum)?|pars-?recta|pars-?obliqua",
    "TA": r"thyr[eo]?o-?arytenoid(eus|ei|eum)?(-?(externus|internus|muscularis|vocalis))?|vocalis|voc|"
          r"(internal-?)?thyroarytenoid",
    "LCA": r"lat(eral(is)?)?-?crico-?arytenoid(eus|ei|eum)?|crico-?arytenoid(eus|ei|eum)?-?lat(eral(is)?)?",
    "PCA": r"post(erior)?-?crico-?arytenoid(eus|ei|eum)?|crico-?arytenoid(eus|ei|eum)?-?post(erior|icus)?|posticus",
    "IA": r"inter-?arytenoid(eus|ei|eum)?|(trans(verse|versus)?-?|obl(ique|iquus)?-?)?arytenoid(eus|ei|eum)?"
          r"(-?(trans(verse|versus)?|obl(ique|iquus)?))?|inter-?ary",
}  # fmt: skip
_ANATOMY_RE = {m: re.compile(p) for m, p in _ANATOMY.items()}


def channel_muscles(name: str) -> set:
    """The muscles a channel's name names: a word that is a muscle's abbreviation, with or
    without a side ("PCA", "r_pca", "EMG CT", "RCT", "lTA"), or an anatomical name, with a side
    before or after it and common spellings ("R cricothyroid", "L. thyroarytenoid", "vocalis",
    "right posterior cricoarytenoid", "post. crico-arytenoid", "lateral cricoarytenoid (left)",
    "interarytenoid", "transverse arytenoid")."""
    words = [w for w in re.split(r"[^a-z0-9]+", str(name).lower()) if w]
    hits = set()
    for w in words:
        u = w.upper()
        if u in MUSCLES:
            hits.add(u)
        elif len(u) > 2 and u[0] in "RL" and u[1:] in MUSCLES:  # RCT, LTA, rPCA
            hits.add(u[1:])
    rest = [w for w in words if w not in _SIDE_WORDS and w not in _NOISE_WORDS and not w.isdigit()]
    if rest:
        joined = "-".join(rest)
        for m, rx in _ANATOMY_RE.items():
            if rx.fullmatch(joined) or rx.fullmatch(joined.replace("-", "")):
                hits.add(m)
    return hits


def assign_channels(rec: EmgRecording, mapping=None) -> dict:
    """{muscle: channel index}: without a mapping, the muscle each channel's name names
    (:func:`channel_muscles`: "PCA", "r_pca", "EMG CT", "R cricothyroid", ...); ``mapping`` is
    either a list in channel order (``["PCA", "CT", "-", "TA"]``; "-" skips a channel) or a dict
    ``{muscle: channel name}``."""
    out = {}
    if mapping is None:
        for j, name in enumerate(rec.channels):
            hits = channel_muscles(name)
            if len(hits) > 1:
                raise ParameterError(
                    f"{rec.path}: channel {name!r} names several muscles {sorted(hits)}; give a mapping"
                )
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
                f"{shown_channels(rec.channels)}: give a mapping, e.g. --channels {','.join(['PCA', 'CT', 'TA', 'LCA'][: len(rec.channels)])}"
            )
        return out
    if isinstance(mapping, str):
        mapping = [m.strip() for m in mapping.split(",")]
    if isinstance(mapping, Mapping):
        for m, ch in mapping.items():
            mu = str(m).upper()
            if mu not in MUSCLES:
                raise ParameterError(
                    f"{rec.path}: channel mapping: unknown muscle {m!r}; muscles are {', '.join(MUSCLES)}"
                )
            lower = [c.lower() for c in rec.channels]
            if str(ch).lower() not in lower:
                raise ParameterError(
                    f"{rec.path}: the mapping names channel {ch!r}, which is not in the file {shown_channels(rec.channels)}"
                )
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
            raise ParameterError(
                f"{rec.path}: channel mapping: unknown muscle {m!r} for channel {j + 1}; muscles are {', '.join(MUSCLES)} (or - to skip)"
            )
        if mu in out:
            raise ParameterError(f"{rec.path}: channel mapping: {mu} is given twice")
        out[mu] = j
    return out
