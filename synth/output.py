"""``synth run`` outputs: audio.wav, signals.npz, figure.png, run.json, written atomically.

Signals are streamed block by block into memory-mapped ``.npy`` files inside the temporary
output folder and zipped (uncompressed) into ``signals.npz`` at the end, so memory stays bounded
for long runs; the folder only becomes ``OUT`` once everything is written.
"""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import numpy as np
import soundfile as sf

from .io import atomic_output_folder, write_json
from .pipeline import SIGNAL_KEYS, build_model, run
from .provenance import provenance

#: audio.wav is scaled so that its peak sits at -1 dBFS; the scale is recorded in run.json.
PEAK_DBFS = -1.0


class DiskSink:
    """Streams each signal into ``folder/<key>.npy`` (memory-mapped)."""

    def __init__(self, folder: Path, n: int):
        self.folder = Path(folder)
        self.n = n
        self.maps = {
            k: np.lib.format.open_memmap(self.folder / f"{k}.npy", mode="w+", dtype=np.float64, shape=(n,))
            for k in SIGNAL_KEYS
        }

    def write(self, i0: int, block: dict) -> None:
        m = block["t_s"].size
        for k in SIGNAL_KEYS:
            self.maps[k][i0:i0 + m] = block[k]

    def __getitem__(self, key):
        return self.maps[key]

    def close_into_npz(self, path: Path) -> None:
        for m in self.maps.values():
            m.flush()
        self.maps = {}
        with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as z:
            for k in SIGNAL_KEYS:
                src = self.folder / f"{k}.npy"
                info = zipfile.ZipInfo(f"{k}.npy", date_time=(1980, 1, 1, 0, 0, 0))  # reproducible bytes
                with open(src, "rb") as fi, z.open(info, "w", force_zip64=True) as fo:
                    shutil.copyfileobj(fi, fo, 1 << 20)
                src.unlink()


def write_wav(path: Path, p_out_Pa: np.ndarray, sr_Hz: int) -> float:
    """Write the radiated pressure as 24-bit PCM peaking at -1 dBFS; return Pa per full scale."""
    peak = float(np.max(np.abs(p_out_Pa))) if p_out_Pa.size else 0.0
    full_scale_Pa = peak / 10 ** (PEAK_DBFS / 20) if peak > 0 else 1.0
    with sf.SoundFile(path, "w", samplerate=sr_Hz, channels=1, subtype="PCM_24") as f:
        step = 1 << 20
        for i in range(0, p_out_Pa.size, step):
            f.write(np.asarray(p_out_Pa[i:i + step]) / full_scale_Pa)
    return full_scale_Pa


def write_run(out, cfg: dict, *, force: bool = False, progress: bool | None = None, activation=None,
              extra_files=None, extra_provenance: dict | None = None, figure_extra=None) -> dict:
    """Run a resolved configuration and write OUT.  ``extra_files(tmp)`` may add files (the EMG
    front end writes its envelopes); ``figure_extra`` is passed to the figure (EMG panels)."""
    from . import display

    model = build_model(cfg, activation)
    with atomic_output_folder(out, force) as tmp:
        sink = DiskSink(tmp, model.n_samples)
        summary = run(model, sink, progress=progress)
        full_scale = write_wav(tmp / "audio.wav", sink["p_out_Pa"], model.sr_Hz)
        display.plot_run(sink, model, tmp / "figure.png", extra=figure_extra)
        sink.close_into_npz(tmp / "signals.npz")
        if extra_files is not None:
            extra_files(tmp)
        prov = provenance(
            cfg,
            seed=model.seed,
            posture_params=model.posture_params,
            extra={
                "audio": {"file": "audio.wav", "signal": "p_out_Pa", "full_scale_Pa": full_scale,
                          "peak_dBFS": PEAK_DBFS, "subtype": "PCM_24",
                          "mic_distance_m": model.tract_params.mic_distance_m},
                "glottis_parameters": model.glottis_params.to_dict(),
                "tract_parameters": model.tract_params.to_dict(),
                "tract_sections": {"supraglottal": int(model.supra.area_m2.size),
                                   "subglottal": int(model.sub.area_m2.size),
                                   "section_length_m": model.supra.section_length_m},
                **(extra_provenance or {}),
            },
        )  # fmt: skip
        write_json(tmp / "run.json", prov)
    return {"model": model, "timing": summary["timing"], "full_scale_Pa": full_scale}
