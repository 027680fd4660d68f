"""Run configuration: parsing and validation of the TOML file of ``synth run``.

Every unknown key, wrong type or out-of-range value is an :class:`InputError` that names the key
(with its section) and, for a file, the file.  The resolved configuration (every default filled
in) is what ``run.json`` records, so a run can be repeated exactly.

::

    duration_s = 0.5                 # (0, 3600] s
    sample_rate_Hz = 44100           # [8000, 192000]
    seed = 1                         # aspiration-noise generator
    vowel = "i"                      # area-function preset (tract.available())

    [lungs]
    pressure_Pa = 800                # constant, or breakpoints [[t_s, Pa], ...]
    onset_s = 0.01                   # raised-cosine onset of the lung pressure (0 = none)

    [activation]                     # 0..1 each, constant or [[t_s, level], ...]
    CT = 0.1                         # the default: MODAL_ACTIVATION, the modal posture
    TA = 0.25
    LCA = 0.2
    PCA = 0.0
    IA = 0.43

    [posture]                        # optional
    parameter_set = "titze_hunter_2007"
    dt_s = 2.5e-4                    # RK4 step of the posture model (4 kHz: posture.DEFAULT_DT_S)
    start = "cadaveric"              # or "settled": start at equilibrium under the t = 0 activation
    hold_xi02_m = 0.5e-3             # optional: hold the vocal-process half-gap xi02 at this value
                                     # (the rest of the posture follows the activations), e.g. for
                                     # phonation-threshold experiments

    [glottis]                        # optional: any glottis.BodyCoverParams field, or
    # model = "NAME"                 # a registered vocal-fold model (synth.engine.folds; absent:
                                     # the body cover) and its Params' fields
    [tract]                          # optional: any tract.TractParams field, plus subglottal = "..."

    [emg]                            # with an EMG file: any corpora.EmgProcessing field (channels,
    hold = { IA = 0.35 }             # kind, sample_rate_Hz, bandpass_Hz, envelope_lowpass_Hz,
    gain = { CT = 0.35 }             # normalise, mvc, mvc_file, delay_s, gain, hold, rate_Hz), each
                                     # with its unit, range and default there (docs/emg.md)
    # normalise = "mvc"              # by an MVC trial, processed by the same chain:
    # mvc_file = "mvc_trial.csv"     # a name relative to this file's folder
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from pathlib import Path

import corpora
import corpora.files
import glottis
import posture
import tract
import tract.area

from ..exceptions import InputError, shown

MUSCLES = posture.MUSCLES
TOP_KEYS = {"duration_s", "sample_rate_Hz", "seed", "vowel", "lungs", "activation", "posture", "glottis", "tract",
            "emg", "constriction", "articulation"}  # fmt: skip
CONSTRICTION_KEYS = ("place", "location_m", "closing_s", "release_s", "area_m2", "extent_m", "time_constant_s",
                     "release_rate_m2_s")
MAX_DURATION_S = 3600.0
#: the largest configuration (TOML) file read, bytes: a hand-written or studio-recorded
#: configuration is kilobytes; 8 MB holds about 600 000 breakpoints (tomllib: about 5 s and
#: 150 MB to parse 9 MB)
MAX_CONFIG_BYTES = 8_000_000
#: the deepest nesting of tables and arrays a configuration may have (its own is at most 4:
#: [emg] gain = {CT = ...}, vowel = [[t_s, "i"], ...])
MAX_DEPTH = 16

DEFAULTS = {
    "duration_s": 0.5,
    "sample_rate_Hz": 44100,
    "seed": 1,
    "vowel": "i",
    "lungs": {"pressure_Pa": 800.0, "onset_s": 0.01},
    "activation": {"CT": 0.1, "TA": 0.25, "LCA": 0.2, "PCA": 0.0, "IA": 0.43},  # MODAL_ACTIVATION
    "posture": {"parameter_set": posture.DEFAULT_SET, "dt_s": posture.DEFAULT_DT_S, "start": "cadaveric"},
    "glottis": {},
    "tract": {"subglottal": tract.area.DEFAULT_SUBGLOTTAL},
}


def shown_value(value, limit: int = 60) -> str:
    """``repr(value)`` for an error message, shortened (an integer of hundreds of digits, a long
    list): never raises (Python refuses to print integers of more than 4300 digits)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**limit:
        return f"an integer of about {math.floor(math.log10(abs(value))) + 1} digits"
    try:
        r = repr(value)
    except (ValueError, RecursionError):
        return f"a {type(value).__name__}"
    return r if len(r) <= limit else f"{r[:limit - 10]}... ({len(r)} characters)"


