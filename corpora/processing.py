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

A channel with negative values is raw EMG and takes the whole chain; a non-negative one is
taken as an envelope already and is only normalised (steps 4-5).  ``kind`` overrides the guess.
Zero-phase filtering can ring a little below zero: the envelope is floored at 0 and this is not
counted as clipping.  Activations above 1 after gain or MVC normalisation are clipped to 1 and
the log says by how much.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .emg import MUSCLES, EmgRecording, assign_channels
from .errors import ParameterError

DEFAULTS = {
    "kind": "auto",
    "bandpass_Hz": (30.0, 1000.0),
    "envelope_lowpass_Hz": 10.0,
    "normalise": "max",
    "mvc": {},
    "delay_s": {},
    "gain": {},
    "hold": {"IA": 0.35},
    "rate_Hz": 1000.0,
}


@dataclass
class EmgActivation:
    """Activations 0..1 per muscle on a uniform grid, the envelopes they came from, and a log."""

    t_s: np.ndarray
    activation: dict  # muscle -> array (all five; held muscles constant)
    envelope: dict  # recorded muscle -> normalised envelope (before delay and gain)
    kind: dict  # recorded muscle -> "raw" or "envelope"
    held: dict  # muscle -> level, for muscles not recorded
    log: list = field(default_factory=list)
    lung_Pa: np.ndarray | None = None

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])


