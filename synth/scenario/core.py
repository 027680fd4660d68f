"""A run as one object: :class:`Scenario`.

A Scenario holds everything a run needs, each part built and validated once: the resolved
configuration (what run.json records), the activation source (the configuration's constants or
breakpoints, activations given as arrays, or an EMG recording with its processing) and the model
built from them (parameter objects, tubes, the activation table).  It is immutable: a variant is a
new Scenario (:meth:`Scenario.with_factors`, in the factor language of ``synth sweep``).

::

    import synth
    res = synth.Scenario.bundled().synthesize()                # the bundled |hi-hi-hi|
    sc = synth.Scenario.from_files(emg="emg.csv", config="run.toml")
    sc.with_factors({"gain.TA": 0.8, "lungs.scale": 1.2}).write("out/variant")
    synth.Scenario.replay("out/variant/run.json")              # the same run again, exactly

A Scenario made from arrays (:meth:`from_activations`, :meth:`from_emg`) stores them in its run
folder (activations.npz, or the recording in emg.npz), so ``synth run --replay`` repeats it.
"""

from __future__ import annotations


import json
import math
from functools import cached_property
from pathlib import Path

import numpy as np

import corpora
import corpora.files
import posture

from . import config as cfgmod
from . import sources
from .config import plain_copy
from .sources import refuse_emg_table
from ..exceptions import InputError

#: factors with a fixed name, and the prefixes of the named ones (``gain.TA``, ``glottis.rest_length_m``)
FACTOR_NAMES = ("lungs.scale", "lungs.tilt_Pa_per_s", "lungs.onset_s", "lungs.pressure_Pa", "vowel", "posture.parameter_set", "duration_s", "seed")
FACTOR_PREFIXES = ("shift_s.", "gain.", "hold.", "glottis.", "tract.", "posture.", "constriction.", "articulation.")
#: the largest run.json a replay reads (bytes; a run's is kilobytes, a long EMG run's with a lung
#: channel megabytes)
MAX_RUN_JSON_BYTES = 64_000_000


def check_factor(name: str, origin: str = "") -> None:
    """An InputError unless ``name`` is a factor of the factor language."""
    where = f"{origin}: " if origin else ""
    if not (name in FACTOR_NAMES or name.startswith(FACTOR_PREFIXES)):
        raise InputError(f"{where}factors.{name}: unknown factor; use {', '.join(FACTOR_NAMES)} or "
                         f"{', '.join(p + 'NAME' for p in FACTOR_PREFIXES[:-1])}")  # fmt: skip
    if name.startswith(("shift_s.", "gain.", "hold.")) and name.split(".", 1)[1].upper() not in posture.MUSCLES:
        raise InputError(f"{where}factors.{name}: unknown muscle {name.split('.', 1)[1]!r}")
    if name.startswith("constriction."):
        parts = name.split(".")
        if not (len(parts) == 3 and parts[1].isdigit() and int(parts[1]) >= 1 and parts[2] in cfgmod.CONSTRICTION_KEYS):
            raise InputError(f"{where}factors.{name}: a constriction factor is constriction.N.KEY, N from 1 (the "
                             f"[[constriction]] tables in order), KEY one of {', '.join(cfgmod.CONSTRICTION_KEYS)}")
    if name.startswith("articulation.") and name.split(".", 1)[1] not in ("shift_s", "transition", "time_constant_s"):
        raise InputError(f"{where}factors.{name}: choose articulation.shift_s, articulation.transition or "
                         f"articulation.time_constant_s")


