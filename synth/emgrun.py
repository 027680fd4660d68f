"""EMG in, voice out: ``synth run [EMG_FILE] [--config CONFIG.toml]``.

Without a file, the bundled |hi-hi-hi-hi-hi| case runs (``corpora/hihihi``: a reconstruction of
the EMG of TH2007 Fig. 6 and the paper's assumptions for IA and lung pressure).  The EMG is read
(``corpora.emg``), turned into activations (``corpora.processing``), and drives the posture model
from t = 0 at the first EMG sample; the outputs are those of ``synth run`` plus ``emg.npz`` (the
normalised envelopes and the activations at the processing rate) and ``emg_log.txt``.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

import corpora
import posture

from . import config as cfgmod
from .exceptions import InputError, translated


def load_inputs(emg_path=None, config_path=None, *, channels=None, emg_kind=None, emg_rate=None, raw=None,
                origin=""):
    """Resolve (config, recording, EmgActivation) for an EMG run; nothing is written.

    ``raw`` (a configuration mapping, e.g. from run.json) may stand in for ``config_path``."""
    bundled = emg_path is None
    emg_path = Path(emg_path) if emg_path is not None else corpora.HIHIHI_EMG
    if config_path is None and bundled and raw is None:
        config_path = corpora.HIHIHI_CONFIG
    raw = dict(raw or {})
    if config_path is not None:
        raw = cfgmod.read_toml(config_path)
        origin = str(config_path)
    if "activation" in raw:
        raise InputError(f"{origin}: [activation] cannot be given with an EMG file: the EMG sets the activations "
                         f"(use [emg] hold for muscles that were not recorded)")  # fmt: skip
    emg_cfg = cfgmod.resolve({"emg": raw.get("emg", {})}, origin).get("emg", {})
    if channels is not None:
        emg_cfg["channels"] = [c.strip() for c in channels.split(",")] if isinstance(channels, str) else list(channels)
    if emg_kind is not None:
        emg_cfg["kind"] = emg_kind
    if emg_rate is not None:
        emg_cfg["sample_rate_Hz"] = float(emg_rate)
    with translated():
        rec = corpora.read_emg(emg_path, sample_rate_Hz=emg_cfg.get("sample_rate_Hz"))
        lung_channel = raw.get("lungs", {}).get("channel") if isinstance(raw.get("lungs"), dict) else None
        act = corpora.activations(
            rec,
            mapping=emg_cfg.get("channels"),
            kind=emg_cfg.get("kind", "auto"),
            bandpass_Hz=tuple(emg_cfg.get("bandpass_Hz", corpora.processing.DEFAULTS["bandpass_Hz"])),
            envelope_lowpass_Hz=emg_cfg.get("envelope_lowpass_Hz", corpora.processing.DEFAULTS["envelope_lowpass_Hz"]),
            normalise=emg_cfg.get("normalise", "max"),
            mvc=emg_cfg.get("mvc"),
            delay_s=emg_cfg.get("delay_s"),
            gain=emg_cfg.get("gain"),
            hold=emg_cfg.get("hold"),
            rate_Hz=emg_cfg.get("rate_Hz", corpora.processing.DEFAULTS["rate_Hz"]),
            lung_channel=lung_channel,
        )
    raw = dict(raw)
    raw.setdefault("duration_s", round(act.duration_s, 6))
    if raw["duration_s"] > act.duration_s + 1e-9:
        raise InputError(f"{origin or 'configuration'}: duration_s = {raw['duration_s']} s is longer than the EMG "
                         f"({act.duration_s:.3f} s in {emg_path})")  # fmt: skip
    if act.lung_Pa is not None:
        t_rel = act.t_s - act.t_s[0]
        raw["lungs"] = {k: v for k, v in raw["lungs"].items() if k != "channel"}
        raw["lungs"]["pressure_Pa"] = [[float(a), float(b)] for a, b in zip(t_rel, act.lung_Pa)]
    raw["emg"] = emg_cfg
    cfg = cfgmod.resolve(raw, origin)
    cfg["emg"] = {**emg_cfg, "file": str(emg_path), "bundled_reconstruction": bundled}
    if act.lung_Pa is not None:
        cfg["lungs"]["channel"] = lung_channel
    return cfg, rec, act


def _sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def replay_inputs(run_json) -> tuple:
    """(config, activation or None) to repeat the run recorded in ``run_json`` exactly."""
    import json

    path = Path(run_json)
    try:
        prov = json.loads(path.read_text(encoding="utf-8"))
        cfg = prov["config"]
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (OSError, ValueError, KeyError, TypeError):
        raise InputError(f"{path}: not a run.json written by synth run (no 'config')") from None
    if not isinstance(cfg, dict):
        raise InputError(f"{path}: 'config' is not a table")
    if "emg" not in cfg or "file" not in cfg.get("emg", {}):
        return cfgmod.resolve(cfg, str(path)), None
    emg = dict(cfg["emg"])
    emg_file = Path(emg.pop("file"))
    bundled = emg.pop("bundled_reconstruction", False)
    want = prov.get("emg_input", {}).get("sha256")
    if not emg_file.exists():
        raise InputError(f"{path}: the EMG file of the run, {emg_file}, is not there")
    if want and _sha256(emg_file) != want:
        raise InputError(f"{path}: the EMG file {emg_file} has changed since the run (sha256 differs)")
    raw = {k: v for k, v in cfg.items() if k not in ("emg", "activation")}  # the EMG sets the activations
    raw["emg"] = emg
    if "channel" in raw.get("lungs", {}):
        raw["lungs"] = {k: v for k, v in raw["lungs"].items() if k != "pressure_Pa"}
    c, _, act = load_inputs(emg_file, raw=raw, origin=str(path))
    c["emg"]["bundled_reconstruction"] = bundled
    return c, act


def activation_table(act) -> posture.Activation:
    t = act.t_s - act.t_s[0]
    return posture.Activation.from_arrays(t, **act.activation)


def run(out, emg_path=None, config_path=None, *, channels=None, emg_kind=None, emg_rate=None, force=False,
        progress=None, echo=print) -> dict:
    """Write an EMG-driven run to OUT (see the module docstring)."""
    cfg, rec, act = load_inputs(emg_path, config_path, channels=channels, emg_kind=emg_kind, emg_rate=emg_rate)
    for line in act.log:
        echo(line)
    return write_emg_run(out, cfg, act, rec=rec, force=force, progress=progress)


def write_emg_run(out, cfg, act, *, rec=None, force=False, progress=None) -> dict:
    from . import output

    digest = _sha256(cfg["emg"]["file"])
    if rec is None:
        with translated():
            rec = corpora.read_emg(cfg["emg"]["file"], sample_rate_Hz=cfg["emg"].get("sample_rate_Hz"))
    t_rel = act.t_s - act.t_s[0]

    def extra_files(tmp: Path):
        arrays = {"t_s": t_rel}
        for m, e in act.envelope.items():
            arrays[f"envelope_{m}"] = e
        for m, a in act.activation.items():
            arrays[f"activation_{m}"] = a
        np.savez(tmp / "emg.npz", **arrays)
        (tmp / "emg_log.txt").write_text("\n".join(act.log) + "\n", encoding="utf-8")

    title = "EMG: " + Path(cfg["emg"]["file"]).name
    if cfg["emg"].get("bundled_reconstruction"):
        title += " (RECONSTRUCTED from TH2007 Fig. 6, not a recording)"
    fig_extra = {"envelopes": {m: (t_rel, e) for m, e in act.envelope.items()}, "title": title}
    res = output.write_run(
        out, cfg, force=force, progress=progress, activation=activation_table(act), extra_files=extra_files,
        extra_provenance={"emg_input": {"file": cfg["emg"]["file"], "sha256": digest, "channels": list(rec.channels),
                                        "sample_rate_Hz": rec.sr_Hz, "t0_s": rec.t0_s, "kinds": act.kind,
                                        "held": act.held, "log": act.log}},
        figure_extra=fig_extra,
    )  # fmt: skip
    res["config"] = cfg
    return res
