"""Experiments: many runs of one base case with factors varied, on Dask.

An experiment file (TOML)::

    [base]
    emg = "bundled"            # the bundled |hi-hi-hi|, or a path to an EMG file
    # config = "run.toml"      # an EMG file's configuration, or a config-only run (no emg key)

    [design]
    type = "grid"              # every combination; or "random": n runs drawn with a seed
    n = 20                     # random designs only
    seed = 1

    [factors]                  # each a list of levels (random: a list to draw from, or {min, max})
    "shift_s.PCA" = [-0.04, 0.0, 0.04]     # time shift of a muscle's activation (s; + = later)
    "gain.TA" = [0.8, 1.0]                 # gain on a muscle's activation
    "hold.IA" = [0.2, 0.35]                # constant activation of a muscle not recorded
    "lungs.scale" = [0.8, 1.0, 1.2]        # multiplies the lung-pressure breakpoints
    "lungs.tilt_Pa_per_s" = [-200, 200]    # adds a trend about the schedule's middle (the ramp)
    "lungs.pressure_Pa" = [800, 1200]      # or sets a constant lung pressure (Pa)
    vowel = ["i", "aa"]
    "glottis.rest_length_m" = [0.010, 0.012]   # any glottis or tract constant, posture.parameter_set

    [measures]
    max_syllables = 8          # columns for up to this many syllables

Each run's measures are :func:`synth.measures.analysis.run_measures`'s, from its own signals
(synth.measures.analysis defines them: voicing made of contact cycles, its onsets, offsets and
devoiced intervals, the EGG-like contact measures, the signed onset from the adduction gesture's
TA/LCA peak, the acoustic onset).  The table ``OUT/results.csv`` gains a row as each run
finishes; a sweep started again on the same OUT runs only the runs that are missing, and at the
end the table is rewritten in run order, so the same experiment and seed always give the same
table, byte for byte.

A worker that dies mid-sweep (killed, out of memory, a crash in compiled code) costs only time:
the scheduler gives its tasks to the other workers (and a local cluster's nanny starts it again),
and the task is run again.  Rows are kept by run id, so a run delivered twice still makes one row.
A task whose workers keep dying (more than ``distributed.scheduler.allowed-failures`` times,
default 3) is split into single runs, and a single run that still kills its worker is recorded as
a failed run (its status says so), like any run that fails.
"""

from __future__ import annotations

import collections
import copy
import csv
import hashlib
import itertools
import json
import math
import os
import threading
import time
from pathlib import Path

import numpy as np

from ..exceptions import InputError, SynthError, shown

from ..scenario.config import read_toml, shown_value
from ..scenario.core import FACTOR_NAMES, FACTOR_PREFIXES, check_factor  # noqa: F401  (the factor language)


#: the most runs an experiment may have, grid or random: a grid's count is the product of its
#: factors' level counts, computed (exactly, as a Python integer) before any run is built
MAX_RUNS = 100_000
#: the most factors an experiment may vary (each run carries them all)
MAX_FACTORS = 32
#: the most levels one factor may list
MAX_LEVELS = 10_000
#: the most values one level may hold (a level may be a table or a list, e.g. a pressure schedule)
MAX_LEVEL_VALUES = 10_000
#: the deepest nesting of lists and tables within a level
MAX_LEVEL_DEPTH = 8
#: the longest string (a level, a path, the description) in characters
MAX_TEXT = 4096
#: the largest magnitude of a whole number in an experiment file (2**53: exact as a float)
MAX_INT = 2**53
#: the largest seed of a random design
MAX_SEED = 2**63 - 1


def _key(k) -> str:
    """A key as a message shows it: itself if short printable text, else shortened and quoted."""
    return k if isinstance(k, str) and k.isprintable() and len(k) <= 80 else shown_value(k)


def _known_keys(path, section: str, table: dict, allowed, what: str = "key") -> None:
    """An InputError naming the first key of ``table`` (the part ``section`` of the file) not
    in ``allowed``."""
    for k in table:
        if k not in allowed:
            raise InputError(f"{path}: {section}{_key(k)}: unknown {what}; allowed: {', '.join(allowed)}")


def _whole(v, lo: int, hi: int) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi


def load_experiment(path) -> dict:
    """Read and validate an experiment file; every error names the file and the key."""
    path = Path(path)
    try:
        raw = read_toml(path, "experiment file")
    except InputError:
        raise
    except (ValueError, RecursionError, MemoryError) as exc:  # what tomllib raises besides TOMLDecodeError
        raise InputError(f"{path}: not a valid experiment file ({type(exc).__name__}: "
                         f"{' '.join(str(exc).split())[:100]})") from None  # fmt: skip
    return validate(raw, path)


def _check_level(path, key: str, level) -> None:
    """A level: a number (a whole one within MAX_INT, a float finite), a string of at most
    MAX_TEXT characters, true/false, or a list or table of those (at most MAX_LEVEL_VALUES values,
    MAX_LEVEL_DEPTH deep), without building anything recursively."""
    stack, count = [(key, level, 0)], 0
    while stack:
        k, v, depth = stack.pop()
        count += 1
        if count > MAX_LEVEL_VALUES:
            raise InputError(f"{path}: {key}: a level of more than {MAX_LEVEL_VALUES} values (MAX_LEVEL_VALUES)")
        if isinstance(v, (list, dict)):
            if depth >= MAX_LEVEL_DEPTH:
                raise InputError(f"{path}: {k}: nested more than {MAX_LEVEL_DEPTH} deep (MAX_LEVEL_DEPTH)")
            items = v.items() if isinstance(v, dict) else enumerate(v)
            stack.extend((f"{k}.{i}" if isinstance(v, dict) else f"{k}[{i}]", x, depth + 1) for i, x in items)
        elif isinstance(v, bool):
            pass
        elif isinstance(v, int):
            if not -MAX_INT <= v <= MAX_INT:
                raise InputError(f"{path}: {k} = {shown_value(v)}: outside the whole numbers an experiment may give "
                                 f"(magnitude at most 2**53)")  # fmt: skip
        elif isinstance(v, float):
            if not math.isfinite(v):
                raise InputError(f"{path}: {k} = {v!r}: a level must be a finite number")
        elif isinstance(v, str):
            if len(v) > MAX_TEXT or "\0" in v:
                raise InputError(f"{path}: {k} = {shown_value(v)}: a text level is at most {MAX_TEXT} characters, without NUL")
        else:
            raise InputError(f"{path}: {k} = {shown_value(v)}: a level is a number, a string, true or false (or a list or "
                             f"table of those), not a TOML {type(v).__name__}")  # fmt: skip