def _where(origin, key):
    return f"{origin}: {shown(key)}" if origin else shown(key)


#: integers beyond this magnitude are out of every range without converting them to float
#: (which overflows above 1e308)
_BIG = 2**1023


def _number(value, key, origin, lo, hi, unit="", integer=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{_where(origin, key)} = {shown_value(value)}: expected a number"
                         f"{' (' + unit + ')' if unit else ''}")
    big = isinstance(value, int) and abs(value) > _BIG
    if integer and not big and not float(value).is_integer():
        raise InputError(f"{_where(origin, key)} = {shown_value(value)}: expected a whole number")
    x = (math.inf if value > 0 else -math.inf) if big else float(value)
    # an integer compared exactly (2**63 - 1 is not a float: as one it is 2**63, out of range)
    inside = lo <= value <= hi if isinstance(value, int) and not big else math.isfinite(x) and lo <= x <= hi
    if not inside:
        raise InputError(f"{_where(origin, key)} = {shown_value(value)} {unit} is outside the allowed range "
                         f"[{lo:g}, {hi:g}] {unit}".replace("  ", " ").rstrip())
    return int(value) if integer and isinstance(value, int) else (int(x) if integer else x)


def _breakpoint_list(rows, key, origin, what, parse):
    """Breakpoints [[t_s, x], ...] with increasing times; ``parse(x, where)`` checks each x (what:
    its name in the messages, "value" or "preset")."""
    if not rows:
        raise InputError(f"{_where(origin, key)}: empty breakpoint list; give a {'number' if what == 'value' else what} "
                         f"or [[t_s, {what}], ...]")
    pts = []
    for i, row in enumerate(rows):
        if not (isinstance(row, list) and len(row) == 2):
            raise InputError(f"{_where(origin, key)}[{i}] = {row!r}: expected [t_s, {what}]")
        t = _number(row[0], f"{key}[{i}] time", origin, 0.0, MAX_DURATION_S, "s")
        v = parse(row[1], f"{key}[{i}] {what}")
        if pts and t <= pts[-1][0]:
            raise InputError(f"{_where(origin, key)}[{i}]: time {t:g} s does not increase (previous {pts[-1][0]:g} s)")
        pts.append([t, v])
    return pts


def _schedule(value, key, origin, lo, hi, unit):
    """A constant, or breakpoints [[t_s, value], ...] with increasing times."""
    if isinstance(value, list):
        return _breakpoint_list(value, key, origin, "value", lambda x, where: _number(x, where, origin, lo, hi, unit))
    return _number(value, key, origin, lo, hi, unit)


def _dataclass_overrides(section: dict, cls, name: str, origin, extra=()):
    fields = {f.name: f for f in dataclasses.fields(cls)}
    out = {}
    for k, v in section.items():
        if k in extra:
            continue
        if k not in fields:
            raise InputError(f"{_where(origin, name + '.' + k)}: unknown key; allowed: {', '.join(sorted(list(fields) + list(extra)))}")
        f = fields[k]
        if "range" in f.metadata:
            lo, hi = f.metadata["range"]
            v = _number(v, f"{name}.{k}", origin, lo, hi, f.metadata["unit"])
        elif f.type in (bool, "bool"):
            if not isinstance(v, bool):
                raise InputError(f"{_where(origin, name + '.' + k)} = {shown_value(v)}: expected true or false")
        elif isinstance(f.default, tuple):  # e.g. tract.aspiration_band_Hz = [low, high]
            n = len(f.default)
            if not (isinstance(v, (list, tuple)) and len(v) == n):
                raise InputError(f"{_where(origin, name + '.' + k)} = {shown_value(v)}: expected {n} numbers")
            for i, x in enumerate(v):
                _number(x, f"{name}.{k}[{i}]", origin, -math.inf, math.inf)
        elif isinstance(f.default, str) and not isinstance(v, str):
            raise InputError(f"{_where(origin, name + '.' + k)} = {shown_value(v)}: expected a string")
        out[k] = v
    return out


