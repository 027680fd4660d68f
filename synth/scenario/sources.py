"""The sources at the head of a run: where its activations come from.

Each kind of input is one source: :class:`ConfigSource` (the configuration's [activation]
constants or breakpoints), :class:`ArraySource` (activations given as arrays) and
:class:`EmgSource` (an EMG file, or a recording in memory).  A source resolves a configuration
table to a :class:`Resolved`: the resolved configuration, the activations, what run.json records
and the files the run folder stores; and it comes back from a run folder
(:func:`source_of_run`), so ``synth run --replay`` repeats the run.

An EMG file is read once: its bytes are read and hashed in one pass (corpora.formats.open_bytes)
and parsed from memory, so run.json's sha256 is of the bytes the run used.  A variant of an EMG
run (``Scenario.with_factors``) processes the recording already parsed again; no file is read.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import math
import os
import stat
import struct
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar, Protocol

import numpy as np

import corpora
import corpora.files
import posture

from . import config as cfgmod
from ..exceptions import InputError, translated
from ..results.io import sha256

#: file of a run made from activation arrays (t_s and activation_<MUSCLE>), in its run folder
ACTIVATIONS_FILE = "activations.npz"
#: ``emg.file`` of a run made from a recording in memory: the recording is stored in the run
#: folder's emg.npz (arrays ``recording``, ``recording_channels``, ``recording_sr_Hz``,
#: ``recording_t0_s``), and ``--replay`` reads it from there
STORED_RECORDING = "emg.npz"
#: the most breakpoints of a lung-pressure channel that run.json holds itself (about 0.7 MB):
#: a longer table is stored in emg.npz (``lung_t_s``, ``lung_Pa``) and run.json names it
MAX_INLINE_BREAKPOINTS = 10_000
#: the most a replay's stored file (activations.npz, emg.npz) may hold, as its archive and as the
#: arrays its members declare (bytes): the longest recording an EMG run reads (50 million values,
#: corpora's MAX_EMG_VALUES, 400 MB as float64) with its 1-kHz envelopes and activations of an hour
MAX_STORED_BYTES = 768_000_000
#: the most members a stored .npz may have (np.savez writes one per array: a run's have at most 25)
MAX_NPZ_MEMBERS = 1000


@dataclass(frozen=True)
class Resolved:
    """What a source gives the scenario: everything a run needs from its inputs, as values (the
    run folder's sink writes the files; the source is not called again)."""

    config: dict  # the resolved configuration
    raw: dict  # the configuration table a variant starts from
    activation: posture.Activation | None  # None: the configuration's [activation]; read-only arrays
    record: dict  # run.json's "config"
    provenance: dict = field(default_factory=dict)  # run.json's keys of the source
    stored: dict = field(default_factory=dict)  # the run folder's .npz files: name -> {array name: array}
    texts: dict = field(default_factory=dict)  # the run folder's text files: name -> text
    #: provenance key -> the stored file whose SHA-256, once written, is that table's "sha256"
    digests: dict = field(default_factory=dict)
    emg: corpora.EmgActivation | None = None
    recording: corpora.EmgRecording | None = None  # read-only arrays


class Source(Protocol):
    """One kind of input of a run."""

    kind: ClassVar[str]

    def resolve(self, raw: dict, origin: str) -> Resolved: ...

    def with_settings(self, raw: dict, factors: dict) -> Source: ...

    @classmethod
    def from_run(cls, prov: dict, path: Path, origin: str) -> tuple[Source, dict]: ...


def read_only_activation(act):
    """``act`` if its arrays are read-only, else a copy whose arrays are (a scenario's, which its
    variants share)."""
    if act is None or not (act.t_s.flags.writeable or act.values.flags.writeable):
        return act
    t, v = np.array(act.t_s), np.array(act.values)
    t.setflags(write=False)
    v.setflags(write=False)
    return posture.Activation(t, v)


def read_only_recording(rec):
    """``rec`` if its samples are read-only, else a copy whose samples are."""
    if rec is None or not rec.data.flags.writeable:
        return rec
    d = np.array(rec.data)
    d.setflags(write=False)
    return dataclasses.replace(rec, data=d)


def config_table(config) -> tuple[dict, str]:
    """(the configuration table, its origin) of ``config``: None (an empty table), a table (a
    copy), or a TOML path."""
    if config is None:
        return {}, ""
    if isinstance(config, dict):
        cfgmod.check_depth(config, "config")
        return cfgmod.plain_copy(config), ""
    if isinstance(config, (str, Path)):
        return cfgmod.read_toml(config), cfgmod.shown(config)
    raise InputError(f"config: expected a TOML path or a table, got {type(config).__name__}")


def refuse_emg_table(raw: dict, origin: str = "") -> None:
    """An InputError if a run without EMG carries an [emg] table or a [lungs] channel (either
    would be ignored)."""
    if "emg" in raw:
        raise InputError(f"{origin or 'configuration'}: [emg] is for an EMG file, and this run has none (give the "
                         f"file: synth run EMG_FILE --config ..., Scenario.from_files(emg=..., config=...))")  # fmt: skip
    if isinstance(raw.get("lungs"), dict) and "channel" in raw["lungs"]:
        raise InputError(f"{origin or 'configuration'}: lungs.channel names a channel of an EMG file, and this run "
                         f"has none (give the file, or the pressure as lungs.pressure_Pa)")  # fmt: skip


def open_run(emg=None, config=None, *, bundled: bool = False, **options) -> tuple[Source, Resolved, str]:
    """(the source, what it resolves to, the configuration's origin) of a run: the bundled EMG
    (``bundled``: its own configuration unless ``config``), an EMG file ``emg`` with an optional
    configuration ``config`` (a TOML path or a table), or a configuration alone (activations
    from its [activation]).  ``options`` are :class:`EmgSource`'s keywords (channels, emg_kind,
    emg_rate: those of ``synth run``; max_duration_s, max_values: limits of the EMG read); None
    is not given.  The constructors of synth.scenario.core.Scenario and ``synth
    run`` open their inputs here."""
    options = {k: v for k, v in options.items() if v is not None}
    raw, origin = config_table(config)
    if bundled:
        if config is None:
            raw, origin = cfgmod.read_toml(corpora.HIHIHI_CONFIG), str(corpora.HIHIHI_CONFIG)
        src = EmgSource(**options)
    elif emg is None:
        if options:
            raise InputError(f"{' and '.join(options)}: given without an EMG file (they set how one is read)")
        src = ConfigSource()
        r = src.resolve(cfgmod.plain_copy(raw), origin)
        refuse_emg_table(raw, origin)
        return src, r, origin
    else:
        src = EmgSource(emg, **options)
    return src, src.resolve(cfgmod.plain_copy(raw), origin), origin


def _source_key(kind: str) -> dict:
    return {"source": {"kind": kind}}


class ConfigSource:
    """The activations of the configuration's [activation] constants or breakpoints."""

    kind = "config"

    def resolve(self, raw: dict, origin: str) -> Resolved:
        cfg = cfgmod.resolve(raw, origin)
        return Resolved(cfg, raw, None, cfg, _source_key(self.kind))

    def with_settings(self, raw: dict, factors: dict) -> ConfigSource:
        return self

    @classmethod
    def from_run(cls, prov: dict, path: Path, origin: str) -> tuple[ConfigSource, dict]:
        return cls(), prov["config"]


class ArraySource:
    """Activations given as arrays (a posture.Activation), stored in the run folder as
    activations.npz."""

    kind = "activations"

    def __init__(self, activation: posture.Activation):
        self.activation = activation

    def resolve(self, raw: dict, origin: str) -> Resolved:
        cfg = cfgmod.resolve(raw, origin)
        act = self.activation = read_only_activation(self.activation)  # copied once, shared by the variants
        cols = {f"activation_{m}": act.values[:, i] for i, m in enumerate(posture.MUSCLES)}
        prov = {"activation_input": {"file": ACTIVATIONS_FILE, "sha256": None}, **_source_key(self.kind)}
        record = dict(cfg, activation=ACTIVATIONS_FILE)  # run.json: the table beside it, not [activation]
        return Resolved(cfg, raw, act, record, prov, {ACTIVATIONS_FILE: {"t_s": act.t_s, **cols}},
                        digests={"activation_input": ACTIVATIONS_FILE})  # fmt: skip

    def with_settings(self, raw: dict, factors: dict) -> ArraySource:
        held = {n.split(".", 1)[1].upper(): v for n, v in factors.items() if n.startswith("hold.")}
        raw.pop("activation", None)
        if not held:
            return self
        vals = self.activation.values.copy()
        for m, v in held.items():
            vals[:, posture.MUSCLES.index(m)] = float(v)
        return ArraySource(activation_table(self.activation.t_s, {m: vals[:, i] for i, m in enumerate(posture.MUSCLES)}))

    @classmethod
    def from_run(cls, prov: dict, path: Path, origin: str) -> tuple[ArraySource, dict]:
        stored = prov.get("activation_input")
        if not isinstance(stored, dict):
            raise InputError(f"{origin}: activation_input is not a table")
        table = _stored_npz(path.parent, stored.get("file"), "activations", origin)
        data = table.read_bytes()
        if stored.get("sha256") and hashlib.sha256(data).hexdigest() != stored["sha256"]:
            raise InputError(f"{origin}: {cfgmod.shown(table)} has changed since the run (sha256 differs)")
        try:
            with np.load(io.BytesIO(data)) as z, translated():
                act = posture.Activation.from_arrays(z["t_s"], **{m: z[f"activation_{m}"] for m in posture.MUSCLES})
        except (KeyError, ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
            if isinstance(exc, InputError):
                raise
            raise InputError(f"{origin}: {cfgmod.shown(table)} holds no stored activations (t_s, "
                             f"activation_{posture.MUSCLES[0]}, ...)") from None  # fmt: skip
        return cls(act), {k: v for k, v in prov["config"].items() if k != "activation"}


class EmgSource:
    """An EMG file (its bytes, read once, and their sha256) or a recording in memory, with the
    command line's overrides of its [emg] settings (``channels``, ``emg_kind``, ``emg_rate``) and
    the limits a caller sets on its length (``max_duration_s``, ``max_values``)."""

    kind = "emg"

    def __init__(self, path=None, *, recording=None, data=None, sha=None, bundled=None, channels=None,
                 emg_kind=None, emg_rate=None, max_duration_s=None, max_values=None):  # fmt: skip
        self.bundled = (path is None and recording is None) if bundled is None else bundled
        self.path = Path(path) if path is not None else corpora.HIHIHI_EMG if recording is None else None
        self.recording, self.data, self.sha = recording, data, sha
        self.channels, self.emg_kind, self.emg_rate = channels, emg_kind, emg_rate
        self.max_duration_s, self.max_values = max_duration_s, max_values

    def _bytes(self, sample_rate_Hz=None) -> tuple[bytes, str]:
        if self.data is None:
            limit = {} if self.max_values is None else {"max_values": self.max_values}
            with translated():
                self.data, self.sha = corpora.formats.open_bytes(self.path, sample_rate_Hz=sample_rate_Hz,
                                                                 max_duration_s=self.max_duration_s, **limit)  # fmt: skip
        return self.data, self.sha

    def resolve(self, raw: dict, origin: str) -> Resolved:
        if "activation" in raw:
            raise InputError(f"{origin or 'configuration'}: [activation] cannot be given with an EMG file: the EMG "
                             f"sets the activations (use [emg] hold for muscles that were not recorded)")  # fmt: skip
        # the configuration's [emg] is checked as the file's, each command-line override as itself
        ch = self.channels
        ch = None if ch is None else [c.strip() for c in ch.split(",")] if isinstance(ch, str) else list(ch)
        overrides = (("--channels", "channels", ch), ("--emg-kind", "kind", self.emg_kind),
                     ("--emg-rate", "sample_rate_Hz", self.emg_rate))  # fmt: skip
        changes = {key: cfgmod.emg_setting(key, value, option) for option, key, value in overrides if value is not None}
        processing = dataclasses.replace(cfgmod.emg_processing(raw.get("emg", {}), origin), **changes)
        emg_cfg = processing.to_table()
        with translated():
            rec = self.recording
            if rec is None:
                limit = {} if self.max_values is None else {"max_values": self.max_values}
                data = self._bytes(processing.sample_rate_Hz)[0]
                rec = corpora.formats.read_bytes(self.path, data, sample_rate_Hz=processing.sample_rate_Hz,
                                                 max_duration_s=self.max_duration_s, **limit)  # fmt: skip
                rec.data.setflags(write=False)  # the source's own: read-only in place, not copied
            else:
                corpora.emg.check_duration(rec.path, rec.n, rec.sr_Hz, self.max_duration_s)
            # one recording, read-only, held by the source and the scenario alike (a caller's is copied)
            rec = self.recording = read_only_recording(rec)
            lung_channel = raw.get("lungs", {}).get("channel") if isinstance(raw.get("lungs"), dict) else None
            act = corpora.activations(rec, processing, lung_channel=lung_channel)
        given = raw
        raw = dict(raw)
        raw.setdefault("duration_s", round(act.duration_s, 6))
        if raw["duration_s"] > act.duration_s + 1e-9:
            raise InputError(f"{origin or 'configuration'}: duration_s = {raw['duration_s']} s is longer than the EMG "
                             f"({act.duration_s:.3f} s in {rec.path})")  # fmt: skip
        if act.lung_Pa is not None:
            t_rel, lung = act.t_s - act.t_s[0], act.lung_Pa
            if t_rel.size > MAX_INLINE_BREAKPOINTS and isinstance(raw["duration_s"], (int, float)):
                # a long channel: its breakpoints only as far as the run goes (and a second on), which
                # interpolate to the same pressures (issue 35: 3000 s of a 50-Hz channel were 3 million
                # breakpoints in memory, several times over, and in run.json)
                k = int(np.searchsorted(t_rel, float(raw["duration_s"]) + 1.0)) + 1
                t_rel, lung = t_rel[:k], lung[:k]
            raw["lungs"] = {k: v for k, v in raw["lungs"].items() if k != "channel"}
            raw["lungs"]["pressure_Pa"] = [[float(a), float(b)] for a, b in zip(t_rel, lung)]
        raw["emg"] = emg_cfg
        cfg = cfgmod.resolve(raw, origin)
        stored = self.path is None
        cfg["emg"] = {**emg_cfg, "file": STORED_RECORDING if stored else str(self.path),
                      "bundled_reconstruction": self.bundled}  # fmt: skip
        if act.lung_Pa is not None:
            cfg["lungs"]["channel"] = lung_channel
        variant_raw = dict(given, emg={k: v for k, v in emg_cfg.items()})
        return self._resolved(cfg, variant_raw, rec, act)

    def _resolved(self, cfg: dict, raw: dict, rec, act) -> Resolved:
        stored = self.path is None
        t_rel = act.t_s - act.t_s[0]
        record = dict(cfg, activation=f"from the EMG ({STORED_RECORDING})")  # run.json: not the [activation] defaults
        lung_table = None
        pressure = cfg.get("lungs", {}).get("pressure_Pa")
        if "channel" in cfg.get("lungs", {}) and isinstance(pressure, list) and len(pressure) > MAX_INLINE_BREAKPOINTS:
            # run.json stays small: a long lung-pressure table goes to emg.npz, and run.json names it
            # (--replay takes the pressure from the EMG channel again, not from run.json)
            lung_table = np.asarray(pressure, dtype=np.float64)
            record["lungs"] = dict(cfg["lungs"], pressure_Pa=f"from the EMG channel {cfg['lungs']['channel']!r} "
                                                             f"({STORED_RECORDING}: lung_t_s, lung_Pa)")  # fmt: skip
        arrays = {"t_s": t_rel}
        for m, e in act.envelope.items():
            arrays[f"envelope_{m}"] = e
        for m, a in act.activation.items():
            arrays[f"activation_{m}"] = a
        if lung_table is not None:  # the lung pressure's breakpoints, which run.json names
            arrays.update(lung_t_s=lung_table[:, 0], lung_Pa=lung_table[:, 1])
        if stored:  # the recording itself, for --replay
            arrays.update(recording=rec.data, recording_channels=np.array(rec.channels), recording_sr_Hz=rec.sr_Hz,
                          recording_t0_s=rec.t0_s, recording_path=np.array(rec.path))  # fmt: skip
        prov = {"emg_input": {"file": cfg["emg"]["file"], "sha256": None if stored else self.sha,
                              "channels": list(rec.channels), "sample_rate_Hz": rec.sr_Hz, "t0_s": rec.t0_s,
                              "kinds": act.kind, "held": act.held, "log": act.log}}  # fmt: skip
        if cfg["emg"].get("mvc_file"):  # the MVC trial the run was normalised by, and the MVC it gave
            prov["emg_input"]["mvc_file"] = {"file": cfg["emg"]["mvc_file"], "sha256": sha256(cfg["emg"]["mvc_file"]),
                                             "mvc": dict(getattr(act, "mvc", {}))}  # fmt: skip
        table = posture.Activation.from_arrays(t_rel, **act.activation)  # (the figure reads emg.npz: synth.products.figure)
        table.t_s.setflags(write=False)  # made here: read-only in place, not copied
        table.values.setflags(write=False)
        return Resolved(cfg, raw, table, record, {**prov, **_source_key(self.kind)},
                        {STORED_RECORDING: arrays}, {"emg_log.txt": "\n".join(act.log) + "\n"},
                        {"emg_input": STORED_RECORDING} if stored else {}, act, rec)  # fmt: skip

    def with_settings(self, raw: dict, factors: dict) -> EmgSource:
        """The same recording (parsed once), its [emg] settings from ``raw``: nothing is read."""
        return EmgSource(self.path, recording=self.recording, data=self.data, sha=self.sha, bundled=self.bundled)

    @classmethod
    def from_run(cls, prov: dict, path: Path, origin: str) -> tuple[EmgSource, dict]:
        """The EMG run recorded in ``prov`` (run.json at ``path``): from its EMG file, checked
        against its sha256 as it is read, or from the recording stored in the run folder."""
        cfg = prov["config"]
        emg = dict(cfg["emg"])
        name = emg.pop("file")
        if not isinstance(name, str):
            raise InputError(f"{origin}: config.emg.file = {cfgmod.shown_value(name)}: expected a file name")
        bundled = emg.pop("bundled_reconstruction", False)
        want = prov.get("emg_input", {}).get("sha256")
        if name == STORED_RECORDING:
            npz = _stored_npz(path.parent, name, "EMG recording", origin)
            src = cls(recording=stored_recording(npz, want), bundled=bundled)
        else:
            _regular_input(name, "EMG file of the run", origin)
            if not Path(name).exists():
                raise InputError(f"{path}: the EMG file of the run, {Path(name)}, is not there")
            src = cls(name, bundled=bundled)
            if want and src._bytes()[1] != want:
                raise InputError(f"{path}: the EMG file {Path(name)} has changed since the run (sha256 differs)")
        mvc = prov.get("emg_input", {}).get("mvc_file")
        if isinstance(mvc, dict) and isinstance(mvc.get("file"), str):  # the MVC trial, as the EMG file
            mvc_file = Path(mvc["file"])
            if not mvc_file.is_file():
                raise InputError(f"{path}: the MVC trial of the run, {mvc_file}, is not there")
            if mvc.get("sha256") and sha256(mvc_file) != mvc["sha256"]:
                raise InputError(f"{path}: the MVC trial {mvc_file} has changed since the run (sha256 differs)")
        raw = {k: v for k, v in cfg.items() if k not in ("emg", "activation")}  # the EMG sets the activations
        raw["emg"] = emg
        if "channel" in raw.get("lungs", {}):
            raw["lungs"] = {k: v for k, v in raw["lungs"].items() if k != "pressure_Pa"}
        return src, raw


class _path_errors:
    """A context in which a file-system error on ``path`` (a NUL byte in its name, a name too
    long) is an InputError naming it."""

    def __init__(self, path, what: str):
        self.path, self.what = path, what

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        if kind is not None and issubclass(kind, (OSError, ValueError)) and not issubclass(kind, InputError):
            why = exc.strerror if isinstance(exc, OSError) and exc.strerror else "a NUL byte in its name"
            raise InputError(f"{cfgmod.shown(self.path)}: cannot read the {self.what} ({why})") from None
        return False


def _regular_input(name: str, what: str, origin: str) -> None:
    """An InputError (naming run.json, ``origin``) unless ``name`` is a regular file; a missing
    one is left to the caller's own message."""
    try:
        st = os.stat(name)
    except FileNotFoundError:
        return
    except (OSError, ValueError) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else "a NUL byte in its name"
        raise InputError(f"{origin}: the {what}, {cfgmod.shown(name)}, cannot be read ({why})") from None
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"{origin}: the {what}, {cfgmod.shown(name)}, is not a regular file (a device, a FIFO, a "
                         f"socket or a folder)")


def _stored_file(folder: Path, name, what: str, origin: str) -> Path:
    """The file ``name`` stored in the run folder ``folder``, resolved: a relative name inside
    the folder (symlinks followed), a regular file of at most MAX_STORED_BYTES; else an
    InputError naming run.json (``origin``)."""
    if not isinstance(name, str) or not name:
        raise InputError(f"{origin}: the {what} of the run: file = {cfgmod.shown_value(name)}, expected the name of a "
                         f"file in the run folder")
    with _path_errors(name, f"{what} of the run"):
        base = folder.resolve()
        target = (base / name).resolve()
    if Path(name).is_absolute() or not target.is_relative_to(base) or target == base:
        raise InputError(f"{origin}: the stored {what} file {cfgmod.shown(name)} is outside the run folder (a "
                         f"replay reads stored files from inside {cfgmod.shown(folder)} only)")
    if not target.exists():
        raise InputError(f"{origin}: the {what} of the run, {cfgmod.shown(target)}, is not there")
    try:
        corpora.files.check_regular(target, max_bytes=MAX_STORED_BYTES, what=f"{what} of the run")
    except corpora.ParameterError as exc:
        raise InputError(f"{origin}: {str(exc).replace(str(target), cfgmod.shown(target), 1)}") from None
    return target


def _zip_directory(f, size: int) -> tuple:
    """(entries, directory bytes) from a zip file's end-of-central-directory record, or None
    where there is none (read from the last 64 kB, before zipfile parses the directory)."""
    tail = min(size, 22 + 65535)
    f.seek(size - tail)
    data = f.read(tail)
    k = data.rfind(b"PK\x05\x06")
    if k < 0 or len(data) - k < 22:
        return None
    _, _, _, _, entries, dir_size, _, _ = struct.unpack("<4sHHHHIIH", data[k:k + 22])
    return entries, dir_size


def _stored_npz(folder: Path, name, what: str, origin: str) -> Path:
    """:func:`_stored_file` for an .npz, whose zip directory and arrays' headers are checked
    before np.load inflates anything: at most MAX_NPZ_MEMBERS members, each inflating to its
    declared size at most, the arrays declaring at most MAX_STORED_BYTES in all and none more
    than its member holds (a zip bomb, or a header that declares GBs, is refused unread)."""
    path = _stored_file(folder, name, what, origin)
    shown = cfgmod.shown(path)
    total = 0
    try:
        with open(path, "rb") as f:
            found = _zip_directory(f, os.fstat(f.fileno()).st_size)
            if found is None:
                raise InputError(f"{origin}: {shown}: not an .npz archive (no zip directory)")
            entries, dir_size = found
            if entries > MAX_NPZ_MEMBERS or dir_size > MAX_NPZ_MEMBERS * 1024:
                raise InputError(f"{origin}: {shown}: its zip directory declares {entries} members in {dir_size} "
                                 f"bytes, over the limit of {MAX_NPZ_MEMBERS} members")
            f.seek(0)
            with zipfile.ZipFile(f) as zf:
                for info in zf.infolist():
                    total += info.file_size
                    if total > MAX_STORED_BYTES:
                        raise InputError(f"{origin}: {shown}: its members inflate to more than {MAX_STORED_BYTES} "
                                         f"bytes (member {cfgmod.shown(info.filename)} declares {info.file_size}), "
                                         f"over the limit for a stored file (MAX_STORED_BYTES)")
                    if not info.filename.endswith(".npy"):
                        continue
                    with zf.open(info) as m:
                        version = np.lib.format.read_magic(m)
                        read = {(1, 0): np.lib.format.read_array_header_1_0,
                                (2, 0): np.lib.format.read_array_header_2_0}.get(version)  # fmt: skip
                        if read is None:
                            raise ValueError(f"npy format {version}")
                        shape, _, dtype = read(m)
                    if dtype.kind not in "fiubU" or dtype.hasobject:  # U: a stored recording's channel names
                        raise InputError(f"{origin}: {shown}: member {cfgmod.shown(info.filename)} holds {dtype} "
                                         f"values; a stored table holds real numbers and names")  # fmt: skip
                    nbytes = math.prod(shape) * dtype.itemsize
                    if nbytes > info.file_size:
                        raise InputError(f"{origin}: {shown}: member {cfgmod.shown(info.filename)} declares an array "
                                         f"of {nbytes} bytes {tuple(shape)} in {info.file_size} bytes (a damaged or "
                                         f"forged archive)")
    except InputError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, struct.error, NotImplementedError, RuntimeError) as exc:
        # RuntimeError: zipfile's "encrypted, password required" (a flag set in a member's header)
        raise InputError(f"{origin}: {shown}: not a readable .npz archive ({exc})") from None
    return path