def _factor_target(name: str) -> str:
    """What a factor sets, the same for names that set the same thing (``hold.ia`` is ``hold.IA``;
    ``constriction.01.X`` is ``constriction.1.X``)."""
    head, _, tail = name.partition(".")
    if head in ("shift_s", "gain", "hold"):
        return f"{head}.{tail.upper()}"
    if head == "constriction":
        n, _, key = tail.partition(".")
        return f"constriction.{int(n)}.{key}"
    return name


def _base_path(path, key: str, value) -> str:
    """A [base] path, resolved beside the experiment file (InputError if it is no path or absent)."""
    if not isinstance(value, str) or not value or len(value) > MAX_TEXT or "\0" in value:
        also = ' (or "bundled")' if key == "emg" else ""
        raise InputError(f"{path}: base.{key} = {shown_value(value)}: give a file's path{also}")
    try:
        p = (path.parent / value).resolve()
        ok = p.exists()
    except (OSError, RuntimeError) as exc:  # a name too long, a loop of links
        raise InputError(f"{path}: base.{key}: {shown_value(value)}: cannot be read ({getattr(exc, 'strerror', None) or exc})") from None
    if not ok:
        raise InputError(f"{path}: base.{key}: {p} does not exist")
    return str(p)


def validate(raw: dict, path) -> dict:
    path = Path(path)
    _known_keys(path, "", raw, ("base", "design", "factors", "measures", "description"), "section")
    for k in ("base", "design", "factors", "measures"):
        if k in raw and not isinstance(raw[k], dict):
            raise InputError(f"{path}: {k} = {shown_value(raw[k])}: must be a table ([{k}])")
    description = raw.get("description", "")
    if not isinstance(description, str) or len(description) > 100 * MAX_TEXT:
        raise InputError(f"{path}: description = {shown_value(description)}: must be text (at most {100 * MAX_TEXT} characters)")
    base = dict(raw.get("base", {}))
    _known_keys(path, "base.", base, ("channels", "config", "duration_s", "emg"))
    if "emg" in base and base["emg"] != "bundled":
        base["emg"] = _base_path(path, "emg", base["emg"])
    if "config" in base:
        base["config"] = _base_path(path, "config", base["config"])
    if "emg" not in base and "config" not in base:
        raise InputError(f"{path}: [base] needs emg (a file, or \"bundled\") or config")
    if "channels" in base:
        ch = base["channels"]
        if not ((isinstance(ch, str) and 0 < len(ch) <= MAX_TEXT) or (isinstance(ch, list) and 0 < len(ch) <= 64
                                                                     and all(isinstance(c, str) and 0 < len(c) <= 64 for c in ch))):  # fmt: skip
            raise InputError(f"{path}: base.channels = {shown_value(ch)}: give the channels' muscles, e.g. \"PCA,CT,TA,LCA\" "
                             f"or [\"PCA\", \"CT\"]")  # fmt: skip
    if "duration_s" in base:
        _check_level(path, "base.duration_s", base["duration_s"])
        if isinstance(base["duration_s"], (bool, str, list, dict)):
            raise InputError(f"{path}: base.duration_s = {shown_value(base['duration_s'])}: expected a number (s)")
    design = dict(raw.get("design", {"type": "grid"}))
    _known_keys(path, "design.", design, ("n", "seed", "type"))
    if design.get("type", "grid") not in ("grid", "random"):
        raise InputError(f"{path}: design.type = {shown_value(design.get('type'))}: choose grid or random")
    design.setdefault("type", "grid")
    design.setdefault("seed", 1)
    if not _whole(design["seed"], 0, MAX_SEED):
        raise InputError(f"{path}: design.seed = {shown_value(design['seed'])}: a whole number in [0, 2**63 - 1]")
    if design["type"] == "random":
        n = design.get("n")
        if not _whole(n, 1, MAX_RUNS):
            raise InputError(f"{path}: design.n = {shown_value(n)}: a random design needs a whole number of runs in "
                             f"[1, {MAX_RUNS}]")  # fmt: skip
    factors = raw.get("factors", {})
    if not isinstance(factors, dict) or not factors:
        raise InputError(f"{path}: [factors] must give at least one factor")
    if len(factors) > MAX_FACTORS:
        raise InputError(f"{path}: [factors] gives {len(factors)} factors, more than {MAX_FACTORS} (MAX_FACTORS)")
    targets = {}
    for name, levels in factors.items():
        if not (name.isascii() and name.isprintable() and len(name) <= 200):
            raise InputError(f"{path}: factors.{_key(name)}: a factor's name is printable ASCII (at most 200 "
                             f"characters), e.g. \"hold.IA\"")  # fmt: skip
        check_factor(name, str(path))
        target = _factor_target(name)
        if target in targets:
            raise InputError(f"{path}: factors.{name} and factors.{targets[target]} both set {target}; give it once")
        targets[target] = name
        ok_list = isinstance(levels, list) and levels
        min_max = isinstance(levels, dict) and set(levels) == {"min", "max"}
        ok_range = design["type"] == "random" and min_max and all(_kind(v) == "number" for v in levels.values())
        if not (ok_list or ok_range):
            raise InputError(f"{path}: factors.{name} = {shown_value(levels)}: give a list of levels"
                             f"{' (or {min, max} in a random design)' if design['type'] == 'random' else ''}")
        if ok_range:
            lo, hi = levels["min"], levels["max"]
            _check_level(path, f"factors.{name}.min", lo)
            _check_level(path, f"factors.{name}.max", hi)
            if not (lo < hi and math.isfinite(float(hi) - float(lo))):
                raise InputError(f"{path}: factors.{name} = {shown_value(levels)}: min must be less than max, both finite "
                                 f"(their difference too)")  # fmt: skip
        else:
            if len(levels) > MAX_LEVELS:
                raise InputError(f"{path}: factors.{name}: {len(levels)} levels, more than {MAX_LEVELS} (MAX_LEVELS)")
            for i, v in enumerate(levels):
                _check_level(path, f"factors.{name}[{i}]", v)
                if _kind(v) != _kind(levels[0]):  # the first and last levels are checked as runs; the others are alike
                    raise InputError(f"{path}: factors.{name}[{i}] = {shown_value(v)}: a {_kind(v)} level among {_kind(levels[0])} levels "
                                     f"(factors.{name}[0] = {shown_value(levels[0])})")  # fmt: skip
    if design["type"] == "grid":
        names = sorted(factors)
        count = math.prod(len(factors[k]) for k in names)  # Python integers: exact, never overflows
        if count > MAX_RUNS:
            sizes = " x ".join(str(len(factors[k])) for k in names)
            raise InputError(f"{path}: [factors]: a grid of {count} runs ({sizes} levels of {', '.join(names)}), over "
                             f"the limit of {MAX_RUNS} runs (MAX_RUNS, as for a random design); give fewer levels, "
                             f"or a random design")  # fmt: skip
    measures = dict(raw.get("measures", {}))
    _known_keys(path, "measures.", measures, ("max_syllables",))
    ms = measures.get("max_syllables", 8)
    if not _whole(ms, 1, 64):
        raise InputError(f"{path}: measures.max_syllables = {shown_value(ms)}: a whole number in [1, 64]")
    exp = {"base": base, "design": design, "factors": factors, "measures": {"max_syllables": ms},
           "description": raw.get("description", "")}  # fmt: skip
    for f in _extreme_runs(exp):  # the extremes of the design must make valid runs
        build_run(exp, f, validate_only=True, origin=str(path))
    return exp