def _glottis(section: dict, origin) -> dict:
    """The [glottis] table: the fields of the selected vocal-fold model's Params, and its model
    key where it is given (absent: the body cover, not filled in, so that run.json keeps the
    configs written before the key existed)."""
    from ..engine import folds

    name = section.get("model", folds.DEFAULT) if isinstance(section, dict) else folds.DEFAULT
    if not isinstance(name, str):
        raise InputError(f"{_where(origin, 'glottis.model')} = {shown_value(name)}: expected a model's name")
    if name not in folds.MODELS:
        raise InputError(f"{_where(origin, 'glottis.model')} = {shown_value(name)}: unknown vocal-fold model; "
                         f"registered: {', '.join(sorted(folds.MODELS))}")  # fmt: skip
    model = folds.get(name)
    out = _dataclass_overrides(section, model.Params, "glottis", origin, extra=("model",))
    return {"model": name, **out} if "model" in section else out


def emg_setting(key: str, value, origin: str):
    """One [emg] setting checked by its corpora.EmgProcessing field (e.g. a command-line
    override, ``origin`` naming the option)."""
    f = {f.name: f for f in dataclasses.fields(corpora.EmgProcessing)}[key]
    try:
        return corpora.processing.check_setting(f, value)
    except corpora.ParameterError as exc:
        raise InputError(f"{origin} {value!r}: {exc}") from None


def emg_processing(sec: dict, origin: str = "") -> corpora.EmgProcessing:
    """[emg] as a corpora.EmgProcessing (how the EMG front end reads and processes the recording):
    its fields' own metadata validate it, and an error names the key and, for a file, the file.
    An integer too large for a float (hundreds of digits) is refused here, naming its key."""
    stack = [("emg", sec)]
    while stack:
        key, v = stack.pop()
        if isinstance(v, dict):
            stack.extend((f"{key}.{k}", x) for k, x in v.items())
        elif isinstance(v, list):
            stack.extend((f"{key}[{i}]", x) for i, x in enumerate(v))
        elif isinstance(v, int) and not isinstance(v, bool) and abs(v) > _BIG:
            raise InputError(f"{_where(origin, key)} = {shown_value(v)}: outside every allowed range")
    sec = _mvc_file_beside(sec, origin)
    try:
        return corpora.EmgProcessing.from_table(sec)
    except corpora.ParameterError as exc:
        raise InputError(f"{origin + ': ' if origin else ''}{exc}") from None


def _mvc_file_beside(sec: dict, origin: str) -> dict:
    """[emg] with a relative ``mvc_file`` made absolute from the folder of the configuration file
    ``origin`` names (where ``origin`` is a file; otherwise the name is left as it is, from the
    working folder), so that run.json records the file itself."""
    name = sec.get("mvc_file") if isinstance(sec, dict) else None
    if not isinstance(name, str) or not name.strip() or "\x00" in name or Path(name).is_absolute() or not origin:
        return sec
    try:
        base = Path(origin)
        if not base.is_file():
            return sec
    except (OSError, ValueError):
        return sec
    return {**sec, "mvc_file": str((base.resolve().parent / name))}


