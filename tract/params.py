"""Parameters of the wave-reflection vocal tract, subglottal tract, flow and radiation (SI).

Sources (``../shared/reference/model.md`` section 4):

* ``S1995``  Story (1995) dissertation / LeTalker: Kelly-Lochbaum tract with c/(2 fs) sections,
  lip radiation, trachea and lung termination [C-S].
* ``T1984``  Titze (1984) JASA 75:570, eq. 31: glottal flow from the incident pressure waves.
* ``A2022``  Alzamendi et al. (2022) TBCM: SI air constants, wall-loss coefficients [C-A].
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ._fields import describe, param, validate


@dataclass(frozen=True)
class TractParams:
    """Constants of the acoustic model."""

    sound_speed_m_s: float = param(350.0, "m/s", 300.0, 400.0, "A2022 (SI); LeTalker 350 m/s")
    air_density_kg_m3: float = param(1.146, "kg/m^3", 0.5, 2.0, "A2022 (SI)")
    air_viscosity_Pa_s: float = param(1.8369e-5, "Pa s", 1e-6, 1e-4, "A2022 (SI)")
    supraglottal_loss: float = param(
        7.6e-3, "1", 0.0, 0.1, "per-section wave attenuation 1 - k dz/sqrt(A): A2022 supraglottal 2 x 3.8e-3"
    )
    subglottal_loss: float = param(11.2e-3, "1", 0.0, 0.1, "same form, A2022 subglottal 11.2e-3")
    lung_reflection: float = param(-0.8, "1", -1.0, 1.0, "S1995/LeTalker lung-end reflection")
    lip_radiation: bool = True
    viscous_flow: bool = True  # Poiseuille slit loss in the glottal flow (Lucero et al. 2015)
    mic_distance_m: float = param(
        0.3, "m", 0.01, 100.0, "distance of the virtual microphone: p = rho/(2 pi r) dU_lips/dt (baffled piston, far field)"
    )
    min_area_m2: float = param(
        1e-7, "m^2", 1e-10, 1e-5, "smallest tube area used (0.001 cm^2): a safeguard against a closed tube, not physics"
    )
    aspiration_reynolds_critical: float = param(1200.0, "1", 0.0, 1e5, "S1995/LeTalker: noise when Re > 1200")
    aspiration_gain_m3_s: float = param(
        7e-14, "m^3/s",  0.0, 1e-9,
        "noise flow = gain (Re^2 - Re_c^2) n(t), n unit-RMS band noise (the form of LeTalker [C-S]); the gain is "
        "set so that a fully abducted glottis (/h/) radiates ~25 dB below modal voice at the same lung pressure, "
        "as /h/ does in the shared recordings (-24 to -33 dB); LeTalker's 4e-6 cm^3/s made /h/ louder than the vowel",
    )
    aspiration_band_Hz: tuple = (300.0, 3000.0)

    def __post_init__(self):
        validate(self, "tract")
        lo, hi = self.aspiration_band_Hz
        if not 0.0 < lo < hi:
            from .errors import ParameterError

            raise ParameterError(f"tract.aspiration_band_Hz={self.aspiration_band_Hz!r}: need 0 < low < high Hz")

    def replace(self, **changes) -> "TractParams":
        return dataclasses.replace(self, **changes)

    def section_length_m(self, sr_Hz: float) -> float:
        """dz = c / (2 fs): a wave crosses one section in half a sample (S1995)."""
        return self.sound_speed_m_s / (2.0 * sr_Hz)

    def describe(self) -> list[dict]:
        return describe(self)

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