def _extreme_runs(exp: dict) -> list:
    """The factor settings of the design's first and last runs (a grid's last: every factor's
    last level, without building the grid)."""
    first = next(iter_runs(exp))["factors"]
    if exp["design"]["type"] == "grid":
        return [first, {k: v[-1] for k, v in exp["factors"].items()}]
    return [first, collections.deque(iter_runs(exp), maxlen=1)[0]["factors"]]  # the last of the draws


def _kind(v) -> str:
    return ("number" if isinstance(v, (int, float)) and not isinstance(v, bool) else "true/false" if isinstance(v, bool)
            else "text" if isinstance(v, str) else "list" if isinstance(v, list) else "table")  # fmt: skip


def design_size(exp: dict) -> int:
    """How many runs the design has (a grid: the product of the level counts)."""
    if exp["design"]["type"] == "grid":
        return math.prod(len(v) for v in exp["factors"].values())
    return exp["design"]["n"]


def iter_runs(exp: dict):
    """{run_id, factors} of each run in a fixed order (grid: itertools.product; random: seeded
    draws), one at a time."""
    names = sorted(exp["factors"])
    if exp["design"]["type"] == "grid":
        combos = itertools.product(*[exp["factors"][n] for n in names])
        for i, c in enumerate(combos):
            yield {"run_id": i, "factors": dict(zip(names, c))}
        return
    rng = np.random.default_rng(exp["design"]["seed"])
    for i in range(exp["design"]["n"]):
        f = {}
        for n in names:
            lv = exp["factors"][n]
            f[n] = float(rng.uniform(lv["min"], lv["max"])) if isinstance(lv, dict) else lv[rng.integers(0, len(lv))]
        yield {"run_id": i, "factors": f}


def design_runs(exp: dict) -> list:
    """[{run_id, factors}] in a fixed order (grid: itertools.product; random: seeded draws); at
    most MAX_RUNS (validate refuses more)."""
    size = design_size(exp)
    if size > MAX_RUNS:
        raise InputError(f"a design of {size} runs, over the limit of {MAX_RUNS} (MAX_RUNS)")
    return list(iter_runs(exp))


#: the base's EMG source this process read last, by its file (path, inode, size, modification
#: time) and the rate it was read at: each run of a sweep processes the same recording
#: (Scenario.with_factors's rule), so a worker reads and parses the file once while it is unchanged
_BASE_EMG: dict = {}


