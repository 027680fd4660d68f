"""Data in: EMG recordings (CSV/TSV, WAV, MAT, EDF/BDF), EMG processing to activations 0..1,
recorded microphone signals, Praat TextGrids (read and written), and the bundled
|hi-hi-hi-hi-hi| case.

    >>> import corpora
    >>> rec = corpora.read_emg(corpora.HIHIHI_EMG)
    >>> act = corpora.activations(rec)
"""

from pathlib import Path

from .emg import MUSCLES, EmgRecording, assign_channels
from .errors import ParameterError
from .formats import edf
from .formats import read as read_emg
from .formats import write as write_emg
from .processing import EmgActivation, EmgProcessing, activations, envelope, guess_kind, mvc_levels
from .textgrid import IntervalTier, PointTier, TextGrid, read_textgrid, write_textgrid

HIHIHI_DIR = Path(__file__).resolve().parent / "hihihi"
HIHIHI_EMG = HIHIHI_DIR / "hihihi_emg_reconstructed.csv"
HIHIHI_CONFIG = HIHIHI_DIR / "hihihi.toml"

__all__ = [
    "HIHIHI_CONFIG",
    "HIHIHI_DIR",
    "HIHIHI_EMG",
    "MUSCLES",
    "EmgActivation",
    "EmgProcessing",
    "EmgRecording",
    "IntervalTier",
    "ParameterError",
    "PointTier",
    "TextGrid",
    "activations",
    "assign_channels",
    "edf",
    "envelope",
    "guess_kind",
    "mvc_levels",
    "read_emg",
    "read_textgrid",
    "write_emg",
    "write_textgrid",
]
