"""From EMG to normalised muscle activation 0..1.

The standard chain for intramuscular laryngeal EMG (e.g. Poletto et al. 2004 used rectified,
smoothed hooked-wire EMG normalised to its maximum):

1. band-pass (4th-order Butterworth, zero phase; default 30-1000 Hz, the band of intramuscular
   hooked-wire EMG, the upper edge capped at 0.45 fs) to remove movement artefact and noise;
2. full-wave rectification;
3. low-pass envelope (2nd-order Butterworth, zero phase, default 10 Hz: posturing happens at
   1-10 Hz, TH2007);
4. normalisation to 1.0: by the channel's maximum, or by a given maximal voluntary contraction
   (MVC, in the file's units, of the *envelope*);
5. an optional electromechanical delay (s) and gain per muscle.

Three kinds of channel (``kind``, or guessed from each channel: :func:`guess_kind`): raw EMG
takes the whole chain; rectified EMG (rectified, not smoothed) only the low-pass (step 3) and
steps 4-5; an envelope (rectified and smoothed already) only steps 4-5.  The guess reads the
channel's spectrum as well as its sign: raw and rectified EMG are broadband (most of their power
above 20 Hz), an envelope is not; raw EMG is symmetric about its running mean, rectified EMG is
not (it is floored at zero), so raw EMG with an amplifier's DC offset (no negative value) is still
raw.  Where the evidence is weak the log says so in one line that names ``[emg] kind``.

Normalisation by a maximal voluntary contraction takes ``mvc`` (per muscle, in the envelope's
units) or ``mvc_file``, an MVC trial processed by the same chain: each muscle's MVC is the
maximum of its envelope there.  A muscle normalised to its own maximum that stays at or above
0.95 for 50 ms or more in all is warned about (:data:`NEAR_MAX`, :data:`NEAR_MAX_S`).

Zero-phase filtering can ring a little below zero: the envelope is floored at 0 and this is not
counted as clipping.  Activations above 1 after gain or MVC normalisation are clipped to 1 and
the log says by how much.  Every channel that drives no muscle is named in the log.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from types import MappingProxyType

import numpy as np

from .emg import MUSCLES, EmgRecording, assign_channels, shown_channels
from .errors import ParameterError

#: the longest run (s; synth's config.MAX_DURATION_S, which corpora cannot import)
MAX_RUN_S = 3600.0
#: The most rows an activation table may have: the longest run at 1 kHz (the default rate_Hz).
#: The table is made whole (the time, the envelopes and activations of five muscles, then the
#: posture model's table), so it costs memory by the row: at the limit, ``synth run`` of a 3600-s
#: recording of four channels and a lung channel peaks at 0.94 GB, most of it the table (a 2.2-MB
#: file at 50 Hz can ask for any number of rows).  A recording whose table would be longer is
#: refused before a row is allocated (issue 35; docs/reliability.md).
MAX_ACTIVATION_ROWS = int(MAX_RUN_S * 1000) + 1
#: the kinds of channel (EmgProcessing.kind): "auto" guesses each channel's (guess_kind)
KINDS = ("auto", "raw", "rectified", "envelope")
#: a muscle normalised to its own maximum is warned about where its activation is at or above
#: NEAR_MAX for NEAR_MAX_S or more in all (issue 36: to its own maximum, every muscle is at 100 %
#: at its peak, which speech rarely asks of a muscle; docs/emg.md)
NEAR_MAX = 0.95
NEAR_MAX_S = 0.050


def setting(
    default,
    unit: str = "",
    lo: float = -math.inf,
    hi: float = math.inf,
    source: str = "",
    *,
    kind: str = "number",
    choices: tuple = (),
):
    """A field of :class:`EmgProcessing` with its unit, allowed range, source and kind: "number"
    (in [lo, hi]), "band" (two numbers in [lo, hi], low below high), "per_muscle" (a table
    muscle = number in [lo, hi]), "choice" (one of ``choices``), "channels" (muscles in channel
    order, or a table muscle = channel name), "optional" (a number in [lo, hi], or None) or "path"
    (a file's name, or None)."""
    meta = {"unit": unit, "range": (lo, hi), "source": source, "kind": kind, "choices": choices}
    if isinstance(default, dict):
        return field(default_factory=lambda: dict(default), metadata=meta)
    return field(default=default, metadata=meta)


def _number(name, value, unit, lo, hi):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"emg.{name} = {value!r}: expected a number{' (' + unit + ')' if unit else ''}")
    x = float(value)
    if not math.isfinite(x) or not lo <= x <= hi:
        u = f" {unit}" if unit else ""
        raise ParameterError(f"emg.{name} = {value!r}{u} is outside the allowed range [{lo:g}, {hi:g}]{u}")
    return x