def build_run(exp: dict, factors: dict, *, validate_only: bool = False, origin: str = "experiment"):
    """(config, activation or None, EMG peaks) of one run of the experiment: the base case with
    ``factors`` applied (synth.scenario.core.apply_factors, the same language as
    ``Scenario.with_factors``)."""
    from ..scenario import config as cfgmod
    from ..scenario import sources
    from ..scenario.core import Scenario, apply_factors, emg_peaks, refuse_emg_table

    base = exp["base"]
    raw = {}
    if "config" in base:
        raw = cfgmod.read_toml(base["config"])
    elif base.get("emg") == "bundled":
        import corpora

        raw = cfgmod.read_toml(corpora.HIHIHI_CONFIG)
    raw = copy.deepcopy(raw)
    if "duration_s" in base:
        raw["duration_s"] = base["duration_s"]
    is_emg = "emg" in base
    if is_emg:  # every EMG setting filled in, as Scenario.with_factors starts from them
        # read as the base config's own [emg]: a relative mvc_file is beside that file
        raw["emg"] = cfgmod.emg_processing(raw.get("emg", {}), str(base.get("config") or origin)).to_table()
    else:
        refuse_emg_table(raw, origin)
    raw = apply_factors(raw, factors, emg=is_emg, origin=origin)
    if is_emg and validate_only:  # the keys and values, without reading the EMG
        check = {k: v for k, v in raw.items() if k != "activation"}
        check.setdefault("duration_s", 1.0)
        return cfgmod.resolve(check, origin), None, None
    if is_emg:
        emg_path = None if base["emg"] == "bundled" else base["emg"]
        src = sources.EmgSource(emg_path, channels=base.get("channels"))
        try:  # the file as it is now (a worker of a long-lived scheduler may see it edited) at the rate read
            st = os.stat(src.path)
            key = (str(src.path), src.bundled, st.st_ino, st.st_size, st.st_mtime_ns, raw["emg"].get("sample_rate_Hz"))
        except (OSError, ValueError):
            key = None  # the read itself names the problem
        held = _BASE_EMG.get(key) if key is not None else None
        if held is not None:  # this process has read and parsed this very file already: not again
            src = sources.EmgSource(src.path, recording=held.recording, sha=held.sha,
                                    bundled=held.bundled, channels=src.channels)  # fmt: skip
        sc = Scenario(src, raw, origin)
        _BASE_EMG.clear()
        if key is not None:
            _BASE_EMG[key] = src  # its recording parsed (one base a process)
        return sc.config, sc.activation, emg_peaks(sc.emg_activation)
    return cfgmod.resolve(raw, origin), None, emg_peaks(None)


#: the most audio samples one run of a sweep may have (duration_s x sample_rate_Hz): its measures
#: are taken from the signals held in memory (analysis.MEASURE_SIGNALS, float64), so this bounds a
#: worker's memory to about 0.5 GB a run; 6 million is 136 s at 44.1 kHz, 31 s at 192 kHz
MAX_RUN_SAMPLES = 6_000_000


def run_one(exp: dict, run: dict) -> dict:
    """One run of the sweep, on a worker: the row of the results table (never raises)."""
    from ..measures import analysis
    from ..engine import pipeline

    row = {"run_id": run["run_id"], **{f"factor:{k}": v for k, v in run["factors"].items()}}
    try:
        cfg, act, peaks = build_run(exp, run["factors"], origin=f"run {run['run_id']}")
        n = int(round(cfg["duration_s"] * cfg["sample_rate_Hz"]))
        if n > MAX_RUN_SAMPLES:
            raise InputError(f"run {run['run_id']}: duration_s x sample_rate_Hz = {n} samples, over a sweep run's "
                             f"limit of {MAX_RUN_SAMPLES} (its measures are taken from signals held in memory, "
                             f"{len(analysis.MEASURE_SIGNALS) * 8} bytes a sample); run it alone with synth run")  # fmt: skip
        res = pipeline.synthesize(cfg, activation=act, signals=analysis.MEASURE_SIGNALS)
        stops = res.model.score.stops() if res.model.score is not None else ()
        row.update(analysis.run_measures(res.signals, pca_peaks_s=peaks["pca"], adductor_peaks_s=peaks["adductor"],
                                         max_syllables=exp["measures"]["max_syllables"], stops=stops))  # fmt: skip
        row["status"] = "ok"
    except SynthError as exc:
        row["status"] = f"error: {exc}"
    except Exception as exc:  # noqa: BLE001 -- a bug must not take the sweep down; it is recorded with its type
        row["status"] = f"error: {type(exc).__name__}: {exc}"
    return row


def run_batch(exp: dict, runs: list) -> list:
    """Several runs in one task (rows in the order of ``runs``): fewer, longer tasks keep the
    scheduler's per-task work in the client process from competing with the runs."""
    return [run_one(exp, r) for r in runs]


