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


#: points per signal kept for the figure (min and max per bin; see display._envelope)
FIGURE_BINS = 10_000


class DiskSink:
    """Streams each signal into ``folder/<key>.npy`` by plain appends, block by block.

    Nothing of the run stays in memory: no memory map (its written pages would count as resident
    memory), and the figure's min/max envelopes are accumulated as the blocks arrive, so the
    figure never re-reads the signals.
    """

    def __init__(self, folder: Path, n: int):
        self.folder = Path(folder)
        self.n = n
        self.files = {}
        for k in SIGNAL_KEYS:
            f = open(self.folder / f"{k}.npy", "wb")
            np.lib.format.write_array_header_1_0(
                f, {"descr": np.lib.format.dtype_to_descr(np.dtype(np.float64)), "fortran_order": False, "shape": (n,)}
            )
            self.files[k] = f
        self.bin = max(1, int(np.ceil(n / FIGURE_BINS)))
        nb = int(np.ceil(n / self.bin))
        self.lo = {k: np.full(nb, np.inf) for k in SIGNAL_KEYS}
        self.hi = {k: np.full(nb, -np.inf) for k in SIGNAL_KEYS}
        self.p_out_peak = 0.0

    def write(self, i0: int, block: dict) -> None:
        m = block["t_s"].size
        B = self.bin
        first, last = i0 // B, (i0 + m - 1) // B
        a0 = min(m, (first + 1) * B - i0)  # samples in the first (maybe partial) bin
        a1 = max(a0, last * B - i0)  # start of the last (maybe partial) bin
        for k in SIGNAL_KEYS:
            x = np.ascontiguousarray(block[k], dtype=np.float64)
            self.files[k].write(memoryview(x))
            lo, hi = self.lo[k], self.hi[k]
            lo[first] = min(lo[first], x[:a0].min())
            hi[first] = max(hi[first], x[:a0].max())
            if last > first:
                lo[last] = min(lo[last], x[a1:].min())
                hi[last] = max(hi[last], x[a1:].max())
            if a1 > a0:  # whole bins inside the block
                seg = x[a0:a1].reshape(-1, B)
                lo[first + 1:last] = seg.min(axis=1)
                hi[first + 1:last] = seg.max(axis=1)
        self.p_out_peak = max(self.p_out_peak, float(np.max(np.abs(block["p_out_Pa"]))))

    def envelopes(self) -> dict:
        """{key: (t, y)} min/max envelopes for the figure (times at the bin starts)."""
        t0 = self.lo["t_s"]
        out = {}
        for k in SIGNAL_KEYS:
            out[k] = (np.repeat(t0, 2), np.stack([self.lo[k], self.hi[k]], axis=1).ravel())
        return out

    def close(self) -> None:
        for f in self.files.values():
            f.close()
        self.files = {}

    def close_into_npz(self, path: Path) -> None:
        self.close()
        with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as z:
            for k in SIGNAL_KEYS:
                src = self.folder / f"{k}.npy"
                info = zipfile.ZipInfo(f"{k}.npy", date_time=(1980, 1, 1, 0, 0, 0))  # reproducible bytes
                with open(src, "rb") as fi, z.open(info, "w", force_zip64=True) as fo:
                    shutil.copyfileobj(fi, fo, 1 << 20)
                src.unlink()


def _npy_chunks(path: Path, step: int = 1 << 20):
    """The float64 samples of an .npy file, a chunk at a time (plain reads, no memory map)."""
    with open(path, "rb") as f:
        np.lib.format.read_magic(f)
        np.lib.format.read_array_header_1_0(f)
        while True:
            b = f.read(step * 8)
            if not b:
                return
            yield np.frombuffer(b, dtype=np.float64)


def write_wav(path: Path, chunks, peak_Pa: float, sr_Hz: int) -> float:
    """Write the radiated pressure as 24-bit PCM peaking at -1 dBFS; return Pa per full scale."""
    full_scale_Pa = peak_Pa / 10 ** (PEAK_DBFS / 20) if peak_Pa > 0 else 1.0
    with sf.SoundFile(path, "w", samplerate=sr_Hz, channels=1, subtype="PCM_24") as f:
        for x in chunks:
            f.write(x / full_scale_Pa)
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
        sink.close()
        full_scale = write_wav(tmp / "audio.wav", _npy_chunks(tmp / "p_out_Pa.npy"), sink.p_out_peak, model.sr_Hz)
        display.plot_run(sink.envelopes(), model, tmp / "figure.png", extra=figure_extra)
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