def apply_factors(raw: dict, factors: dict, *, emg: bool, origin: str = "") -> dict:
    """A copy of the configuration table ``raw`` with ``factors`` applied (the factor language of
    synth.sweep.experiments): ``lungs.scale`` multiplies the lung pressure (every breakpoint),
    ``lungs.tilt_Pa_per_s`` adds a linear trend to it about the middle of its schedule (the
    ramp's slope changes, its mean does not; see :func:`tilt_pressure`), ``lungs.onset_s`` sets
    the rise at the start of the run, ``lungs.pressure_Pa`` sets the pressure; ``shift_s.M``, ``gain.M`` and ``hold.M`` act on the EMG
    processing of muscle M (``[emg] delay_s``, ``gain``, ``hold``; without EMG ``hold.M`` sets the
    constant activation of M); ``glottis.X``, ``tract.X``, ``posture.X`` set a model constant;
    ``vowel``, ``duration_s``, ``seed`` the run's own keys; ``constriction.N.KEY`` sets KEY of the
    N-th [[constriction]] table (from 1), ``articulation.shift_s`` shifts the whole score (vowel
    breakpoints and constrictions) against the larynx, and ``articulation.X`` sets another
    [articulation] key."""
    raw = plain_copy(raw)
    emg_sec = raw.setdefault("emg", {}) if emg else None
    where = f"{origin}: " if origin else ""
    seen = {}
    for name, value in factors.items():
        check_factor(name, origin)
        head, _, tail = name.partition(".")
        key = f"{head}.{tail.upper()}" if head in ("shift_s", "gain", "hold") else name
        if key in seen:
            raise InputError(f"{where}factors.{cfgmod.shown(name)}: the same factor as factors.{seen[key]} "
                             f"(muscle names are matched in any case)")
        seen[key] = cfgmod.shown(name)
        if name in ("lungs.scale", "lungs.tilt_Pa_per_s") and not _finite(value):
            raise InputError(f"{where}factors.{name} = {cfgmod.shown_value(value)}: expected a finite number")
        if name in ("lungs.scale", "lungs.tilt_Pa_per_s"):
            lungs = raw.setdefault("lungs", {})
            try:
                p = lungs.get("pressure_Pa", cfgmod.DEFAULTS["lungs"]["pressure_Pa"])
                if name == "lungs.scale":
                    lungs["pressure_Pa"] = [[t, v * value] for t, v in p] if isinstance(p, list) else p * value
                else:
                    lungs["pressure_Pa"] = tilt_pressure(p, value, raw.get("duration_s"), origin)
            except (TypeError, ValueError, AttributeError, IndexError, OverflowError) as exc:
                if isinstance(exc, InputError):
                    raise
                raise InputError(f"{where}factors.{name}: the base's lungs.pressure_Pa is not a pressure (Pa) or "
                                 f"breakpoints [[t_s, Pa], ...]") from None
        elif name == "lungs.onset_s":
            raw.setdefault("lungs", {})["onset_s"] = value
        elif name == "lungs.pressure_Pa":
            raw.setdefault("lungs", {})["pressure_Pa"] = value
        elif head in ("shift_s", "gain", "hold"):
            m = tail.upper()
            if emg_sec is not None:
                emg_sec.setdefault({"shift_s": "delay_s", "gain": "gain", "hold": "hold"}[head], {})[m] = value
            elif head == "hold":
                raw.setdefault("activation", {})[m] = value
            else:
                raise InputError(f"{origin + ': ' if origin else ''}factors.{name}: time shifts and gains need an EMG base")
        elif head in ("glottis", "tract", "posture", "articulation"):
            raw.setdefault(head, {})[tail] = value
        elif head == "constriction":
            k, key = tail.split(".")
            cons = raw.get("constriction", [])
            cons = [cons] if isinstance(cons, dict) else cons
            if int(k) > len(cons):
                raise InputError(f"{origin + ': ' if origin else ''}factors.{name}: the base has {len(cons)} "
                                 f"[[constriction]] table(s)")
            cons[int(k) - 1][key] = value
            raw["constriction"] = cons
        else:
            raw[name] = value
    return raw


def _finite(value) -> bool:
    """Whether ``value`` is a real number a float can hold (not a bool, not a 400-digit integer)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    return abs(value) < 1e300 if isinstance(value, int) else math.isfinite(value)


def tilt_pressure(p, slope_Pa_per_s: float, duration_s=None, origin: str = ""):
    """The lung-pressure schedule ``p`` (breakpoints ``[[t_s, Pa], ...]`` or a constant) with a
    linear trend of ``slope_Pa_per_s`` added about the middle of its breakpoints' span, so the ramp
    steepens (or flattens) while its mean stays (the factor ``lungs.tilt_Pa_per_s``).  A constant
    pressure becomes a ramp over ``[0, duration_s]`` (which it then needs).  Nothing is clipped:
    a tilt that takes a breakpoint below 0 Pa is refused by the configuration's own range check."""
    where = f"{origin}: " if origin else ""
    if isinstance(p, list) and p and len(p) >= 2:
        t_mid = 0.5 * (float(p[0][0]) + float(p[-1][0]))
        return [[t, v + slope_Pa_per_s * (t - t_mid)] for t, v in p]
    if isinstance(p, list):  # one breakpoint: a constant
        p = p[0][1] if p else cfgmod.DEFAULTS["lungs"]["pressure_Pa"]
    if not isinstance(duration_s, (int, float)) or isinstance(duration_s, bool) or not duration_s > 0:
        raise InputError(f"{where}factors.lungs.tilt_Pa_per_s: a constant lung pressure is tilted over the run, "
                         f"which needs duration_s (or give lungs.pressure_Pa as breakpoints)")  # fmt: skip
    half = 0.5 * float(duration_s)
    return [[0.0, p - slope_Pa_per_s * half], [float(duration_s), p + slope_Pa_per_s * half]]


