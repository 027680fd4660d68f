"""Thin drivers of the tract alone: prepared tubes, impulse responses, resonances."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels as K
from .area import AreaFunction
from .errors import ParameterError
from .params import TractParams

LIP_MODES = {"radiation": K.LIPS_RADIATION, "open": K.LIPS_OPEN, "closed": K.LIPS_CLOSED}


@dataclass(frozen=True)
class Tube:
    """A tube ready for the kernels: areas on c/(2 fs) sections, reflection and loss arrays."""

    area_m2: np.ndarray
    refl: np.ndarray
    alpha: np.ndarray
    section_length_m: float
    name: str

    @property
    def n_sections(self) -> int:
        return int(self.area_m2.size)

    @property
    def coefs(self) -> np.ndarray:
        """refl and alpha split by section parity, (4, M), for the kernels."""
        return K.split_coefficients(self.refl, self.alpha)

    def zero_waves(self) -> np.ndarray:
        """Split wave array (4, M) of a tube at rest."""
        return np.zeros((4, (self.n_sections + 1) // 2))

    @property
    def length_m(self) -> float:
        return self.area_m2.size * self.section_length_m


def prepare(af: AreaFunction, sr_Hz: float, params: TractParams, loss: float) -> Tube:
    """Resample an area function to the sections of sample rate ``sr_Hz`` and precompute the
    reflection coefficients and per-section attenuation (``loss`` = 0 for a lossless tube)."""
    if not 8000.0 <= sr_Hz <= 192000.0:
        raise ParameterError(f"sample_rate_Hz={sr_Hz!r} Hz is outside the allowed range [8000, 192000] Hz")
    dz = params.section_length_m(sr_Hz)
    r = af.resampled(dz)
    area = np.maximum(r.area_m2, params.min_area_m2)
    refl = np.empty_like(area)
    alpha = np.empty_like(area)
    K.reflection_coefficients(area, refl)
    K.attenuation(area, dz, loss, alpha)
    return Tube(area, refl, alpha, dz, af.name)


def impulse_response(af: AreaFunction, sr_Hz: float, n: int, params: TractParams | None = None, *,
                     lips: str = "radiation", lossless: bool = False, source=None) -> dict:
    """Lip volume velocity and pressure for a unit volume impulse (1e-6 m^3/s for one sample)
    injected at a closed glottis, plus the stored-energy measure per sample."""
    params = params or TractParams()
    if lips not in LIP_MODES:
        raise ParameterError(f"lips={lips!r}: choose one of {sorted(LIP_MODES)}")
    tube = prepare(af, sr_Hz, params, 0.0 if lossless else params.supraglottal_loss)
    if source is None:
        source = np.zeros(n)
        source[0] = 1e-6
    src = np.ascontiguousarray(source, dtype=np.float64)
    a2, a1, b2, b1 = K.lip_radiation_coefficients(tube.area_m2[-1], sr_Hz, params.sound_speed_m_s)
    rad = np.zeros(2)
    u = np.zeros(src.size)
    p = np.zeros(src.size)
    e = np.zeros(src.size)
    rc = params.air_density_kg_m3 * params.sound_speed_m_s
    K.run_with_flow_source(tube.n_sections, K.split(tube.area_m2), tube.coefs, rc / tube.area_m2[0],
                           rc / tube.area_m2[-1], src, LIP_MODES[lips], a2, a1, b2, b1, tube.zero_waves(),
                           rad, u, p, e)  # fmt: skip
    return {"lip_flow_m3_s": u, "lip_pressure_Pa": p, "stored": e, "tube": tube}


def resonances(af: AreaFunction, sr_Hz: float = 44100.0, params: TractParams | None = None, *,
               lips: str = "radiation", lossless: bool = False, n: int = 1 << 16, fmax_Hz: float = 5000.0):
    """Frequencies (Hz) of the peaks of the glottis-to-lips volume-velocity transfer function."""
    res = impulse_response(af, sr_Hz, n, params, lips=lips, lossless=lossless)
    H = np.abs(np.fft.rfft(res["lip_flow_m3_s"]))
    f = np.fft.rfftfreq(n, 1.0 / sr_Hz)
    k = np.arange(1, H.size - 1)
    peaks = k[(H[k] > H[k - 1]) & (H[k] >= H[k + 1]) & (f[k] < fmax_Hz)]
    # parabolic interpolation of each peak on the log magnitude
    out = []
    for i in peaks:
        y0, y1, y2 = np.log(H[i - 1:i + 2] + 1e-300)
        d = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
        out.append(f[i] + d * (f[1] - f[0]))
    return np.array(out)