#: the modal posture (examples/modal_i.toml): what synth.sweep.thresholds and synth map hold the
#: muscles at unless told otherwise.  CT 0.1 and TA 0.25 are the TBCM example's (Alzamendi et al.
#: 2022); LCA 0.2 and IA 0.43 (the TBCM example's 0.5 and 0.5 press the vocal processes together,
#: xi02 = -0.16 mm in the posture's soft collision) leave them 0.21 mm apart once the posture has
#: settled (0.38 mm 0.5 s after a cadaveric start: the cricothyroid joint settles slowly), near the
#: minimum of the phonation threshold against the prephonatory gap (Titze 1988; Lucero 1998;
#: docs/aerodynamics.md): modal voice with a small vocal-process gap.  Pressed voice keeps a
#: negative xi02.
MODAL_ACTIVATION = {"LCA": 0.2, "IA": 0.43, "PCA": 0.0, "CT": 0.1, "TA": 0.25}
assert MODAL_ACTIVATION == DEFAULTS["activation"]


def resolve(raw: dict, origin: str = "") -> dict:
    """Validate a configuration mapping and fill in every default."""
    if not isinstance(raw, dict):
        raise InputError(f"{origin or 'configuration'}: expected a table of keys")
    unknown = set(raw) - TOP_KEYS
    if unknown:
        raise InputError(f"{_where(origin, sorted(unknown)[0])}: unknown key; allowed: {', '.join(sorted(TOP_KEYS))}")
    cfg = copy.deepcopy(DEFAULTS)
    cfg["duration_s"] = _number(raw.get("duration_s", cfg["duration_s"]), "duration_s", origin, 1e-3, MAX_DURATION_S, "s")
    cfg["sample_rate_Hz"] = _number(raw.get("sample_rate_Hz", cfg["sample_rate_Hz"]), "sample_rate_Hz", origin,
                                    8000, 192000, "Hz", integer=True)  # fmt: skip
    cfg["seed"] = _number(raw.get("seed", cfg["seed"]), "seed", origin, 0, 2**63 - 1, integer=True)
    cfg["vowel"] = _vowel(raw.get("vowel", cfg["vowel"]), origin)
    _articulation(raw, cfg, origin)

    for sec in ("lungs", "activation", "posture", "glottis", "tract", "emg"):
        if sec in raw and not isinstance(raw[sec], dict):
            raise InputError(f"{_where(origin, sec)}: expected a table [{sec}]")

    lungs = raw.get("lungs", {})
    for k in lungs:
        if k not in ("pressure_Pa", "onset_s", "channel"):
            raise InputError(f"{_where(origin, 'lungs.' + k)}: unknown key; allowed: channel, onset_s, pressure_Pa")
    if "pressure_Pa" in lungs:
        cfg["lungs"]["pressure_Pa"] = _schedule(lungs["pressure_Pa"], "lungs.pressure_Pa", origin, 0.0, 20000.0, "Pa")
    if "onset_s" in lungs:
        cfg["lungs"]["onset_s"] = _number(lungs["onset_s"], "lungs.onset_s", origin, 0.0, 1.0, "s")
    if "channel" in lungs:
        if not isinstance(lungs["channel"], str):
            raise InputError(f"{_where(origin, 'lungs.channel')} = {lungs['channel']!r}: expected a channel name")
        cfg["lungs"]["channel"] = lungs["channel"]

    act = raw.get("activation", {})
    given = {}
    for k, v in act.items():
        name = k.upper()
        if name not in MUSCLES:
            raise InputError(f"{_where(origin, 'activation.' + k)}: unknown muscle; muscles are {', '.join(MUSCLES)}")
        if name in given:
            raise InputError(f"{_where(origin, 'activation.' + k)}: {name} is given twice (as {given[name]} and "
                             f"{shown(k)}; muscle names are matched in any case)")
        given[name] = shown(k)
        cfg["activation"][name] = _schedule(v, f"activation.{name}", origin, 0.0, 1.0, "")

    pos = raw.get("posture", {})
    for k, v in pos.items():
        if k == "parameter_set":
            if not isinstance(v, str) or v not in posture.PARAMETER_SETS:
                raise InputError(f"{_where(origin, 'posture.parameter_set')} = {v!r}: choose one of {', '.join(sorted(posture.PARAMETER_SETS))}")
            cfg["posture"][k] = v
        elif k == "dt_s":
            cfg["posture"][k] = _number(v, "posture.dt_s", origin, 1e-6, 4e-4, "s")
        elif k == "start":
            if v not in ("cadaveric", "settled"):
                raise InputError(f"{_where(origin, 'posture.start')} = {v!r}: choose cadaveric or settled")
            cfg["posture"][k] = v
        elif k == "hold_xi02_m":
            cfg["posture"][k] = _number(v, "posture.hold_xi02_m", origin, -2e-3, 1e-2, "m")
        else:
            raise InputError(f"{_where(origin, 'posture.' + k)}: unknown key; allowed: dt_s, hold_xi02_m, parameter_set, "
                             f"start")

    cfg["glottis"] = _glottis(raw.get("glottis", {}), origin)
    tr = raw.get("tract", {})
    t_over = _dataclass_overrides(tr, tract.TractParams, "tract", origin, extra=("subglottal",))
    if "subglottal" in tr:
        try:
            tract.load(tr["subglottal"])
        except tract.ParameterError as exc:
            why = "unknown preset" if str(exc).startswith("unknown area-function preset") else str(exc)
            raise InputError(f"{_where(origin, 'tract.subglottal')} = {shown_value(tr['subglottal'])}: {why}") from None
        t_over["subglottal"] = tr["subglottal"]
    cfg["tract"].update(t_over)
    if "emg" in raw:
        cfg["emg"] = emg_processing(raw["emg"], origin).to_table()
    from ..engine import folds

    try:
        folds.params_for(cfg["glottis"].get("model", folds.DEFAULT), cfg["glottis"])
        tp = tract.TractParams(**{k: v for k, v in cfg["tract"].items() if k != "subglottal"})
    except (glottis.ParameterError, tract.ParameterError) as exc:
        raise InputError(f"{origin + ': ' if origin else ''}{exc}") from None
    lo_Hz, hi_Hz = tp.aspiration_band_Hz
    top_Hz = 0.45 * cfg["sample_rate_Hz"]  # the noise filter's top: a higher edge is taken there (NoiseSource)
    if not (math.isfinite(hi_Hz) and lo_Hz < top_Hz):
        raise InputError(f"{_where(origin, 'tract.aspiration_band_Hz')} = [{lo_Hz:g}, {hi_Hz:g}] Hz: the band must start "
                         f"below 0.45 x the sample rate, well inside half the sample rate ({top_Hz:g} Hz at "
                         f"sample_rate_Hz = {cfg['sample_rate_Hz']})")  # fmt: skip
    if "articulation" in cfg:
        tr = cfg["tract"]
        if (tr.get("loss_model", "walls") != "walls" or tr.get("epilarynx_length_m", 0.0) > 0.0
                or not tr.get("kinetic_losses", True)):  # fmt: skip
            raise InputError(f"{origin + ': ' if origin else ''}a score (vowel breakpoints or [[constriction]]) needs "
                             f"tract.loss_model = \"walls\", tract.kinetic_losses = true and tract.epilarynx_length_m "
                             f"= 0 (the time-varying tube moves one kinetic junction, the narrowest constriction's)")
    return cfg