def _per_muscle(value, name, lo, hi, unit):
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ParameterError(f"emg.{name}: expected a table of muscle = value")
    out = {}
    for k, v in value.items():
        m = str(k).upper()
        if m not in MUSCLES:
            raise ParameterError(f"emg.{name}.{k}: unknown muscle; muscles are {', '.join(MUSCLES)}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or not lo <= v <= hi:
            raise ParameterError(f"emg.{name}.{m} = {v!r} {unit} is outside the allowed range [{lo:g}, {hi:g}] {unit}".replace("  ", " "))
        out[m] = float(v)
    return out


def envelope(x: np.ndarray, sr_Hz: float, bandpass_Hz=(30.0, 1000.0), lowpass_Hz: float = 10.0) -> np.ndarray:
    """Band-pass, rectify and low-pass one raw EMG channel (zero phase), floored at 0."""
    from . import filters

    lo, hi = bandpass_Hz
    hi = min(hi, 0.45 * sr_Hz)
    y = np.asarray(x, dtype=np.float64)
    padlen = min(y.size - 1, 3 * 9)
    if lo < hi:
        sos = filters.butter_sos(4, [lo, hi], "bandpass", sr_Hz)
        y = filters.sosfiltfilt(sos, y, padlen=padlen)
    y = np.abs(y)
    lp = min(lowpass_Hz, 0.45 * sr_Hz)
    sos = filters.butter_sos(2, lp, "lowpass", sr_Hz)
    y = filters.sosfiltfilt(sos, y, padlen=padlen)
    return np.maximum(y, 0.0)


def activations(rec: EmgRecording, *, mapping=None, kind: str = "auto", bandpass_Hz=(30.0, 1000.0),
                envelope_lowpass_Hz: float = 10.0, normalise: str = "max", mvc=None, delay_s=None, gain=None,
                hold=None, rate_Hz: float = 1000.0, lung_channel: str | None = None) -> EmgActivation:
    """Activations of the five muscles from a recording (see the module docstring)."""
    if kind not in ("auto", "raw", "envelope"):
        raise ParameterError(f"emg kind {kind!r}: choose raw, envelope or auto")
    if normalise not in ("max", "mvc"):
        raise ParameterError(f"emg.normalise = {normalise!r}: choose max or mvc")
    lo, hi = bandpass_Hz
    if not (0 < lo < hi):
        raise ParameterError(f"emg.bandpass_Hz = {list(bandpass_Hz)!r}: need 0 < low < high Hz")
    if not 0.5 <= envelope_lowpass_Hz <= 200:
        raise ParameterError(f"emg.envelope_lowpass_Hz = {envelope_lowpass_Hz!r} Hz is outside the allowed range [0.5, 200] Hz")
    if not 100 <= rate_Hz <= 20000:
        raise ParameterError(f"emg.rate_Hz = {rate_Hz!r} Hz is outside the allowed range [100, 20000] Hz")
    mvc = _per_muscle(mvc, "mvc", 1e-300, np.inf, "")
    delay_s = _per_muscle(delay_s, "delay_s", -0.5, 0.5, "s")
    gain = _per_muscle(gain, "gain", 0.0, 10.0, "")
    hold = _per_muscle(DEFAULTS["hold"] if hold is None else hold, "hold", 0.0, 1.0, "")
    assigned = assign_channels(rec, mapping)
    if normalise == "mvc":
        missing = sorted(set(assigned) - set(mvc))
        if missing:
            raise ParameterError(f"{rec.path}: normalise = mvc but no MVC given for {', '.join(missing)}")
    not_recorded = [m for m in MUSCLES if m not in assigned]
    lacking = [m for m in not_recorded if m not in hold]
    if lacking:
        raise ParameterError(
            f"{rec.path}: no channel for {', '.join(lacking)} and no level to hold it at "
            f"(give [emg] hold = {{{lacking[0]} = 0.35}} or map a channel)"
        )
    log = [f"{rec.path}: {rec.data.shape[1]} channels at {rec.sr_Hz:g} Hz, {rec.duration_s:.3f} s"]
    t_in = rec.t_s
    n_out = max(2, int(np.floor(rec.duration_s * rate_Hz)) + 1)
    t_out = rec.t0_s + np.arange(n_out) / rate_Hz
    env_out, act_out, kinds = {}, {}, {}
    for m, j in sorted(assigned.items(), key=lambda kv: kv[1]):
        x = rec.data[:, j]
        name = rec.channels[j]
        if np.ptp(x) == 0:
            raise ParameterError(f"{rec.path}: channel {name!r} ({m}) is constant ({x[0]!r}): no EMG in it")
        k = kind if kind != "auto" else ("raw" if np.any(x < 0) else "envelope")
        kinds[m] = k
        env = envelope(x, rec.sr_Hz, bandpass_Hz, envelope_lowpass_Hz) if k == "raw" else np.asarray(x, dtype=np.float64)
        if normalise == "mvc":
            scale = mvc[m]
        else:
            scale = float(env.max())
            if scale <= 0:
                raise ParameterError(f"{rec.path}: channel {name!r} ({m}) has no activity (envelope maximum 0)")
        env = env / scale
        env_out[m] = np.interp(t_out, t_in, env)
        a = np.interp(t_out - delay_s.get(m, 0.0), t_in, env) * gain.get(m, 1.0)
        over = a > 1.0
        if over.any():
            log.append(f"{m}: activation above 1 for {over.mean() * 100:.1f}% of the time (max {a.max():.2f}); clipped to 1")
        act_out[m] = np.clip(a, 0.0, 1.0)
        log.append(
            f"{m} <- channel {name!r}: treated as {k}{' (guessed: it has negative values)' if kind == 'auto' and k == 'raw' else ' (guessed: non-negative)' if kind == 'auto' else ''}"
            f", normalised by {'its maximum' if normalise == 'max' else 'MVC'}"
            f"{', delay %.3f s' % delay_s[m] if m in delay_s else ''}{', gain %.2f' % gain[m] if m in gain else ''}"
        )
    held = {}
    for m in not_recorded:
        act_out[m] = np.full(n_out, hold[m])
        held[m] = hold[m]
        log.append(f"{m}: not recorded, held at {hold[m]:g}")
    lung = None
    if lung_channel is not None:
        lower = [c.lower() for c in rec.channels]
        if lung_channel.lower() not in lower:
            raise ParameterError(f"{rec.path}: lung pressure channel {lung_channel!r} is not in the file {list(rec.channels)}")
        lung = np.interp(t_out, t_in, rec.data[:, lower.index(lung_channel.lower())])
        if np.any(lung < 0) or np.any(lung > 20000):
            raise ParameterError(f"{rec.path}: lung pressure channel {lung_channel!r} leaves the range [0, 20000] Pa")
        log.append(f"lung pressure <- channel {lung_channel!r} (Pa)")
    return EmgActivation(t_out, {m: act_out[m] for m in MUSCLES}, env_out, kinds, held, log, lung)