def check_setting(f, value):
    """The value of EmgProcessing field ``f`` checked (and normalised: floats, upper-case muscles,
    tuples); a ParameterError names the field (``emg.NAME``), the value and what is allowed."""
    m = f.metadata
    unit, (lo, hi), kind, name = m["unit"], m["range"], m["kind"], f.name
    if kind == "number":
        return _number(name, value, unit, lo, hi)
    if kind == "optional":
        return None if value is None else _number(name, value, unit, lo, hi)
    if kind == "choice":
        if value not in m["choices"]:
            c = m["choices"]
            raise ParameterError(f"emg.{name} = {value!r}: choose {', '.join(c[:-1])} or {c[-1]}")
        return value
    if kind == "band":
        if not (isinstance(value, (list, tuple)) and len(value) == 2):
            raise ParameterError(f"emg.{name} = {value!r}: expected [low, high] {unit}")
        b = (_number(f"{name}[0]", value[0], unit, lo, hi), _number(f"{name}[1]", value[1], unit, lo, hi))
        if b[0] >= b[1]:
            raise ParameterError(f"emg.{name} = {list(value)!r}: low must be below high")
        return b
    if kind == "per_muscle":
        if not isinstance(value, Mapping):
            raise ParameterError(f"emg.{name}: expected a table of muscle = value")
        out = {}
        for k, v in value.items():
            mu = str(k).upper()
            if mu not in MUSCLES:
                raise ParameterError(f"emg.{name}.{k}: unknown muscle; muscles are {', '.join(MUSCLES)}")
            out[mu] = _number(f"{name}.{mu}", v, unit, lo, hi)
        return MappingProxyType(out)  # read-only: the settings are frozen
    if kind == "path":
        if value is None:
            return None
        if not isinstance(value, str) or not value.strip() or "\x00" in value:
            raise ParameterError(f"emg.{name} = {value!r}: expected a file name")
        return value
    if kind == "channels":
        if value is None:
            return None
        if isinstance(value, (list, tuple)) and all(isinstance(c, str) for c in value):
            return tuple(value)
        if isinstance(value, Mapping) and all(isinstance(v, str) for v in value.values()):
            return MappingProxyType(dict(value))  # a copy, read-only
        raise ParameterError(
            f'emg.{name} = {value!r}: expected a list of muscles in channel order or a table muscle = "channel name"'
        )
    raise AssertionError(kind)