def emg_peaks(act) -> dict:
    """Peak times (s, from the first EMG sample) of PCA and of the adductors (TA, LCA) in a
    corpora.EmgActivation, the anchors of the sweep's onset and offset measures; recorded muscles
    only, peaks above 0.3 ({"pca": [], "adductor": []} without EMG)."""
    if act is None:
        return {"pca": [], "adductor": []}
    from ..measures import analysis

    t = act.t_s - act.t_s[0]
    return {
        "pca": analysis.peaks(t, act.activation["PCA"], min_height=0.3)[0] if "PCA" in act.envelope else [],
        "adductor": np.sort(np.concatenate([analysis.peaks(t, act.activation[m], min_height=0.3)[0]
                                            for m in ("TA", "LCA") if m in act.envelope] or [np.zeros(0)])),
    }  # fmt: skip


class Scenario:
    """One run: its source (synth.scenario.sources), its configuration table, and what they
    resolve to: the configuration (what run.json records), the activations and the model.

    Make one with a constructor (:meth:`bundled`, :meth:`from_files`, :meth:`from_config`,
    :meth:`from_activations`, :meth:`from_emg`, :meth:`replay`), or from a source:
    ``Scenario(source, raw, origin)``, or from what a source resolved to:
    :meth:`of`.  ``kind`` says which source it has: ``"config"``
    ([activation] constants or breakpoints), ``"activations"`` (arrays), ``"emg"`` (an EMG file,
    or a recording in memory)."""

    def __init__(self, source: sources.Source, raw: dict, origin: str = "", *, where: str | None = None,
                 resolved: sources.Resolved | None = None):  # fmt: skip
        """``where``: the origin the configuration is resolved under (default ``origin``);
        ``resolved``: what ``source`` already resolved ``raw`` to (:meth:`of`)."""
        r = resolved or source.resolve(plain_copy(raw), origin if where is None else where)
        self.source = source
        self._config = plain_copy(r.config)
        self._raw = plain_copy(r.raw)
        self.activation = r.activation  # None: from the configuration's [activation]; read-only arrays
        self.emg_recording = r.recording
        self._resolved = r
        self.emg_activation = r.emg
        self.origin = origin
        self._frozen = True

    @classmethod
    def of(cls, source: sources.Source, resolved: sources.Resolved, origin: str = "") -> Scenario:
        """The scenario of what ``source`` resolved to (synth.scenario.sources.open_run): the
        source is not called again."""
        return cls(source, resolved.raw, origin, resolved=resolved)

    @property
    def kind(self) -> str:
        return self.source.kind

    def __setattr__(self, name, value):
        if getattr(self, "_frozen", False):
            raise AttributeError(f"a Scenario is immutable (cannot set {name}); make a variant with with_factors()")
        object.__setattr__(self, name, value)

    def __delattr__(self, name):
        raise AttributeError(f"a Scenario is immutable (cannot delete {name})")

    def __repr__(self) -> str:
        c = self._config
        src = {"config": "activations from [activation]", "activations": "activation arrays",
               "emg": f"EMG {c.get('emg', {}).get('file', '')}"}[self.kind]  # fmt: skip
        return f"Scenario({src}; {c['duration_s']:g} s at {c['sample_rate_Hz']} Hz, vowel {c['vowel']!r}, seed {c['seed']})"

    # --- constructors ------------------------------------------------------------------------
    @classmethod
    def bundled(cls, *, config=None, channels=None, emg_kind=None, emg_rate=None) -> Scenario:
        """The bundled |hi-hi-hi-hi-hi| (a reconstruction of TH2007 Fig. 6's EMG) with its own
        configuration, or ``config`` (a TOML path or a table) instead."""
        return cls.of(*sources.open_run(config=config, bundled=True, channels=channels, emg_kind=emg_kind,
                                        emg_rate=emg_rate))  # fmt: skip

    @classmethod
    def from_files(cls, emg=None, config=None, *, channels=None, emg_kind=None, emg_rate=None,
                   max_duration_s=None, max_values=None) -> Scenario:  # fmt: skip
        """From an EMG file (CSV/TSV, WAV, MAT, EDF/BDF) with an optional configuration (TOML),
        or from a configuration alone (activations from its [activation]).  ``channels``,
        ``emg_kind`` and ``emg_rate`` are those of ``synth run``; an EMG recording longer than
        ``max_duration_s`` (s; None: no limit but the activation table's) is refused before it
        is processed, and so is one of more than ``max_values`` values (None:
        corpora.emg.MAX_EMG_VALUES; the studio's uploads pass lower limits)."""
        if emg is None:
            if config is None:
                raise InputError("Scenario.from_files: give emg (an EMG file), config (a TOML file), or both; "
                                 "Scenario.bundled() is the bundled case")  # fmt: skip
        return cls.of(*sources.open_run(emg, config, channels=channels, emg_kind=emg_kind, emg_rate=emg_rate,
                                        max_duration_s=max_duration_s, max_values=max_values))  # fmt: skip

    @classmethod
    def from_config(cls, config) -> Scenario:
        """From a configuration (a TOML path or a table; see synth.scenario.config), activations
        from its [activation] constants or breakpoints."""
        return cls.of(*sources.open_run(config=config))

    @classmethod
    def from_activations(cls, t_s, levels: dict, *, config=None) -> Scenario:
        """From activations given as arrays: times ``t_s`` (s, from 0, increasing) and for each
        muscle an array on those times or a constant, 0..1 (muscles not given are 0).  The run
        lasts the table's span unless the configuration gives ``duration_s``; its folder stores
        the table (activations.npz)."""
        raw, origin = sources.config_table(config)
        for k in ("activation", "emg"):
            if k in raw:
                raise InputError(f"{origin or 'configuration'}: [{k}] cannot be given with activation arrays")
        refuse_emg_table(raw, origin)
        act = sources.activation_table(t_s, levels)
        raw.setdefault("duration_s", float(act.t_s[-1]) if act.t_s.size > 1 else cfgmod.DEFAULTS["duration_s"])
        return cls(sources.ArraySource(act), raw, origin)

    @classmethod
    def from_emg(cls, recording: corpora.EmgRecording, *, config=None, channels=None, emg_kind=None) -> Scenario:
        """From an EMG recording in memory (a corpora.EmgRecording: channels, sample rate), with
        an optional configuration; its folder stores the recording (in emg.npz)."""
        if not isinstance(recording, corpora.EmgRecording):
            raise InputError(f"Scenario.from_emg: expected a corpora.EmgRecording, got {type(recording).__name__}")
        src = sources.EmgSource(recording=recording, channels=channels, emg_kind=emg_kind)
        return cls(src, *sources.config_table(config))

    @classmethod
    def replay(cls, run) -> Scenario:
        """The run recorded in a run folder (or its run.json), to repeat it exactly.

        run.json must be a regular file of at most :data:`MAX_RUN_JSON_BYTES`; the files it
        stores beside itself (activations.npz, a recording's emg.npz) are read only from inside
        its folder (a name that leads out of it, by ``..``, an absolute path or a symlink, is
        refused), only if regular files whose archive and arrays hold at most
        sources.MAX_STORED_BYTES (checked from the zip directory and the arrays' headers before
        anything is inflated); an EMG file it names elsewhere must be a regular file.  A run
        folder written before run.json had its "source" key replays by the old shapes
        (sources.source_of_run)."""
        path = Path(run)
        with sources._path_errors(path, "run folder"):
            if path.is_dir():
                path = path / "run.json"
        origin = cfgmod.shown(path)
        text = cfgmod.read_input(path, max_bytes=MAX_RUN_JSON_BYTES, what="run.json")
        try:
            prov = json.loads(text.decode("utf-8"))
            cfg = prov["config"]
        except RecursionError:
            raise InputError(f"{origin}: not a run.json written by synth run (nested too deeply)") from None
        except (ValueError, KeyError, TypeError):
            raise InputError(f"{origin}: not a run.json written by synth run (no 'config')") from None
        if not isinstance(cfg, dict):
            raise InputError(f"{origin}: 'config' is not a table")
        cfgmod.check_depth(cfg, f"{origin}: config")
        source, raw = sources.source_of_run(prov, path, origin)
        return cls(source, raw, origin, where=str(path) if source.kind == "emg" else None)

    # --- what it holds -----------------------------------------------------------------------
    @property
    def config(self) -> dict:
        """The resolved configuration (a copy: every default filled in, as run.json records it)."""
        return plain_copy(self._config)

    @cached_property
    def model(self):
        """The model (parameter objects, tubes, activation table), built once."""
        from ..engine import pipeline

        return pipeline.build_model(plain_copy(self._config), self.activation)

    @property
    def emg_peaks_s(self) -> dict:
        """:func:`emg_peaks` of this scenario's EMG."""
        return emg_peaks(self.emg_activation)

    # --- variants ----------------------------------------------------------------------------
    def with_factors(self, factors: dict) -> Scenario:
        """A variant with ``factors`` applied (see :func:`apply_factors`; e.g.
        ``{"lungs.scale": 1.2, "gain.TA": 0.8, "vowel": "aa"}``).  An EMG scenario's recording is
        processed again with the changed settings (the file is not read again)."""
        if not isinstance(factors, dict):
            raise InputError(f"with_factors: expected a table of factor = value, got {type(factors).__name__}")
        origin = self.origin or "scenario"
        raw = apply_factors(self._raw, factors, emg=self.kind == "emg", origin=origin)
        return self._variant(raw, factors)

    def with_articulation(self, textgrid, *, tier: str | None = None, table=None) -> Scenario:
        """A variant whose tract follows the phones of a Praat TextGrid (``synth run ...
        --articulation phones.TextGrid``): its vowel intervals become vowel breakpoints and its
        stops constrictions (synth.scenario.phones: the label table, ARPAbet and IPA, or a user
        ``table``), on the run's clock (t = 0 at the first EMG sample or activation breakpoint).
        The score replaces the configuration's vowel and [[constriction]] tables.  A phone tier
        of more intervals than the run's duration allows (synth.scenario.phones.max_intervals:
        1000 and 100 a second) is refused, as are vowels and stops outside [0, 3600] s, in
        messages that name the TextGrid."""
        from .phones import score_from_textgrid

        score = score_from_textgrid(textgrid, tier=tier, table=table, duration_s=self._config["duration_s"])
        raw = plain_copy(self._raw)
        raw["vowel"] = score["vowel"]
        raw["constriction"] = score["constriction"]
        return self._variant(raw, {})

    def _variant(self, raw: dict, factors: dict) -> Scenario:
        """This scenario with the configuration table ``raw`` (``factors``: those applied to it)."""
        source = self.source.with_settings(raw, factors)
        return Scenario(source, raw, self.origin, where=self.origin or "scenario")

    # --- running -----------------------------------------------------------------------------
    def synthesize(self, *, progress: bool | None = False, signals=None):
        """Run in memory: a synth.engine.pipeline.SynthesisResult (``res["p_out_Pa"]``,
        ``res.signals``, ``res.model``, the posture track at 1 kHz).  ``signals``: the keys to
        keep (default all of signals.npz's)."""
        from ..engine import pipeline

        return pipeline.synthesize_model(self.model, progress=progress, signals=signals)

    def engine(self, **kwargs):
        """A synth.engine.pipeline.Engine that steps this run block by block (inputs may change
        between blocks)."""
        from ..engine import pipeline

        return pipeline.Engine(self.model, **kwargs)

    def write(self, out, *, force: bool = False, progress: bool | None = None, threads: int | None = None,
              figure: bool = True) -> dict:
        """Write the run folder OUT (audio.wav, signals.npz, figure.png, run.json, and emg.npz or
        activations.npz where the inputs need them), atomically; an existing OUT only with
        ``force``.  ``threads``: 1 (serial), 2 (pipelined: the outputs written beside the
        synthesis), None (2 on two cores or more); the same files either way.  ``figure =
        False``: no figure.png.  Returns {"model", "timing", "full_scale_Pa", "config"}."""
        from .writing import write_run

        res = write_run(out, self._resolved.record, force=force, progress=progress, model=self.model,
                        threads=threads, figure=figure, source=self._resolved)  # fmt: skip
        res["config"] = self.config
        return res
