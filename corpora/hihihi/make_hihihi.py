"""Make the bundled |hi-hi-hi-hi-hi| EMG: a RECONSTRUCTION, not a measurement.

The EMG of Poletto et al. (2004) that Titze & Hunter (2007) used is not public.  This script
builds raw EMG channels (PCA, CT, TA, LCA) whose envelopes follow the paper's description of its
Fig. 6 (TH2007 section III):

* five syllables, voiced and devoiced intervals roughly equal;
* the PCA peaks at the beginning of each voice offset; TA and LCA peak just before each voice
  onset (the adductors toggle with the abductor);
* variation in LCA is less than in TA;
* CT correlates roughly with PCA ("a mild abductor for devoicing");
* PCA rises slightly and TA falls slightly over the utterance;
* IA was not recorded (the model held it at 0.35: see hihihi.toml), lung pressure was not
  recorded (the model ramped it from 1.0 to 1.5 kPa: hihihi.toml).

Each channel is band-limited Gaussian noise (the interference pattern of motor-unit potentials,
50-1000 Hz, as hooked-wire EMG) amplitude-modulated by the designed envelope, sampled at 4 kHz, with a seeded
generator, so the EMG processing chain (band-pass, rectify, low-pass, normalise) runs on it as on
a real recording.  Run ``python corpora/hihihi/make_hihihi.py`` to regenerate
``hihihi_emg_reconstructed.csv`` (byte for byte; a test checks this).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy import signal as sps

HERE = Path(__file__).resolve().parent
OUT = HERE / "hihihi_emg_reconstructed.csv"
SR_HZ = 4000
DURATION_S = 2.4
SEED = 20070401
N_SYLLABLES = 5
PERIOD_S = 0.42  # syllable period (about 2.4 syllables per second)
FIRST_ADDUCTION_S = 0.22  # TA/LCA peak before the first voice onset
OFFSET_AFTER_ADDUCTION_S = 0.24  # PCA peak (voice offset) after the TA/LCA peak of its syllable


def hann(t, centre, width):
    """A raised-cosine burst of full width ``width`` centred at ``centre``."""
    u = (t - centre) / width
    return np.where(np.abs(u) < 0.5, 0.5 * (1 + np.cos(2 * np.pi * u)), 0.0)


def plateau(t, start, end, edge=0.03):
    """Smooth on from ``start`` to ``end`` (tanh edges)."""
    return 0.5 * (np.tanh((t - start) / edge) - np.tanh((t - end) / edge))


def envelopes(t):
    """The designed envelopes (arbitrary units; the processing normalises each to peak 1).

    Per syllable k: TA and LCA burst just before voice onset (t_add) and stay moderately active
    through the vowel; PCA bursts at voice offset (t_abd); CT follows PCA; the utterance starts
    from an abducted glottis, a PCA burst like the others for the first /h/ (a narrower one let
    the first voice start before the first TA peak).  PCA bursts grow by 15 % and TA bursts shrink by 20 % over the
    utterance; LCA keeps a floor of 0.1 of its peak, TA of 0.05 (LCA varies less than TA).
    (The floors are this reconstruction's, not the paper's.  With an LCA floor of 0.2 the model
    opened the glottis to 53-54 degrees at the /h/s, below the 60-80 degrees TH2007 report for the
    real EMG; with 0.1 it opens to 56-57 degrees.)
    """
    k = np.arange(N_SYLLABLES)
    t_add = FIRST_ADDUCTION_S + PERIOD_S * k
    t_abd = t_add + OFFSET_AFTER_ADDUCTION_S
    ramp = k / (N_SYLLABLES - 1)
    pca = 0.05 + 0.85 * hann(t, 0.04, 0.34) + sum(a * hann(t, c, 0.34) for a, c in zip(0.85 + 0.15 * ramp, t_abd))
    ct = 0.06 + sum(0.5 * hann(t, c + 0.02, 0.30) for c in t_abd)
    ta = (0.05 + sum(a * hann(t, c, 0.20) for a, c in zip(1.0 - 0.2 * ramp, t_add))
          + sum(0.35 * (1 - 0.2 * r) * plateau(t, c, d - 0.04) for c, d, r in zip(t_add, t_abd, ramp)))  # fmt: skip
    lca = (
        0.1
        + sum(0.7 * hann(t, c, 0.26) for c in t_add)
        + sum(0.1 * plateau(t, c, d - 0.04) for c, d in zip(t_add, t_abd))
    )
    return {"PCA": pca, "CT": ct, "TA": ta, "LCA": lca}


def make(path: Path = OUT) -> Path:
    rng = np.random.default_rng(SEED)
    t = np.arange(int(DURATION_S * SR_HZ)) / SR_HZ
    sos = sps.butter(4, [50, 1000], btype="bandpass", fs=SR_HZ, output="sos")
    cols = {}
    for name, env in envelopes(t).items():
        carrier = sps.sosfilt(sos, rng.standard_normal(t.size))
        carrier /= carrier.std()
        noise_floor = 0.01 * rng.standard_normal(t.size)  # electrode/amplifier noise
        cols[name] = 100.0 * (env * carrier + noise_floor)  # microvolts
    lines = [
        "# RECONSTRUCTED EMG for |hi-hi-hi-hi-hi| - NOT A RECORDING.",
        "# Built by corpora/hihihi/make_hihihi.py from the description of Titze & Hunter (2007) Fig. 6",
        "# (EMG of Poletto et al. 2004, not public). Raw EMG in microvolts at 4000 Hz; IA and lung",
        "# pressure were not recorded (see hihihi.toml). Licence: CC0 (generated data).",
        "t_s,PCA,CT,TA,LCA",
    ]
    for i in range(t.size):
        lines.append(f"{t[i]:.6f}," + ",".join(f"{cols[c][i]:.3f}" for c in ("PCA", "CT", "TA", "LCA")))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


if __name__ == "__main__":
    print(f"wrote {make()}")