@dataclass(frozen=True)
class EmgProcessing:
    """How a recording becomes activations: the settings of a config's ``[emg]`` table and of
    :func:`activations`, each with its unit, range, default and source (the module docstring
    gives the chain).  Every value is checked on construction; an error names the field."""

    channels: object = setting(
        None, kind="channels", source="channel order or names; None: match the channels' names to the muscles"
    )
    kind: str = setting(
        "auto",
        kind="choice",
        choices=KINDS,
        source="raw EMG takes the whole chain, rectified EMG the low-pass and steps 4-5, an envelope "
        "only steps 4-5; auto: guessed from each channel's spectrum and sign (guess_kind)",
    )
    sample_rate_Hz: object = setting(
        None, "Hz", 50.0, 100000.0, kind="optional", source="the recording's rate, for files that do not carry one"
    )
    bandpass_Hz: tuple = setting(
        (30.0, 1000.0),
        "Hz",
        0.1,
        50000.0,
        kind="band",
        source="the band of intramuscular hooked-wire EMG (upper edge capped at 0.45 fs)",
    )
    envelope_lowpass_Hz: float = setting(
        10.0, "Hz", 0.5, 200.0, source="posturing happens at 1-10 Hz (Titze & Hunter 2007)"
    )
    normalise: str = setting(
        "max",
        kind="choice",
        choices=("max", "mvc"),
        source="Poletto et al. (2004) normalised each channel to its maximum",
    )
    mvc: dict = setting(
        {},
        "",
        1e-300,
        1e300,
        kind="per_muscle",
        source="maximal voluntary contraction of the envelope, in the file's units",
    )
    mvc_file: object = setting(
        None,
        kind="path",
        source="an MVC trial (an EMG file, read and processed as the recording): each "
        "muscle's MVC is its envelope's maximum there; with normalise = \"mvc\"",
    )
    delay_s: dict = setting({}, "s", -0.5, 0.5, kind="per_muscle", source="electromechanical delay per muscle")
    gain: dict = setting({}, "", 0.0, 10.0, kind="per_muscle", source="gain per muscle")
    hold: dict = setting(
        {"IA": 0.35},
        "",
        0.0,
        1.0,
        kind="per_muscle",
        source="muscles not recorded; IA 0.35 as Titze & Hunter (2007) held it",
    )
    rate_Hz: float = setting(1000.0, "Hz", 100.0, 20000.0, source="rate of the activation table")

    def __post_init__(self):
        for f in fields(self):
            object.__setattr__(self, f.name, check_setting(f, getattr(self, f.name)))

    @classmethod
    def from_table(cls, table: dict) -> "EmgProcessing":
        """From a config's [emg] table: unknown keys are an error that lists the allowed ones."""
        if not isinstance(table, dict):
            raise ParameterError("emg: expected a table [emg]")
        names = [f.name for f in fields(cls)]
        for k in table:
            if k not in names:
                raise ParameterError(f"emg.{k}: unknown key; allowed: {', '.join(sorted(names))}")
        return cls(**table)

    def to_table(self) -> dict:
        """Every setting, as a config's [emg] table records it (None settings left out)."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        return {
            k: list(v) if isinstance(v, tuple) else (dict(v) if isinstance(v, Mapping) else v)
            for k, v in values.items()
            if v is not None
        }


@dataclass
class EmgActivation:
    """Activations 0..1 per muscle on a uniform grid, the envelopes they came from, and a log."""

    t_s: np.ndarray
    activation: dict  # muscle -> array (all five; held muscles constant)
    envelope: dict  # recorded muscle -> normalised envelope (before delay and gain)
    kind: dict  # recorded muscle -> "raw", "rectified" or "envelope"
    held: dict  # muscle -> level, for muscles not recorded
    log: list = field(default_factory=list)
    lung_Pa: np.ndarray | None = None
    #: the log's warnings (its lines that start with "warning:"), for a caller to show or test
    warnings: list = field(default_factory=list)
    #: each recorded muscle's MVC where it is normalised by one (the envelope's units)
    mvc: dict = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])


def envelope(
    x: np.ndarray,
    sr_Hz: float,
    bandpass_Hz=EmgProcessing.bandpass_Hz,
    lowpass_Hz: float = EmgProcessing.envelope_lowpass_Hz,
    kind: str = "raw",
) -> np.ndarray:
    """Band-pass, rectify and low-pass one raw EMG channel (zero phase), floored at 0; with
    ``kind = "rectified"`` (rectified EMG, not smoothed) the low-pass alone."""
    from . import filters

    if kind not in ("raw", "rectified"):
        raise ParameterError(f"envelope: kind = {kind!r}: raw or rectified (an envelope is not filtered again)")
    lo, hi = bandpass_Hz
    hi = min(hi, 0.45 * sr_Hz)
    y = np.asarray(x, dtype=np.float64)
    padlen = min(y.size - 1, 3 * 9)
    with np.errstate(over="ignore", invalid="ignore"):  # values near 1e308 overflow: activations() says so in one line
        if kind == "raw":
            if lo < hi:
                sos = filters.butter_sos(4, [lo, hi], "bandpass", sr_Hz)
                y = filters.sosfiltfilt(sos, y, padlen=padlen)
            y = np.abs(y)
        sos = filters.butter_sos(2, min(lowpass_Hz, 0.45 * sr_Hz), "lowpass", sr_Hz)
        y = filters.sosfiltfilt(sos, y, padlen=padlen)
    return np.maximum(y, 0.0)


def _channel_envelopes(rec: EmgRecording, assigned: dict, muscles, pr: EmgProcessing) -> tuple:
    """({muscle: kind}, {muscle: reason}, [warning lines], {muscle: envelope}) of ``muscles``'
    channels, in order: each of ``pr``'s kind (or guessed: :func:`_guess_kinds`), a raw or
    rectified one through :func:`envelope` with ``pr``'s filters, an envelope as it is."""
    if pr.kind == "auto":
        kinds, reasons, warnings = _guess_kinds(rec, assigned, muscles)
    else:
        kinds, reasons, warnings = {m: pr.kind for m in muscles}, {}, []
    envs = {}
    for m in muscles:
        x, k = rec.data[:, assigned[m]], kinds[m]
        envs[m] = x if k == "envelope" else envelope(x, rec.sr_Hz, pr.bandpass_Hz, pr.envelope_lowpass_Hz, k)
    return kinds, reasons, warnings, envs