def _vowel(vowel, origin):
    """A preset name, or breakpoints [[t_s, preset], ...] with increasing times (each preset
    loaded once, however many breakpoints name it)."""
    checked = set()

    def check(name, key):
        if not isinstance(name, str):
            raise InputError(f"{_where(origin, key)} = {shown_value(name)}: expected a preset name")
        if name not in checked:
            try:
                tract.load(name)
            except tract.ParameterError as exc:
                raise InputError(f"{_where(origin, key)}: {exc}") from None
            checked.add(name)
        return name

    if not isinstance(vowel, list):
        return check(vowel, "vowel")
    return _breakpoint_list(vowel, "vowel", origin, "preset", check)


def _articulation(raw, cfg, origin):
    """[[constriction]] tables and [articulation] (tract.articulation): validated into cfg."""
    from tract import articulation as TA

    cons = raw.get("constriction", [])
    if isinstance(cons, dict):
        cons = [cons]
    if not isinstance(cons, list):
        raise InputError(f"{_where(origin, 'constriction')}: expected [[constriction]] tables")
    out = []
    for i, c in enumerate(cons):
        key = f"constriction[{i + 1}]"
        if not isinstance(c, dict):
            raise InputError(f"{_where(origin, key)}: expected a table")
        for k in c:
            if k not in CONSTRICTION_KEYS:
                raise InputError(f"{_where(origin, key + '.' + k)}: unknown key; allowed: {', '.join(CONSTRICTION_KEYS)}")
        for k in ("closing_s", "release_s"):
            if k not in c:
                raise InputError(f"{_where(origin, key)}: {k} is missing (the moment the constriction "
                                 f"{'reaches its target' if k == 'closing_s' else 'leaves it'}, s)")
        d = {"closing_s": _number(c["closing_s"], f"{key}.closing_s", origin, 0.0, MAX_DURATION_S, "s"),
             "release_s": _number(c["release_s"], f"{key}.release_s", origin, 0.0, MAX_DURATION_S, "s"),
             "area_m2": _number(c.get("area_m2", 0.0), f"{key}.area_m2", origin, 0.0, 1e-3, "m^2"),
             "extent_m": _number(c.get("extent_m", TA.DEFAULT_EXTENT_M), f"{key}.extent_m", origin, 1e-3, 0.1, "m"),
             "time_constant_s": _number(c.get("time_constant_s", TA.DEFAULT_TIME_CONSTANT_S), f"{key}.time_constant_s",
                                        origin, 1e-4, 0.2, "s")}  # fmt: skip
        if "release_rate_m2_s" in c:
            d["release_rate_m2_s"] = _number(c["release_rate_m2_s"], f"{key}.release_rate_m2_s", origin, 1e-5, 1.0,
                                             "m^2/s")
        if d["release_s"] <= d["closing_s"]:
            raise InputError(f"{_where(origin, key)}: release_s = {d['release_s']:g} s must come after closing_s = "
                             f"{d['closing_s']:g} s")
        if "location_m" in c:
            if "place" in c:
                raise InputError(f"{_where(origin, key)}: give place or location_m, not both")
            d["location_m"] = _number(c["location_m"], f"{key}.location_m", origin, 0.0, 0.3, "m")
            d["place"] = None
        else:
            place = c.get("place")
            if not isinstance(place, str) or place not in TA.PLACES_FROM_LIPS_M:
                raise InputError(f"{_where(origin, key + '.place')} = {shown_value(place)}: choose one of "
                                 f"{', '.join(TA.PLACES_FROM_LIPS_M)}, or give location_m (from the glottis, m)")
            d["place"] = place
        out.append(d)
    art = raw.get("articulation", {})
    if not isinstance(art, dict):
        raise InputError(f"{_where(origin, 'articulation')}: expected a table [articulation]")
    a = {}
    for k, v in art.items():
        if k == "transition":
            if v not in TA.TRANSITIONS:
                raise InputError(f"{_where(origin, 'articulation.transition')} = {v!r}: choose one of "
                                 f"{', '.join(TA.TRANSITIONS)}")
            a[k] = v
        elif k == "time_constant_s":
            a[k] = _number(v, "articulation.time_constant_s", origin, 1e-4, 1.0, "s")
        elif k == "shift_s":
            a[k] = _number(v, "articulation.shift_s", origin, -60.0, 60.0, "s")
        else:
            raise InputError(f"{_where(origin, 'articulation.' + k)}: unknown key; allowed: shift_s, time_constant_s, "
                             f"transition")
    scored = out or isinstance(cfg["vowel"], list)
    if a and not scored:
        raise InputError(f"{_where(origin, 'articulation')}: there is no score (give vowel breakpoints or "
                         f"[[constriction]] tables)")
    if scored:
        a = {"transition": "linear", "time_constant_s": TA.DEFAULT_TIME_CONSTANT_S, "shift_s": 0.0, **a}
        cfg["constriction"] = out
        cfg["articulation"] = a