def runs_per_task(n_runs: int, n_workers: int) -> int:
    """About 25 tasks per worker, at most 8 runs each: enough tasks to balance the load, few
    enough that scheduling costs little."""
    return max(1, min(8, n_runs // (25 * max(1, n_workers))))


def batch_runs(runs: list, n_workers: int) -> list:
    """The runs in tasks of :func:`runs_per_task` runs each, but the last two rounds' worth as one
    run per task, so that the workers finish together (Dask starts tasks in submission order)."""
    k = runs_per_task(len(runs), n_workers)
    tail = min(len(runs), 2 * max(1, n_workers) * k) if k > 1 else 0
    head = runs[:len(runs) - tail]
    return [head[i:i + k] for i in range(0, len(head), k)] + [[r] for r in runs[len(runs) - tail:]]


def _record(rows: list, done: dict, cols, writer) -> int:
    """Add ``rows`` (one task's rows) to ``done`` (keyed by run id) and to the table being
    written; a run already there (a task delivered twice, a run resumed) is skipped: each run is
    one row.  Returns how many rows were new."""
    new = 0
    for row in rows:
        rid = int(row["run_id"])
        if rid in done:
            continue
        line = [csv_field(row.get(c, "")) for c in cols]
        writer.writerow(line)
        done[rid] = dict(zip(cols, line))
        new += 1
    return new


def _killed_rows(batch: list, exc) -> list:
    """The rows of a run whose worker died every time it ran it (distributed.KilledWorker)."""
    tries = f"{exc.allowed_failures + 1} times" if isinstance(getattr(exc, "allowed_failures", None), int) else "again"
    return [{"run_id": r["run_id"], **{f"factor:{k}": v for k, v in r["factors"].items()},
             "status": f"error: the Dask worker running it died {tries}, each time it ran it ({type(exc).__name__})"}
            for r in batch]  # fmt: skip


def _gather(client, exp: dict, batches: list, digest: str, on_rows) -> None:
    """Submit the batches and pass each one's rows to ``on_rows`` as they finish.  A batch
    whose workers kept dying is submitted again as single runs; a single run that keeps killing
    its worker comes back as a failed row.  Any other failure of the cluster is a SynthError."""
    from distributed import KilledWorker, as_completed

    def submit(b):
        return client.submit(run_batch, exp, b, key=f"synth-runs-{digest[:12]}-{b[0]['run_id']}-{len(b)}", pure=False)

    futures = {submit(b): b for b in batches}
    pending = as_completed(list(futures))
    for fut in pending:
        batch = futures.pop(fut)
        try:
            rows = fut.result()
        except KilledWorker as exc:
            if len(batch) > 1:
                singles = {submit([r]): [r] for r in batch}
                futures.update(singles)
                pending.update(singles)
                continue
            rows = _killed_rows(batch, exc)
        except Exception as exc:
            raise SynthError(f"the Dask cluster failed during the sweep ({type(exc).__name__}: {exc}); the runs "
                             "finished so far are kept: run the same sweep again to run the rest") from exc  # fmt: skip
        on_rows(rows)


def columns(exp: dict) -> list:
    from ..measures import analysis

    dummy = {**{k: np.zeros(10) for k in analysis.MEASURE_SIGNALS}, "t_s": np.arange(10) / 1e3, "p_out_Pa": np.ones(10)}
    measures = list(analysis.run_measures(dummy, max_syllables=exp["measures"]["max_syllables"],
                                          stops=[(0.0, 1.0)] * n_stops(exp)))
    return ["run_id"] + [f"factor:{k}" for k in sorted(exp["factors"])] + measures + ["status"]


def n_stops(exp: dict) -> int:
    """How many full closures (stops) the base configuration's score has: the vot_N_s and
    closure_voicing_N_s columns of results.csv (factors move a stop, never add one)."""
    cfg = build_run(exp, next(iter_runs(exp))["factors"], validate_only=True)[0]
    return sum(1 for c in cfg.get("constriction", []) if c["area_m2"] == 0.0)


def csv_field(v) -> str:
    """A value as results.csv (and a fit's evaluations.csv) writes it: true/false, a float's
    repr ("" for NaN), an integer's digits."""
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (float, np.floating)):
        return "" if math.isnan(v) else repr(float(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return str(v)


def experiment_digest(exp: dict) -> str:
    """The SHA-256 (hex) of ``exp`` as sorted JSON (what is not JSON as its str)."""
    return hashlib.sha256(json.dumps(exp, sort_keys=True, default=str).encode()).hexdigest()


def run_sweep(exp_path, out, *, workers: int | None = None, scheduler: str | None = None, force: bool = False,
              progress: bool | None = None, echo=print) -> dict:
    """``synth sweep``: run every missing run of the experiment on Dask; results.csv and plots.
    Returns {"runs", "failed", "first_error" (the first failed run's id and status, or None),
    "table", "timing"}; a sweep some of whose runs failed says how many through ``echo``, one
    whose runs all failed leaves that to the caller (``synth sweep`` exits 2)."""
    t0 = time.perf_counter()
    check_dask_options(workers, scheduler)
    exp = load_experiment(exp_path)  # a bad file is refused before a cluster starts (it validates in ~20 ms)
    with _client(workers, scheduler, caller="run_sweep") as client_box:  # Dask starts while we set up OUT
        return _run_sweep(exp_path, exp, out, client_box, force=force, progress=progress, echo=echo, t0=t0)


def _run_sweep(exp_path, exp, out, client_box, *, force, progress, echo, t0) -> dict:
    from ..results.io import remove_replaceable, write_csv_table, write_json, write_manifest
    from ..engine.progress import Progress
    from ..results.provenance import provenance

    out = Path(out)
    digest = experiment_digest(exp)
    table = out / "results.csv"
    stamp = out / "experiment.json"
    if out.exists() and any(out.iterdir()):
        recorded, damage = _stamp_digest(stamp)
        if recorded != digest and not force:
            if damage:
                raise InputError(f"output folder {out}: its {stamp.name} is damaged ({damage}), so it cannot be resumed; "
                                 f"pass --force to start it again")  # fmt: skip
            raise InputError(f"output folder {out} holds another result; pass --force to replace it")
        if recorded != digest:
            remove_replaceable(out)  # only a folder synth wrote (docs/reliability.md, "--force")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"output folder {out}: cannot create ({exc.strerror})") from None
    resuming = os.path.lexists(table)
    # resume: keep the complete rows (a killed sweep may leave half a line); a damaged table is
    # refused before anything in OUT is touched
    done = _read_done(table, design_size(exp)) if resuming else {}
    write_json(stamp, {"digest": digest, "experiment": exp, "source": str(exp_path),
                       "provenance": provenance({"command": "sweep"}, seed=exp["design"]["seed"])})  # fmt: skip
    write_manifest(out, SWEEP_FILES)  # what --force may replace (a sweep is written in place)
    cols = columns(exp)
    if resuming:
        write_csv_table(table, cols, done)
    runs = [r for r in design_runs(exp) if r["run_id"] not in done]
    echo(f"{len(done)} runs already in {table}; {len(runs)} to run")
    new_file = not table.exists()
    with open(table, "a", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        if new_file:
            w.writerow(cols)
            f.flush()
        t_runs = t_done = time.perf_counter()
        n_workers = 0
        if runs:
            client = client_box.get()
            n_workers = len(client.scheduler_info().get("workers", {}))
            t_runs = time.perf_counter()
            with Progress(len(runs), "sweep", enabled=progress, unit="runs") as bar:
                synced = [time.monotonic()]

                def on_rows(rows):
                    n_new = _record(rows, done, cols, w)
                    f.flush()  # a killed sweep keeps every finished row (the OS holds them) ...
                    if time.monotonic() - synced[0] > 1.0:  # ... and a crashed machine all but the last second's
                        os.fsync(f.fileno())
                        synced[0] = time.monotonic()
                    bar.update(n_new)

                _gather(client, exp, batch_runs(runs, n_workers), digest, on_rows)
            t_done = time.perf_counter()
    write_csv_table(table, cols, done)  # every run in run order: the same bytes for the same experiment
    from .. import display
    from ..products import png
    # the cluster is no longer needed: it shuts down (mostly waiting on its processes) while the
    # plots are drawn (client_box.stop, called again as run_sweep's with block ends, waits for it)
    client_box.stop_in_background()
    png.save(display.plot_sweep(table, exp), Path(out) / "measures_vs_factors.png")
    client_box.stop()
    bad = sorted(rid for rid, r in done.items() if not str(r.get("status", "")).startswith("ok"))
    failed = len(bad)
    first_error = f"run {bad[0]}: {done[bad[0]].get('status', '')}" if bad else None
    if bad and failed < len(done):  # (every run failed: the caller says so; synth sweep exits 2)
        echo(f"{failed} of {len(done)} runs failed (their status in {table.name}); the first: {_one_line(first_error, 300)}")
    # where this invocation's time went: starting Dask (and reading the experiment), the runs
    # themselves (first submission to last result: the part that more workers shorten), the rest
    timing = {"workers": n_workers, "runs": len(runs), "startup_s": t_runs - t0, "runs_s": t_done - t_runs,
              "finish_s": time.perf_counter() - t_done, "total_s": time.perf_counter() - t0}  # fmt: skip
    write_json(out / "timing.json", timing)
    write_manifest(out, SWEEP_FILES)
    if runs:
        echo(f"{len(runs)} runs on {n_workers} worker(s) in {timing['runs_s']:.1f} s, after {timing['startup_s']:.1f} s "
             f"of start-up; {timing['total_s']:.1f} s in all")  # fmt: skip
    return {"runs": len(done), "failed": failed, "first_error": first_error, "table": str(table), "timing": timing}


def _one_line(text, limit: int = 300) -> str:
    """``text`` on one line, at most ``limit`` characters (a run's status quoted in a message)."""
    t = " ".join(str(text).split())
    return t if len(t) <= limit else t[:limit - 3] + "..."


#: the largest experiment.json read back on resume (bytes; one of a sweep of MAX_RUNS runs is a few MB)
MAX_STAMP_BYTES = 64 * 1024 * 1024


def _stamp_digest(stamp: Path):
    """(the digest an OUT's experiment.json records, or None; what is wrong with it, or None):
    a stamp that is missing is no damage; one cut short, not JSON, not a table, or not a regular
    file is, and is never read further."""
    if not os.path.lexists(stamp):
        return None, None
    try:
        if stamp.is_symlink() or not stamp.is_file():
            return None, "not a regular file"
        if stamp.stat().st_size > MAX_STAMP_BYTES:
            return None, f"over {MAX_STAMP_BYTES // 2**20} MiB"
        d = json.loads(stamp.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        return None, f"cannot be read: {getattr(exc, 'strerror', None) or type(exc).__name__}"
    except (ValueError, RecursionError) as exc:
        return None, f"not JSON: {' '.join(str(exc).split())[:80]}"
    if not isinstance(d, dict) or not isinstance(d.get("digest"), str):
        return None, "no digest"
    return d["digest"], None


def _read_done(table: Path, n_runs: int) -> dict:
    """The complete rows of a results.csv being resumed, by run id (a killed sweep may leave half
    a line; rows of runs the design does not have are dropped).  A table that is no regular file
    or cannot be read as CSV text is refused with one line."""
    if table.is_symlink() or not table.is_file():
        raise InputError(f"{table}: not a regular file; it cannot be resumed: remove it, or pass --force to start "
                         f"the sweep again")  # fmt: skip
    done = {}
    try:
        with open(table, newline="", encoding="utf-8") as f:
            for r in csv.DictReader(f):
                rid = r.get("run_id") or ""
                whole = rid.isascii() and rid.isdigit() and len(rid) <= 18
                if r.get("status") and None not in r and whole and int(rid) < n_runs:
                    done[int(rid)] = r
    except (csv.Error, UnicodeDecodeError) as exc:
        raise InputError(f"{table}: damaged, it cannot be resumed ({' '.join(str(exc).split())[:100]}); remove it, "
                         f"or pass --force to start the sweep again") from None  # fmt: skip
    return done


#: the files a sweep writes in its OUT (listed in its manifest, synth.results.io.MANIFEST)
SWEEP_FILES = ("experiment.json", "results.csv", "results.csv.tmp", "timing.json", "measures_vs_factors.png")


#: local worker processes per core at most (``--workers``): a worker is a process of some 200 MB
#: running one run at a time, so more than a few per core only adds memory and start-up time
MAX_WORKERS_PER_CORE = 4
#: how long reaching an existing scheduler may take, the handshake and its first answer included (s)
SCHEDULER_TIMEOUT_S = 20.0
#: the longest scheduler address taken (characters)
MAX_ADDRESS_CHARS = 1024


def max_workers() -> int:
    """The most local workers ``--workers`` may ask for: MAX_WORKERS_PER_CORE per core."""
    return MAX_WORKERS_PER_CORE * (os.cpu_count() or 1)


def check_dask_options(workers, scheduler) -> None:
    """InputError unless ``workers`` is None or a whole number in [1, :func:`max_workers`] and
    ``scheduler`` is None or an address of printable ASCII without spaces (at most
    MAX_ADDRESS_CHARS)."""
    if workers is not None:
        cap = max_workers()
        if not _whole(workers, 1, cap):
            raise InputError(f"--workers {shown_value(workers)}: at most {cap} local workers ({MAX_WORKERS_PER_CORE} per core, "
                             f"{os.cpu_count() or 1} cores; MAX_WORKERS_PER_CORE); for more, start workers on other "
                             f"machines and pass --scheduler (docs/cluster.md)")  # fmt: skip
    if scheduler is not None:
        ok = isinstance(scheduler, str) and 0 < len(scheduler) <= MAX_ADDRESS_CHARS
        if not (ok and all("!" <= c <= "~" for c in scheduler)):  # printable ASCII, no spaces
            raise InputError(f"--scheduler {shown_value(scheduler)}: give a scheduler's address, e.g. tcp://10.0.0.5:8786 "
                             f"(printable ASCII, at most {MAX_ADDRESS_CHARS} characters)")  # fmt: skip


def _connect(address: str):
    """A Client of the scheduler at ``address``, or an InputError within SCHEDULER_TIMEOUT_S
    (plus a second): Dask's own timeout covers the TCP connection, but not the handshake that
    follows it, so a server that accepts and never answers would hang it for ever.  The Client
    is made on a thread of its own that is given up at the deadline (and that closes the Client
    if it comes too late)."""
    from distributed import Client

    box, lock = {}, threading.Lock()

    def connect():
        try:
            c = Client(address, timeout=f"{SCHEDULER_TIMEOUT_S:g}s")
        except BaseException as exc:  # noqa: BLE001 -- raised again in the caller's thread
            box["error"] = exc
            return
        with lock:
            box["client"] = c
            late = box.get("abandoned", False)
        if late:
            c.close()

    t = threading.Thread(target=connect, name="synth-dask-connect", daemon=True)
    t.start()
    t.join(SCHEDULER_TIMEOUT_S + 1.0)
    with lock:
        if "client" not in box and "error" not in box:
            box["abandoned"] = True
            raise InputError(f"cannot reach the Dask scheduler {shown(address)}: it accepted the connection but did not "
                             f"answer within {SCHEDULER_TIMEOUT_S:g} s (SCHEDULER_TIMEOUT_S)")  # fmt: skip
    if "error" in box:
        raise box["error"]
    return box["client"]


class _client:
    """A Dask client (an existing scheduler, or a local cluster of worker processes) started in a
    background thread as its ``with`` block begins, so that it comes up while the caller sets up,
    and closed as the block ends.  The options are checked when it is made (:func:`check_dask_options`)."""

    def __init__(self, workers, scheduler, *, caller: str = "this command"):
        check_dask_options(workers, scheduler)
        if scheduler is None:
            check_main_guard(caller)
        self.workers, self.scheduler = workers, scheduler
        self.client = self.cluster = self.error = None
        self._stopping = threading.Lock()
        self._starter = self._stopper = None

    def __enter__(self):
        self._starter = threading.Thread(target=self.start, name="synth-dask-start", daemon=True)
        self._starter.start()
        return self

    def __exit__(self, *exc_info):
        self.stop()

    def start(self):
        import logging

        from distributed import Client, LocalCluster

        import dask

        # Dask's own log stays quiet: what matters reaches the sweep through its tasks (a failed
        # run is a row; a worker that dies has its tasks run again, and logs a traceback or a
        # "Couldn't gather keys" of the results it held, which are computed again)
        logging.getLogger("distributed").setLevel(logging.CRITICAL)
        try:
            if self.scheduler is not None:
                self.client = _connect(self.scheduler)
            else:
                n = self.workers or max(1, (os.cpu_count() or 2))
                # worker processes of one thread each: a run is mostly numba code, but its Python
                # parts would serialise threads on the GIL.  For this cluster only (the scheduler
                # and the nannies read it as they start, and pass it on to the workers): no
                # statistical profiler (it samples the task thread's stack every 10 ms, taking the
                # GIL from the run), slower watchdogs and system monitors, and no work stealing
                # (the scheduler hands out the batches as workers free up; stealing only moves them)
                with dask.config.set({"distributed.worker.profile.enabled": False,
                                      "distributed.admin.tick.interval": "500ms",
                                      "distributed.worker.memory.monitor-interval": "1s",
                                      "distributed.admin.system-monitor.interval": "2s",
                                      "distributed.scheduler.work-stealing": False}):  # fmt: skip
                    self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                dashboard_address=":0", silence_logs=logging.CRITICAL,
                                                preload=["synth.sweep._dask_preload"])  # fmt: skip
                self.client = Client(self.cluster)
        except InputError as exc:
            self.error = exc
        except (OSError, TimeoutError) as exc:
            self.error = InputError(f"cannot reach the Dask scheduler {shown(self.scheduler)}: "
                                    f"{' '.join(str(exc).split())[:200]}")  # fmt: skip
        except ValueError as exc:  # an address Dask cannot parse
            self.error = InputError(f"--scheduler {shown(self.scheduler)}: not an address Dask can reach "
                                    f"({' '.join(str(exc).split())[:200]}), e.g. tcp://10.0.0.5:8786")  # fmt: skip
        except Exception as exc:  # noqa: BLE001 -- e.g. worker processes that fail to start
            where = shown(self.scheduler) if self.scheduler is not None else "(local cluster)"
            hint = _script_hint() if self.scheduler is None else ""
            self.error = SynthError(f"the Dask cluster {where} did not start: {type(exc).__name__}: "
                                    f"{' '.join(str(exc).split())[:200]}{hint}")  # fmt: skip

    def get(self):
        self._starter.join()
        if self.error is not None:
            raise self.error
        if self.client is None:
            raise SynthError("the Dask cluster did not start")
        return self.client

    def stop(self):
        """Close the client and the local cluster (once started) and return once they are closed:
        idempotent, and a call while another thread closes them (:meth:`stop_in_background`) waits
        for it, so that no cluster is left closing when the process exits (Dask's own atexit hook
        would close it again, concurrently, and fail with a traceback)."""
        if self._starter is not None:
            self._starter.join()
        with self._stopping:
            client, cluster = self.client, self.cluster
            self.client = self.cluster = None
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()
        stopper = self._stopper
        if stopper is not None and stopper.is_alive() and stopper is not threading.current_thread():
            stopper.join()

    def stop_in_background(self):
        """Start closing the client and the cluster on a thread of its own (mostly waiting on
        the worker processes) while the caller goes on; :meth:`stop` waits for it."""
        if self._stopper is None:
            self._stopper = threading.Thread(target=self.stop, name="synth-dask-stop", daemon=True)
            self._stopper.start()


# ----------------------------------------------------------------------------------------------
# scripts that start a local cluster
# ----------------------------------------------------------------------------------------------
_GUARD = 'if __name__ == "__main__":'


def _spawning() -> bool:
    """Whether a local cluster's worker processes start by importing the main script again
    (multiprocessing's spawn and forkserver methods, Dask's default spawn) rather than by fork."""
    import dask

    return str(dask.config.get("distributed.worker.multiprocessing-method", "spawn")) != "fork"


def _main_script():
    """(the main module, the path of the script multiprocessing's spawn runs again in every
    worker process it starts) or (None, None): a script run as ``python file.py`` or
    ``python -m module``, not a package's __main__ (``python -m synth``), not an interactive
    session (no file)."""
    import sys

    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    name = getattr(getattr(main, "__spec__", None), "name", None)
    if not path or (name is not None and (name == "__main__" or name.endswith(".__main__"))):
        return None, None
    if os.path.splitext(os.path.basename(path))[0] == "ipython":  # multiprocessing skips it too
        return None, None
    return main, path


def _guarded_lines(path: str):
    """The line ranges [(first, last)] of the bodies of the script's module-level
    ``if __name__ == "__main__":`` blocks, or None if the script cannot be read or parsed."""
    import ast

    try:
        import corpora.files

        tree = ast.parse(corpora.files.read_capped(path, max_bytes=16_000_000, what="script"))
    except Exception:  # noqa: BLE001 -- no check rather than a wrong one
        return None

    def is_guard(test) -> bool:
        if not (isinstance(test, ast.Compare) and len(test.ops) == 1 and isinstance(test.ops[0], ast.Eq)):
            return False
        sides = [test.left, test.comparators[0]]
        names = [s for s in sides if isinstance(s, ast.Name) and s.id == "__name__"]
        consts = [s for s in sides if isinstance(s, ast.Constant) and s.value == "__main__"]
        return len(names) == 1 and len(consts) == 1

    return [(node.body[0].lineno, node.body[-1].end_lineno) for node in tree.body
            if isinstance(node, ast.If) and is_guard(node.test)]  # fmt: skip


def check_main_guard(caller: str = "run_sweep") -> None:
    """Refuse, in one line, to start a local cluster from a script's module-level code outside
    ``if __name__ == "__main__":``.  Dask's worker processes start by importing the script that
    started them (multiprocessing's spawn method): unguarded, each would run the script again,
    and all the user saw was "Nanny failed to start".  In such a worker, as it imports the
    script, the call is refused the same way.  (A script that sets Dask's
    ``distributed.worker.multiprocessing-method`` to fork is not checked.)"""
    import multiprocessing
    import sys

    if not _spawning():
        return
    main, path = _main_script()
    if getattr(multiprocessing.current_process(), "_inheriting", False):  # a worker importing the script
        path = getattr(sys.modules.get("__mp_main__"), "__file__", None) or path or "the main script"
        raise InputError(f"{path}: {caller} was called while a Dask worker process imports the "
                         f"script that started it: put the script's work under `{_GUARD}` (docs/guide.md, step 3)")  # fmt: skip
    if main is None:
        return
    frame, line, here = sys._getframe(1), None, os.path.abspath(path)
    while frame is not None:  # the outermost frame of the script's own module-level code
        if (frame.f_globals is main.__dict__ and frame.f_code.co_name == "<module>"
                and os.path.abspath(frame.f_code.co_filename) == here):  # fmt: skip
            line = frame.f_lineno
        frame = frame.f_back
    if line is None:
        return  # not called from the script's own module-level code
    guarded = _guarded_lines(path)
    if guarded is None or any(a <= line <= b for a, b in guarded):
        return
    raise InputError(f"{path}, line {line}: {caller} starts Dask worker processes, which import this script as they "
                     f"start and would run it again: put the script's work under `{_GUARD}` "
                     f"(docs/guide.md, step 3)")  # fmt: skip


def _script_hint() -> str:
    """What to add to a local cluster's failure to start when a script started it."""
    main, path = _main_script() if _spawning() else (None, None)
    if main is None:
        return ""
    return (f" (its worker processes import {path} as they start: whatever the script does outside `{_GUARD}` "
            f"runs again in each; docs/guide.md, step 3)")