#: the kind guess (guess_kind), from each channel's spectrum and sign.  The thresholds were set on
#: the bundled reconstruction's raw channels, their rectified and smoothed versions, the same
#: with an amplifier offset, and synthetic spiky EMG (tests/test_emg_labs.py): raw EMG has
#: 99-100 % of its power above 20 Hz and a tail ratio of 0.8-1.05, rectified EMG 58-99 % and
#: 2.2-5.8, an envelope smoothed at 10 Hz 0-0.1 % and one at 50 Hz 3-5 % (a rectified channel
#: smoothed at 150 Hz: 12-17 %, the unsure band).
KIND_BAND_HZ = 20.0  # above it: the power of EMG itself (an envelope's changes are below 10 Hz)
KIND_SMOOTH = 0.05  # share of power above KIND_BAND_HZ below which a channel is an envelope
KIND_BROAD = 0.30  # share at or above which a channel is EMG, raw or rectified
KIND_NEGATIVE = 0.05  # share of negative samples at or above which broadband EMG is raw
KIND_TAIL_RAW = 1.45  # tail ratio (upper over lower, about the running mean) at or below which: raw
KIND_TAIL_RECTIFIED = 1.70  # at or above which: rectified (floored at 0, its lower tail short)
KIND_WINDOW_S = 0.025  # the running mean and spread of the tail ratio
KIND_MIN_S = 0.2  # shorter channels are guessed by their sign alone, and warned about


@dataclass(frozen=True)
class KindGuess:
    """The guessed kind of a channel (``kind``: raw, rectified or envelope), whether the evidence
    is clear (``sure``), the other kind it may be (``other``; None where sure) and why
    (``reason``, for the log)."""

    kind: str
    sure: bool
    reason: str
    other: str | None = None