SOURCES: dict[str, type] = {"config": ConfigSource, "activations": ArraySource, "emg": EmgSource}


def source_of_run(prov: dict, path: Path, origin: str) -> tuple[Source, dict]:
    """(the source, the configuration table) of the run that run.json ``prov`` at ``path``
    records: by its "source" key, else (a folder written before the key) by the old shapes
    (config.emg.file: an EMG run; an activation_input table: arrays; else the configuration)."""
    kind = prov.get("source", {}).get("kind") if isinstance(prov.get("source"), dict) else None
    if kind is None:
        emg = prov["config"].get("emg")
        kind = "emg" if isinstance(emg, dict) and "file" in emg else "activations" if prov.get("activation_input") else "config"
    if kind not in SOURCES:
        raise InputError(f"{origin}: source.kind = {cfgmod.shown_value(kind)}: expected one of {', '.join(SOURCES)}")
    return SOURCES[kind].from_run(prov, path, origin)


def stored_recording(path: Path, sha: str | None = None) -> corpora.EmgRecording:
    """The EMG recording a run made in memory stored in ``path`` (its folder's emg.npz), checked
    against ``sha``, the SHA-256 run.json recorded, as it is read."""
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise InputError(f"{path}: the EMG recording of the run is not there") from None
    if sha and hashlib.sha256(data).hexdigest() != sha:
        raise InputError(f"{path}: has changed since the run (sha256 differs)")
    try:
        with np.load(io.BytesIO(data)) as z:
            return corpora.EmgRecording(z["recording"], tuple(str(c) for c in z["recording_channels"]),
                                        float(z["recording_sr_Hz"]), float(z["recording_t0_s"]),
                                        path=str(z["recording_path"]) if "recording_path" in z.files else str(path))  # fmt: skip
    except (KeyError, ValueError, OSError):
        raise InputError(f"{path}: holds no stored EMG recording (recording, recording_channels, ...)") from None


