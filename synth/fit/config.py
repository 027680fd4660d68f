"""FIT.toml: what ``synth fit`` fits and how it weighs the measures.

Every key is optional::

    description = "..."
    config = "run.toml"        # the base run's configuration (a path beside FIT.toml), or "bundled";
                               # default: the bundled configuration if the EMG is the bundled EMG,
                               # otherwise the defaults
    channels = "PCA,CT,TA,LCA" # the EMG's channel order, as synth run --channels
    span_s = [0.90, 1.45]      # a recorded TARGET's stretch to fit (default: all of it)
    pitch_range_Hz = [75, 600] # Praat's pitch floor and ceiling, for the target and every simulation
                               # alike (default: compare's, 60-600 Hz)
    parameters = ["lungs.scale", "shift_s.PCA", "gain.TA"]   # factors of the sweep's language
    seed = 1
    max_evaluations = 300
    population = 0             # CMA-ES population; 0: its default, 4 + 3 ln(n)
    sigma0 = 0.2               # CMA-ES initial step on the [0, 1] scale of each parameter's bounds
    tolerance = 0.002          # stop once the search's steps are below this on that scale

    [bounds]                   # per parameter [low, high]; defaults: DEFAULT_BOUNDS below
    "shift_s.PCA" = [-0.08, 0.08]

    [start]                    # per parameter; default: its value in the base configuration
    "gain.TA" = 1.0

    [weights]                  # the objective's terms (synth.fit.objective); 0 leaves one out
    timing = 1.0
    f0 = 1.0
    intensity = 1.0
    level = 1.0
    voicing = 1.0
    spectrum = 0.5

    [score]                    # the parametric laryngeal score of a fit without EMG (synth.fit.score)
    transition_s = 0.05
    IA = 0.5

The parameters are the factors of ``synth sweep`` (synth.sweep.experiments; checked by
synth.scenario.core.check_factor and applied by synth.scenario.core.apply_factors), so a fitted
value means what the same factor means in an experiment file.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..exceptions import InputError

TOP_KEYS = ("description", "config", "channels", "span_s", "parameters", "seed", "max_evaluations", "population",
            "sigma0", "tolerance", "bounds", "start", "weights", "score", "pitch_range_Hz")  # fmt: skip
WEIGHTS = {"timing": 1.0, "f0": 1.0, "intensity": 1.0, "level": 1.0, "voicing": 1.0, "spectrum": 0.5}
DEFAULTS = {"seed": 1, "max_evaluations": 300, "population": 0, "sigma0": 0.2, "tolerance": 0.002}
SCORE_DEFAULTS = {"transition_s": 0.05, "IA": 0.5}
#: the pitch floor and ceiling that FIT.toml's pitch_range_Hz may give (Hz)
PITCH_LIMITS_HZ = (30.0, 1500.0)
#: the EMG fit's default parameters: the lung pressure's level and ramp (its slope), the unrecorded
#: IA's hold level, and
#: each recorded muscle's delay and gain (added per recorded muscle, see :func:`default_parameters`)
DEFAULT_EMG_PARAMETERS = ("lungs.scale", "lungs.tilt_Pa_per_s", "hold.IA")


def default_parameters(recorded_muscles) -> list:
    """The default parameters of a fit with EMG whose recording has ``recorded_muscles``."""
    return [*DEFAULT_EMG_PARAMETERS, *(f"{kind}.{m}" for m in recorded_muscles for kind in ("shift_s", "gain"))]


#: the default [low, high] of a parameter from its start value s, by its name, else by its first
#: part ("gain." for gain.TA); lungs.tilt_Pa_per_s: the base ramp's slope changed by up to 300 Pa/s
#: either way
DEFAULT_BOUNDS = {"lungs.scale": lambda s: (0.5, 1.5), "lungs.pressure_Pa": lambda s: (200.0, 3000.0),
                  "lungs.tilt_Pa_per_s": lambda s: (s - 300.0, s + 300.0), "lungs.onset_s": lambda s: (0.005, 0.2),
                  "articulation.shift_s": lambda s: (s - 0.1, s + 0.1), "shift_s.": lambda s: (s - 0.08, s + 0.08),
                  "gain.": lambda s: (0.3 * s, min(10.0, 1.7 * s)), "hold.": lambda s: (0.0, 1.0),
                  "glottis.": lambda s: (0.7 * s, 1.3 * s) if s > 0 else None,
                  "tract.": lambda s: (0.7 * s, 1.3 * s) if s > 0 else None}  # fmt: skip
#: the start value of a parameter that does not come from the base configuration (lungs.tilt_Pa_per_s:
#: a trend added to the base schedule, none at the start)
FIXED_STARTS = {"lungs.scale": 1.0, "lungs.tilt_Pa_per_s": 0.0, "articulation.shift_s": 0.0}


def default_bounds(name: str, start: float) -> tuple | None:
    """The default [low, high] of parameter ``name`` around its ``start``, or None (give [bounds])."""
    head, dot, _ = name.partition(".")
    rule = DEFAULT_BOUNDS.get(name) or DEFAULT_BOUNDS.get(head + dot)
    return rule(start) if rule else None


def start_value(name: str, cfg: dict, *, emg: bool) -> float | None:
    """The value of factor ``name`` in the resolved base configuration ``cfg`` (None: unknown)."""
    head, _, tail = name.partition(".")
    if name in FIXED_STARTS:
        return FIXED_STARTS[name]
    if name == "lungs.onset_s":
        return float(cfg["lungs"]["onset_s"])
    if name == "lungs.pressure_Pa":
        p = cfg["lungs"]["pressure_Pa"]
        return float(p) if not isinstance(p, list) else None
    if head in ("shift_s", "gain", "hold") and emg:
        m = tail.upper()
        table = cfg["emg"][{"shift_s": "delay_s", "gain": "gain", "hold": "hold"}[head]]
        return float(table.get(m, {"shift_s": 0.0, "gain": 1.0, "hold": 0.0}[head]))
    if head == "hold":
        v = cfg["activation"].get(tail.upper(), 0.0)
        return float(v) if isinstance(v, (int, float)) else None
    if head == "glottis":
        import dataclasses

        import glottis

        if tail in cfg["glottis"]:
            return float(cfg["glottis"][tail])
        names = {f.name: f for f in dataclasses.fields(glottis.BodyCoverParams)}
        return float(getattr(glottis.BodyCoverParams(), tail)) if tail in names else None
    if head == "tract":
        import tract

        v = cfg["tract"].get(tail, getattr(tract.TractParams(), tail, None))
        return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None
    return None


def _real(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _finite_pair(v) -> bool:
    """[a, b] of finite numbers."""
    return isinstance(v, list) and len(v) == 2 and all(_real(x) and math.isfinite(x) for x in v)


def _number(raw, key, path, lo, hi, *, integer=False):
    v = raw.get(key, DEFAULTS[key])
    ok = isinstance(v, int) if integer else isinstance(v, (int, float))
    if isinstance(v, bool) or not ok or not (lo <= v <= hi) or (not integer and not math.isfinite(v)):
        kind = "a whole number" if integer else "a number"
        raise InputError(f"{path}: {key} = {v!r}: {kind} in [{lo:g}, {hi:g}]")
    return v


def load(path) -> dict:
    """FIT.toml read and checked (every error names the file and the key); ``path`` None: the
    defaults.  The parameters themselves are checked against the base run by :func:`resolve`."""
    from ..scenario.config import read_toml

    if path is None:
        raw, here, origin = {}, Path.cwd(), "FIT.toml (defaults)"
    else:
        path = Path(path)
        raw, here, origin = read_toml(path, "fit configuration"), path.resolve().parent, str(path)
    for k in raw:
        if k not in TOP_KEYS:
            raise InputError(f"{origin}: {k}: unknown key; allowed: {', '.join(sorted(TOP_KEYS))}")
    fit = {"origin": origin, "description": str(raw.get("description", ""))}
    fit["seed"] = _number(raw, "seed", origin, 0, 2**31 - 1, integer=True)
    fit["max_evaluations"] = _number(raw, "max_evaluations", origin, 2, 100000, integer=True)
    fit["population"] = _number(raw, "population", origin, 0, 1000, integer=True)
    if fit["population"] == 1:
        raise InputError(f"{origin}: population = 1: need at least 2 (or 0 for the CMA-ES default)")
    fit["sigma0"] = _number(raw, "sigma0", origin, 1e-4, 1.0)
    fit["tolerance"] = _number(raw, "tolerance", origin, 1e-9, 0.5)
    cfg = raw.get("config")
    if cfg is not None:
        if not isinstance(cfg, str):
            raise InputError(f"{origin}: config = {cfg!r}: a path to a run configuration, or \"bundled\"")
        if cfg != "bundled":
            cfg = str((here / cfg).resolve())
            if not Path(cfg).exists():
                raise InputError(f"{origin}: config: {cfg} does not exist")
    fit["config"] = cfg
    ch = raw.get("channels")
    if ch is not None and not isinstance(ch, str):
        raise InputError(f"{origin}: channels = {ch!r}: muscles in channel order, e.g. \"PCA,CT,TA,LCA\"")
    fit["channels"] = ch
    span = raw.get("span_s")
    if span is not None and not (_finite_pair(span) and 0 <= span[0] < span[1]):
        raise InputError(f"{origin}: span_s = {span!r}: give [start, end] in s, 0 <= start < end")
    fit["span_s"] = None if span is None else [float(span[0]), float(span[1])]
    pr = raw.get("pitch_range_Hz")
    if pr is not None and not (_finite_pair(pr) and PITCH_LIMITS_HZ[0] <= pr[0]
                               and 2 * pr[0] <= pr[1] <= PITCH_LIMITS_HZ[1]):
        raise InputError(f"{origin}: pitch_range_Hz = {pr!r}: give [floor, ceiling] in Hz, "
                         f"{PITCH_LIMITS_HZ[0]:g} <= floor, ceiling >= 2 x floor, ceiling <= {PITCH_LIMITS_HZ[1]:g}")
    fit["pitch_range_Hz"] = None if pr is None else [float(pr[0]), float(pr[1])]
    params = raw.get("parameters")
    if params is not None:
        if not isinstance(params, list) or not all(isinstance(p, str) for p in params):
            raise InputError(f"{origin}: parameters = {params!r}: a list of factor names, e.g. [\"lungs.scale\"]")
        if len(set(params)) != len(params):
            raise InputError(f"{origin}: parameters: a parameter is named twice")
        from ..scenario.core import check_factor

        for p in params:
            try:
                check_factor(p)
            except InputError as exc:
                raise InputError(f"{origin}: parameters: {str(exc).replace('factors.', '', 1)}") from None
    fit["parameters"] = params
    for sec in ("bounds", "start", "weights", "score"):
        if not isinstance(raw.get(sec, {}), dict):
            raise InputError(f"{origin}: {sec}: expected a table [{sec}]")
    bounds = {}
    for k, v in raw.get("bounds", {}).items():
        if not (_finite_pair(v) and v[0] < v[1]):
            raise InputError(f"{origin}: bounds.{k} = {v!r}: give [low, high] with low < high")
        bounds[k] = (float(v[0]), float(v[1]))
    start = {}
    for k, v in raw.get("start", {}).items():
        if not (_real(v) and math.isfinite(v)):
            raise InputError(f"{origin}: start.{k} = {v!r}: a number")
        start[k] = float(v)
    weights = dict(WEIGHTS)
    for k, v in raw.get("weights", {}).items():
        if k not in WEIGHTS:
            raise InputError(f"{origin}: weights.{k}: unknown term; allowed: {', '.join(WEIGHTS)}")
        if not (_real(v) and 0 <= v <= 1e6):
            raise InputError(f"{origin}: weights.{k} = {v!r}: a number in [0, 1e6]")
        weights[k] = float(v)
    if not any(weights.values()):
        raise InputError(f"{origin}: weights: every weight is 0; the objective would be empty")
    score = dict(SCORE_DEFAULTS)
    for k, v in raw.get("score", {}).items():
        if k not in SCORE_DEFAULTS:
            raise InputError(f"{origin}: score.{k}: unknown key; allowed: {', '.join(SCORE_DEFAULTS)}")
        lo, hi = (0.005, 0.3) if k == "transition_s" else (0.0, 1.0)
        if not (_real(v) and lo <= v <= hi):
            raise InputError(f"{origin}: score.{k} = {v!r}: a number in [{lo:g}, {hi:g}]")
        score[k] = float(v)
    fit.update(bounds=bounds, start=start, weights=weights, score=score)
    return fit


def resolve_parameters(fit: dict, names: list, cfg: dict, *, emg: bool, extra: dict | None = None) -> list:
    """[{name, start, low, high}] for the factor ``names`` (start from [start] or the base
    configuration ``cfg``, bounds from [bounds] or :func:`default_bounds`), then the ``extra``
    parameters {name: (start, low, high)} (the score's).  Errors name FIT.toml and the key."""
    origin = fit["origin"]
    known = set(names) | set(extra or {})
    for sec in ("bounds", "start"):
        for k in fit[sec]:
            if k not in known:
                raise InputError(f"{origin}: {sec}.{k}: not a fitted parameter; fitted: {', '.join(sorted(known))}")
    out = []
    for n in names:
        if n.startswith(("shift_s.", "gain.")) and not emg:
            raise InputError(f"{origin}: parameters: {n}: time shifts and gains need an EMG (--emg)")
        s = fit["start"].get(n, start_value(n, cfg, emg=emg))
        if s is None:
            raise InputError(f"{origin}: start.{n}: give the starting value (the base configuration has none)")
        b = fit["bounds"].get(n) or default_bounds(n, s)
        if b is None or not b[0] < b[1]:
            raise InputError(f"{origin}: bounds.{n}: give [low, high] (no default for this parameter)")
        if not b[0] <= s <= b[1]:
            raise InputError(f"{origin}: start.{n} = {s!r}: outside its bounds [{b[0]:g}, {b[1]:g}]")
        out.append({"name": n, "start": float(s), "low": float(b[0]), "high": float(b[1])})
    for n, (s, lo, hi) in (extra or {}).items():
        s = fit["start"].get(n, s)
        lo, hi = fit["bounds"].get(n, (lo, hi))
        if not lo <= s <= hi:
            raise InputError(f"{origin}: start.{n} = {s!r}: outside its bounds [{lo:g}, {hi:g}]")
        out.append({"name": n, "start": float(s), "low": float(lo), "high": float(hi)})
    return out