def _kind_features(x: np.ndarray, sr_Hz: float, peak: float):
    """(share of the power above KIND_BAND_HZ, share of negative samples, tail ratio) of a
    channel whose largest magnitude is ``peak`` (each stretch is divided by it: scale-free, no
    overflow near 1e308), from at most 32 stretches of about a second (a long recording costs
    no more)."""
    n = x.size
    length = min(1 << int(math.ceil(math.log2(sr_Hz))), 1 << int(math.floor(math.log2(n))))
    count = min(32, n // length)
    starts = np.linspace(0, n - length, count).astype(np.int64) if count > 1 else np.array([0])
    window = np.hanning(length)
    f = np.fft.rfftfreq(length, 1.0 / sr_Hz)
    power = np.zeros(f.size)
    k = max(3, int(round(KIND_WINDOW_S * sr_Hz)))
    z = []
    for s0 in starts:
        seg = x[s0 : s0 + length] / peak
        power += np.abs(np.fft.rfft(window * (seg - seg.mean()))) ** 2
        if seg.size > k:
            c1 = np.concatenate(([0.0], np.cumsum(seg)))
            c2 = np.concatenate(([0.0], np.cumsum(seg * seg)))
            mean = (c1[k:] - c1[:-k]) / k
            spread = np.sqrt(np.maximum((c2[k:] - c2[:-k]) / k - mean * mean, 0.0))
            mid = seg[k // 2 : k // 2 + mean.size]
            ok = spread > 1e-9
            z.append((mid[ok] - mean[ok]) / spread[ok])
    total = power[f >= 1.0].sum()
    broad = float(power[f >= KIND_BAND_HZ].sum() / total) if total > 0 else 0.0
    z = np.concatenate(z) if z else np.zeros(0)
    tail = math.nan
    if z.size >= 100:
        lo, hi = np.quantile(z, [0.005, 0.995])
        tail = float(hi / -lo) if lo < 0 else math.inf
    return broad, float(np.count_nonzero(x < 0)) / n, tail


def guess_kind(x: np.ndarray, sr_Hz: float) -> KindGuess:
    """The kind of one channel (raw, rectified or envelope) from its spectrum and its sign (the
    module docstring; thresholds :data:`KIND_SMOOTH`, :data:`KIND_BROAD`, :data:`KIND_NEGATIVE`,
    :data:`KIND_TAIL_RAW`, :data:`KIND_TAIL_RECTIFIED`).  A channel shorter than
    :data:`KIND_MIN_S` is guessed by its sign alone (raw if it has negative values), not sure."""
    x = np.asarray(x, dtype=np.float64)
    lo, hi = float(np.min(x)), float(np.max(x))
    negative, peak = lo < 0, max(hi, -lo)
    if x.size < 64 or x.size / sr_Hz < KIND_MIN_S or not (math.isfinite(lo) and math.isfinite(hi)) or peak == 0:
        k = "raw" if negative else "envelope"
        return KindGuess(k, False, f"{'it has negative values' if negative else 'non-negative'}; too short "
                                   f"(under {KIND_MIN_S:g} s) to tell by its spectrum", "envelope" if negative else "raw")  # fmt: skip
    with np.errstate(all="ignore"):
        broad, neg, tail = _kind_features(x, sr_Hz, peak)
    pct = f"{broad * 100:.0f}% of its power above {KIND_BAND_HZ:g} Hz"
    if broad < KIND_SMOOTH:
        if neg >= KIND_NEGATIVE:
            return KindGuess("envelope", False, f"smooth ({pct}) but {neg * 100:.0f}% of its values negative", "raw")
        return KindGuess("envelope", True, f"smooth: {pct}")
    if broad < KIND_BROAD:
        return KindGuess("envelope", False, f"fairly smooth ({pct}): an envelope, or rectified EMG smoothed a little",
                         "rectified")  # fmt: skip
    if neg >= KIND_NEGATIVE:
        return KindGuess("raw", True, f"it has negative values; {pct}")
    shown = "no lower tail" if math.isinf(tail) else f"tail ratio {tail:.2f}"
    offset = " (an offset)" if neg == 0 else ""
    if math.isnan(tail):
        return KindGuess("raw" if negative else "rectified", False, f"broadband ({pct}), too few samples to tell "
                                                                    f"raw from rectified", "rectified" if negative else "raw")  # fmt: skip
    if tail >= KIND_TAIL_RECTIFIED:
        return KindGuess("rectified", True, f"broadband ({pct}) and floored at zero ({shown}: its upper tail the "
                                            f"longer)")  # fmt: skip
    if tail <= KIND_TAIL_RAW:
        return KindGuess("raw", True, f"broadband ({pct}) and symmetric about its running mean ({shown}), though "
                                      f"{'it has no negative values' + offset if neg == 0 else 'few values are negative'}")  # fmt: skip
    mid = 0.5 * (KIND_TAIL_RAW + KIND_TAIL_RECTIFIED)
    k = "rectified" if tail > mid else "raw"
    return KindGuess(k, False, f"broadband ({pct}), {shown}: between raw ({KIND_TAIL_RAW:g} or less) and rectified "
                               f"({KIND_TAIL_RECTIFIED:g} or more)", "raw" if k == "rectified" else "rectified")  # fmt: skip


def _guess_kinds(rec: EmgRecording, assigned: dict, muscles) -> tuple:
    """({muscle: kind}, {muscle: reason}, [warning lines]) for ``muscles`` (auto): each guessed
    (:func:`guess_kind`); an unsure channel takes the kind its file's sure channels agree on
    where that is one of its two, else it is warned about in one line that names the setting."""
    guesses = {m: guess_kind(rec.data[:, assigned[m]], rec.sr_Hz) for m in muscles}
    sure = {g.kind for g in guesses.values() if g.sure}
    kinds, reasons, warnings = {}, {}, []
    for m, g in guesses.items():
        kinds[m], reasons[m] = g.kind, g.reason
        if g.sure:
            continue
        if len(sure) == 1 and next(iter(sure)) in (g.kind, g.other):
            kinds[m] = next(iter(sure))
            reasons[m] = f"{g.reason}; taken as the file's other channels are"
            continue
        name = rec.channels[assigned[m]]
        warnings.append(f"warning: {m} <- channel {name!r} of {rec.path}: raw, rectified or envelope? {g.reason}; "
                        f"treated as {g.kind}; if it is {g.other}, set [emg] kind = \"{g.other}\" "
                        f"(or --emg-kind {g.other}; docs/emg.md)")  # fmt: skip
    return kinds, reasons, warnings


def _ignored(rec: EmgRecording, assigned: dict, mapping, lung_channel) -> list:
    """Log lines naming every channel of ``rec`` that drives no muscle (nor the lung pressure)."""
    used = set(assigned.values())
    lung = lung_channel.lower() if lung_channel is not None else None
    out = []
    for j, name in enumerate(rec.channels):
        if j in used or name.lower() == lung:
            continue
        if mapping is None:
            why = (
                "its name names no muscle (CT, TA, LCA, PCA, IA or their anatomical names); map it with "
                "[emg] channels or --channels"
            )
        elif isinstance(mapping, Mapping):
            why = "not named in [emg] channels"
        elif j < len(mapping):
            why = "skipped by [emg] channels (-)"
        else:
            why = "beyond the muscles [emg] channels lists"
        out.append(f"channel {name!r}: ignored ({why})")
    return out


def mvc_levels(path, processing: EmgProcessing | None = None) -> tuple:
    """({muscle: MVC}, log lines) of an MVC trial file: read as a recording is (its channels
    assigned by ``processing``'s channels, its rate if the file gives none), each channel
    processed by the same chain as the recording's (its kind guessed, or ``processing``'s kind),
    each muscle's MVC the maximum of its envelope."""
    from .formats import read

    pr = processing or EmgProcessing()
    rec = read(path, sample_rate_Hz=pr.sample_rate_Hz)
    assigned = assign_channels(rec, pr.channels)
    order = [m for m, _ in sorted(assigned.items(), key=lambda kv: kv[1])]
    for m in order:
        x = rec.data[:, assigned[m]]
        if x.max() == x.min():
            raise ParameterError(f"{rec.path}: MVC trial: channel {rec.channels[assigned[m]]!r} ({m}) is constant "
                                 f"({x[0]!r}): no EMG in it")  # fmt: skip
    kinds, reasons, warnings, envs = _channel_envelopes(rec, assigned, order, pr)
    out = {}
    log = [f"{rec.path}: the MVC trial, {rec.data.shape[1]} channels at {rec.sr_Hz:g} Hz, {rec.duration_s:.3f} s"]
    log += [f"{rec.path}: {note}" for note in rec.notes]
    for m in order:
        top = float(np.max(envs[m]))
        name = rec.channels[assigned[m]]
        if not (math.isfinite(top) and top > 0):
            raise ParameterError(
                f"{rec.path}: MVC trial: channel {name!r} ({m}) has no activity (envelope maximum {top:g})"
            )
        out[m] = top
        why = f" (guessed: {reasons[m]})" if m in reasons else ""
        log.append(f"{m}: MVC {top:.6g} from channel {name!r} of the MVC trial: its envelope's maximum, treated as "
                   f"{kinds[m]}{why}")  # fmt: skip
    log += warnings
    return out, log


def activations(rec: EmgRecording, processing: EmgProcessing | None = None, *, mapping=None,
                lung_channel: str | None = None, max_rows: int | None = MAX_ACTIVATION_ROWS,
                **settings) -> EmgActivation:  # fmt: skip
    """Activations of the five muscles from a recording (see the module docstring), processed as
    ``processing`` says (an :class:`EmgProcessing`; default its defaults), or as the settings
    given by name (``kind="raw"``, ``hold={"IA": 0.35}``, ...; ``mapping`` is ``channels``).

    A recording whose activation table (its duration at the table rate) would have more than
    ``max_rows`` rows (default :data:`MAX_ACTIVATION_ROWS`; None: no limit) is refused before
    the table is made."""
    if processing is None:
        if mapping is not None:
            settings["channels"] = mapping
        # a setting given as None means its default (as before EmgProcessing existed)
        processing = EmgProcessing(**{k: v for k, v in settings.items() if v is not None})
    elif settings or mapping is not None:
        raise ParameterError("activations: give an EmgProcessing or settings by name, not both")
    pr = processing
    mapping, kind, normalise, rate_Hz = pr.channels, pr.kind, pr.normalise, pr.rate_Hz
    mvc, delay_s, gain, hold = dict(pr.mvc), pr.delay_s, pr.gain, pr.hold
    assigned = assign_channels(rec, mapping)
    mvc_log = []
    if pr.mvc_file is not None:
        if normalise != "mvc":
            raise ParameterError(f"emg.mvc_file = {pr.mvc_file!r} is given but emg.normalise = \"{normalise}\"; set "
                                 f"normalise = \"mvc\" to normalise by the MVC trial")  # fmt: skip
        levels, mvc_log = mvc_levels(pr.mvc_file, pr)
        both = sorted(set(levels) & set(mvc) & set(assigned))
        if both:
            raise ParameterError(f"emg.mvc.{both[0]} = {mvc[both[0]]:g} and emg.mvc_file ({pr.mvc_file}) both give "
                                 f"{both[0]}'s MVC; give one")  # fmt: skip
        mvc.update({m: v for m, v in levels.items() if m not in mvc})
    if normalise == "mvc":
        missing = sorted(set(assigned) - set(mvc))
        if missing:
            where = f" (its MVC trial {pr.mvc_file} has no channel for it)" if pr.mvc_file is not None else ""
            raise ParameterError(f"{rec.path}: normalise = mvc but no MVC given for {', '.join(missing)}{where}")
    not_recorded = [m for m in MUSCLES if m not in assigned]
    lacking = [m for m in not_recorded if m not in hold]
    if lacking:
        raise ParameterError(
            f"{rec.path}: no channel for {', '.join(lacking)} and no level to hold it at "
            f"(give [emg] hold = {{{lacking[0]} = 0.35}} or map a channel)"
        )
    n_out = max(2, int(np.floor(rec.duration_s * rate_Hz)) + 1)
    # before a row is allocated (issue 35: 2.2 MB of EMG at 50 Hz took 2.9 GB)
    if max_rows is not None and n_out > max_rows:
        raise ParameterError(
            f"{rec.path}: too long for its activation table: {rec.duration_s:.6g} s at emg.rate_Hz = {rate_Hz:g} Hz "
            f"is {n_out} rows, over the limit of {max_rows} (MAX_ACTIVATION_ROWS: the longest run, "
            f"{MAX_RUN_S:g} s, at 1 kHz); split the recording into pieces of at most {(max_rows - 1) / rate_Hz:g} s"
            f"{' or lower emg.rate_Hz' if rate_Hz > 1000 else ''}"
        )
    log = [f"{rec.path}: {rec.data.shape[1]} channels at {rec.sr_Hz:g} Hz, {rec.duration_s:.3f} s"]
    log += [f"{rec.path}: {note}" for note in rec.notes]
    log += _ignored(rec, assigned, mapping, lung_channel)
    log += mvc_log
    t_in = rec.t_s
    t_out = rec.t0_s + np.arange(n_out) / rate_Hz
    env_out, act_out = {}, {}
    order = sorted(assigned.items(), key=lambda kv: kv[1])
    constant = [m for m, j in order if rec.data[:, j].max() == rec.data[:, j].min()]  # (np.ptp overflows near 1e308)
    # the raw channels' envelopes first, up to the first constant channel, where the loop below
    # stops as it did channel by channel: the same first error
    names = [m for m, _ in order]
    upto = names[: names.index(constant[0])] if constant else names
    kinds, reasons, warnings, filtered = _channel_envelopes(rec, assigned, upto, pr)
    for m, j in order:
        x = rec.data[:, j]
        name = rec.channels[j]
        if m in constant:
            raise ParameterError(f"{rec.path}: channel {name!r} ({m}) is constant ({x[0]!r}): no EMG in it")
        k = kinds[m]
        env = filtered[m]
        if not np.isfinite(env).all():
            peak = float(np.max(np.abs(x)))
            raise ParameterError(f"{rec.path}: channel {name!r} ({m}): its values (up to {peak:.3g} in magnitude) overflow "
                                 f"the EMG processing (float64 filters); scale the channel down (e.g. volts to microvolts)")  # fmt: skip
        if normalise == "mvc":
            scale = mvc[m]
        else:
            scale = float(env.max())
            if scale <= 0:
                raise ParameterError(f"{rec.path}: channel {name!r} ({m}) has no activity (envelope maximum 0)")
        with np.errstate(over="ignore"):
            env = env / scale
        if not np.isfinite(env).all():
            peak = float(np.max(np.abs(x)))
            raise ParameterError(f"{rec.path}: channel {name!r} ({m}): its envelope over emg.mvc.{m} = {scale:g} overflows "
                                 f"(values up to {peak:.3g}); give the MVC in the file's units")  # fmt: skip
        env_out[m] = np.interp(t_out, t_in, env)
        a = np.interp(t_out - delay_s.get(m, 0.0), t_in, env) * gain.get(m, 1.0)
        over = a > 1.0
        if over.any():
            log.append(
                f"{m}: activation above 1 for {over.mean() * 100:.1f}% of the time (max {a.max():.2f}); clipped to 1"
            )
        act_out[m] = np.clip(a, 0.0, 1.0)
        log.append(
            f"{m} <- channel {name!r}: treated as {k}{' (guessed: ' + reasons[m] + ')' if kind == 'auto' else ''}"
            f", normalised by {'its maximum' if normalise == 'max' else 'MVC'}"
            f"{', delay %.3f s' % delay_s[m] if m in delay_s else ''}{', gain %.2f' % gain[m] if m in gain else ''}"
        )
        if normalise == "max":
            near = float(np.count_nonzero(act_out[m] >= NEAR_MAX)) / rate_Hz
            if near >= NEAR_MAX_S:
                warnings.append(f"warning: {m} <- channel {name!r}: normalised to its own maximum, its activation is at "
                                f"or above {NEAR_MAX:g} for {near:.3f} s in all (at most {NEAR_MAX_S:g} s expected): near "
                                f"full force, which speech seldom takes; give an MVC trial ([emg] normalise = \"mvc\", "
                                f"mvc_file = ...) or a gain below 1 ([emg] gain = {{{m} = ...}}; docs/emg.md)")  # fmt: skip
    held = {m: hold[m] for m in not_recorded}
    for m in not_recorded:
        act_out[m] = np.full(n_out, hold[m])
        log.append(f"{m}: not recorded, held at {hold[m]:g}")
    lung = None
    if lung_channel is not None:
        lower = [c.lower() for c in rec.channels]
        if lung_channel.lower() not in lower:
            raise ParameterError(
                f"{rec.path}: lung pressure channel {lung_channel!r} is not in the file {shown_channels(rec.channels)}"
            )
        lung = np.interp(t_out, t_in, rec.data[:, lower.index(lung_channel.lower())])
        if np.any(lung < 0) or np.any(lung > 20000):
            raise ParameterError(f"{rec.path}: lung pressure channel {lung_channel!r} leaves the range [0, 20000] Pa")
        log.append(f"lung pressure <- channel {lung_channel!r} (Pa)")
    log += warnings
    used_mvc = {m: float(mvc[m]) for m in assigned} if normalise == "mvc" else {}
    return EmgActivation(t_out, {m: act_out[m] for m in MUSCLES}, env_out, kinds, held, log, lung, warnings, used_mvc)