def activation_table(t_s, levels: dict) -> posture.Activation:
    """A posture.Activation from times and per-muscle arrays or constants, with errors that name
    the muscle and the value."""
    if not isinstance(levels, dict):
        raise InputError(f"activation levels: expected a table muscle -> array or level, got {type(levels).__name__}")
    t = np.asarray(t_s, dtype=np.float64)
    if t.ndim != 1 or t.size < 1:
        raise InputError(f"activation t_s: expected a 1-D array of times (s), got shape {t.shape}")
    if not np.all(np.isfinite(t)) or t[0] != 0.0 or np.any(np.diff(t) <= 0):
        raise InputError("activation t_s: times must be finite, start at 0 s and increase")
    cols = {}
    for name, v in levels.items():
        m = str(name).upper()
        if m not in posture.MUSCLES:
            raise InputError(f"activation {name!r}: unknown muscle; muscles are {', '.join(posture.MUSCLES)}")
        a = np.broadcast_to(np.asarray(v, dtype=np.float64), t.shape) if np.ndim(v) == 0 else np.asarray(v, np.float64)
        if a.shape != t.shape:
            raise InputError(f"activation {m}: {a.size} values for {t.size} times")
        bad = ~(np.isfinite(a) & (a >= 0.0) & (a <= 1.0))
        if bad.any():
            i = int(np.argmax(bad))
            raise InputError(f"activation {m} = {float(a[i]):g} at t = {t[i]:g} s is outside the allowed range [0, 1]")
        cols[m] = np.array(a)
    with translated():
        return posture.Activation.from_arrays(t, **cols)
