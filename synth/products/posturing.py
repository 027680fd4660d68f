"""Posture-only runs: step responses (TH2007 Fig. 5) and the Fig. 4 gallery."""

from __future__ import annotations

import numpy as np

import posture

from ..exceptions import InputError, translating
from ..results.io import atomic_output_folder, write_json
from ..results.provenance import provenance
from . import png

#: The cases of TH2007 Fig. 4: the cadaveric position, each muscle at 100 % alone, and a
#: coordinated adduction (the modal posture of the example simulations in Alzamendi et al.'s
#: (2022, JASA 151:17) public TBCM code, as coded there, not printed in the paper).
FIGURE4_CASES = (
    ("cadaveric", {}),
    ("CT 100%", {"CT": 1.0}),
    ("TA 100%", {"TA": 1.0}),
    ("LCA 100%", {"LCA": 1.0}),
    ("PCA 100%", {"PCA": 1.0}),
    ("IA 100%", {"IA": 1.0}),
    ("coordinated adduction", {"LCA": 0.5, "IA": 0.5, "TA": 0.25, "CT": 0.1}),
)
SETTLE_S = 0.5


def parse_levels(items, option: str = "--activate") -> dict:
    """``["PCA=1.0", "LCA=0.3"]`` -> {"PCA": 1.0, "LCA": 0.3}, with errors naming the option and
    the item."""
    levels = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        name = name.strip().upper()
        if not sep:
            raise InputError(f"{option} {item!r}: expected MUSCLE=LEVEL, e.g. PCA=1.0")
        if name not in posture.MUSCLES:
            raise InputError(f"{option} {item!r}: unknown muscle {name!r}; muscles are {', '.join(posture.MUSCLES)}")
        try:
            level = float(value)
        except ValueError:
            raise InputError(f"{option} {item!r}: level {value!r} is not a number") from None
        if not 0.0 <= level <= 1.0:
            raise InputError(f"{option} {item!r}: level {level:g} is outside the allowed range [0, 1]")
        levels[name] = level
    return levels


@translating
def write_posture(out, levels: dict, duration_s: float, *, param_set: str = posture.DEFAULT_SET,
                  dt_s: float = posture.DEFAULT_DT_S, force: bool = False) -> dict:
    """``synth posture``: OUT/posture.npz, OUT/posture.png and OUT/run.json of the activations
    ``levels`` stepped on at t = 0 from the cadaveric equilibrium."""
    import glottis

    from ..display import posture as display

    from ..engine.engine import glottal_angle_deg

    fold_m = glottis.BodyCoverParams().rest_length_m
    config = {"command": "posture", "activate": levels, "duration_s": duration_s,
              "posture_parameter_set": param_set, "dt_s": dt_s, "glottal_angle_fold_length_m": fold_m}  # fmt: skip
    p = posture.parameter_set(param_set)
    track = posture.simulate(posture.Activation.constant(**levels), duration_s, p, dt_s=dt_s)
    signals = track.as_dict()
    # one glottal-angle definition for posture.npz and signals.npz: 2 atan(xi02 / L), L the glottis
    # model's rest length (here the default fold's, as a synth run without [glottis] uses)
    signals["glottal_angle_deg"] = glottal_angle_deg(track.xi02_m, fold_m)
    with atomic_output_folder(out, force) as tmp:
        np.savez(tmp / "posture.npz", **signals)
        title = ", ".join(f"{m} {a:g}" for m, a in levels.items()) or "no activation"
        png.save(display.plot_posture(track, title=f"Step on at t = 0: {title}"), tmp / "posture.png")
        write_json(tmp / "run.json", provenance(config, seed=None, posture_params=track.params))
    return {"xi02_final_m": float(track.xi02_m[-1]), "strain_final": float(track.strain[-1])}


@translating
def write_figure4(out, *, param_set: str = posture.DEFAULT_SET, force: bool = False) -> None:
    """``synth posture --figure4``: OUT/figure4.png, each FIGURE4_CASES case settled for SETTLE_S
    from the cadaveric equilibrium, and OUT/run.json."""
    from ..display import posture as display

    p = posture.parameter_set(param_set)
    cases = []
    for title, levels in FIGURE4_CASES:  # (title, levels, state, derived): display.plot_figure4's cases
        tr = posture.simulate(posture.Activation.constant(**levels), SETTLE_S, p)
        cases.append((title, levels, tr.state[-1], tr.derived[-1]))
    with atomic_output_folder(out, force) as tmp:
        png.save(display.plot_figure4(cases, p), tmp / "figure4.png")
        write_json(tmp / "run.json", provenance({"command": "posture --figure4", "posture_parameter_set": param_set,
                                                 "settle_s": SETTLE_S}, seed=None, posture_params=p))