def read_input(path: Path, *, max_bytes: int, what: str) -> bytes:
    """The bytes of the input file ``path`` (corpora.files.read_capped: a regular file of at most
    ``max_bytes``); else an InputError that names it as :func:`shown` does."""
    try:
        return corpora.files.read_capped(path, max_bytes=max_bytes, what=what)
    except corpora.ParameterError as exc:
        raise InputError(str(exc).replace(str(path), shown(path), 1)) from None
    except ValueError:  # a NUL byte in the name
        raise InputError(f"{shown(path)}: cannot read the {what} (a NUL byte in its name)") from None


def read_toml(path: str | Path, what: str = "configuration file") -> dict:
    """The raw table of a TOML file; errors name the file and say what is wrong.  The file must
    be a regular file of at most :data:`MAX_CONFIG_BYTES` (a device, a FIFO or a folder is refused
    before anything is read) and nest at most :data:`MAX_DEPTH` levels deep.  This is the loader
    of every TOML the project reads: run configurations, ``synth sweep``'s experiments,
    ``synth fit``'s FIT.toml."""
    path = Path(path)
    name = shown(path)
    text = read_input(path, max_bytes=MAX_CONFIG_BYTES, what=what)
    try:
        table = tomllib.loads(text.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise InputError(f"{name}: not UTF-8 text (byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{name}: not valid TOML ({exc})") from None
    except RecursionError:
        raise InputError(f"{name}: not read: its arrays or inline tables nest too deeply (at most {MAX_DEPTH} "
                         f"levels)") from None
    except ValueError as exc:  # an integer of more than 4300 digits (Python's int-to-str limit)
        raise InputError(f"{name}: not read: {str(exc).split(';')[0]}") from None
    check_depth(table, name)
    return table


def check_depth(table, origin: str = "", limit: int = MAX_DEPTH) -> None:
    """An InputError naming the key if ``table`` nests tables and arrays more than ``limit``
    levels deep (checked level by level, without recursion, before anything recurses through it)."""
    level = [table]
    for _ in range(limit + 1):
        level = [v for obj in level for v in (obj.values() if obj.__class__ is dict else obj)
                 if v.__class__ is dict or v.__class__ is list]
        if not level:
            return
    key = _deep_key(table, limit + 1)
    raise InputError(f"{_where(origin, key)}: nested more than {limit} levels deep (tables and arrays); a "
                     f"configuration nests at most {limit}")


def _deep_key(table, depth: int) -> str:
    """The key (``a.b[0][3]``) of a table or array ``depth`` levels below ``table``."""
    stack = [(table, 0, "")]
    while stack:
        obj, d, key = stack.pop()
        if d == depth:
            return key
        items = obj.items() if obj.__class__ is dict else enumerate(obj)
        for k, v in items:
            if v.__class__ is dict or v.__class__ is list:
                stack.append((v, d + 1, f"{key}[{k}]" if obj.__class__ is list else (f"{key}.{k}" if key else str(k))))
    return "?"


def load(path: str | Path) -> dict:
    """Read and resolve a TOML configuration file."""
    return resolve(read_toml(path), origin=shown(path))


_SCALARS = frozenset((str, int, float, bool, type(None)))


def plain_copy(x):
    """A deep copy of a configuration table (dicts, lists and scalars; anything else through
    copy.deepcopy), the same values, 2-3 times faster than copy.deepcopy (200 000 breakpoints:
    0.3 s against 0.7-0.9 s on the 2-core machine; a scenario copies its configuration several
    times)."""
    cls = x.__class__
    if cls is dict:
        return {k: v if v.__class__ in _SCALARS else plain_copy(v) for k, v in x.items()}
    if cls is list:
        return [v if v.__class__ in _SCALARS else plain_copy(v) for v in x]
    if cls in _SCALARS:
        return x
    return copy.deepcopy(x)
