"""``synth map``: the voice-control map, F0, SPL and phonation over a CT x TA grid.

The "muscle activation plot" of Titze, Luschei & Hirano (1989): every combination of constant
CT and TA activations, the other muscles held (the modal posture by default: LCA 0.2, IA 0.43,
PCA 0), one lung pressure, a sustained vowel.  It runs on the sweep machinery
(:mod:`synth.sweep.experiments`, Dask): the grid is an experiment of ``hold.CT`` x ``hold.TA`` over a
configuration-only base run, and each run's measures are :func:`synth.measures.analysis.run_measures`'s.
F0 is taken from p_out (``f0_pout_Hz``: the microphone's view, over the second half of the
voiced stretch), SPL at the virtual microphone; whether a cell phonated is :func:`phonates`'s rule.

Output folder OUT (built in OUT.partial, which a map started again resumes, and renamed when
complete):

- ``map.csv``: CT, TA, phonated, f0_Hz (from p_out), f0_contact_Hz (from the contact cycles),
  spl_dB, one row per cell;
- ``map.png``: F0 and SPL over the grid;
- ``map.json``: the settings, the package version and the seed;
- ``base.toml``, ``experiment.toml`` and ``sweep/`` (the sweep's results.csv, plots and timing).

docs/voice_control.md sets the map beside the published trends.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

from ..scenario.config import MODAL_ACTIVATION
from ..exceptions import InputError

#: the grid of the acceptance (steps of 0.2)
LEVELS = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
#: the muscles held: the modal posture's (CT and TA are the map's axes)
MODAL = {m: v for m, v in MODAL_ACTIVATION.items() if m in ("LCA", "IA", "PCA")}
#: a cell phonates when its last voiced stretch ends this close to the end of the run
END_MARGIN_S = 0.05
#: voiced stretches recorded per cell (a voice that breaks off and restarts more often is no voice)
MAX_STRETCHES = 4


def phonates(n_voiced: int, onset_s: float, offset_s: float, duration_s: float) -> bool:
    """The map's rule: a run phonated when it has at most MAX_STRETCHES voiced stretches and the
    last of them (``onset_s`` to ``offset_s``) lasts to within END_MARGIN_S of the run's end and
    for at least a quarter of the run (an oscillation that dies out is not a voice)."""
    return (0 < n_voiced <= MAX_STRETCHES and math.isfinite(offset_s) and offset_s >= duration_s - END_MARGIN_S
            and offset_s - onset_s >= 0.25 * duration_s)  # fmt: skip


def _levels(name: str, values) -> list:
    out = []
    for v in values:
        if not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 <= v <= 1.0):
            raise InputError(f"--{name} {v!r}: activation levels must lie in [0, 1]")
        out.append(float(v))
    if not out:
        raise InputError(f"--{name}: give at least one level")
    return sorted(set(out))


def _toml_value(v) -> str:
    return f'"{v}"' if isinstance(v, str) else repr(float(v)) if isinstance(v, float) else str(v)


def build(pressure_Pa: float = 1000.0, ct=LEVELS, ta=LEVELS, *, hold: dict | None = None, vowel: str = "i",
          duration_s: float = 0.6, seed: int = 1) -> dict:
    """The map's settings, validated (every error names the option and its allowed range)."""
    if not (isinstance(pressure_Pa, (int, float)) and math.isfinite(pressure_Pa) and 100.0 <= pressure_Pa <= 5000.0):
        raise InputError(f"--pressure {pressure_Pa!r} Pa: allowed 100-5000 Pa")
    if not (isinstance(duration_s, (int, float)) and 0.2 <= duration_s <= 5.0):
        raise InputError(f"--duration {duration_s!r} s: allowed 0.2-5 s")
    held = dict(MODAL)
    for m, v in (hold or {}).items():
        if m not in ("LCA", "IA", "PCA"):
            raise InputError(f"--hold {m}: CT and TA are the map's axes; hold one of LCA, IA, PCA")
        held[m] = _levels(f"hold {m}", [v])[0]
    from .experiments import MAX_RUNS

    ct, ta = _levels("ct", ct), _levels("ta", ta)
    if len(ct) * len(ta) > MAX_RUNS:
        raise InputError(f"--ct, --ta: {len(ct)} x {len(ta)} = {len(ct) * len(ta)} cells, over the limit of {MAX_RUNS} "
                         f"runs (MAX_RUNS, synth.sweep.experiments)")  # fmt: skip
    return {"pressure_Pa": float(pressure_Pa), "ct": ct, "ta": ta, "hold": held,
            "vowel": str(vowel), "duration_s": float(duration_s), "seed": int(seed)}  # fmt: skip


def _write_inputs(settings: dict, folder: Path) -> Path:
    base = folder / "base.toml"
    act = "".join(f"{m} = {_toml_value(v)}\n" for m, v in settings["hold"].items())
    base.write_text(
        "# the map's base run (synth map): the held muscles; CT and TA are set per cell\n"
        f"duration_s = {settings['duration_s']!r}\nseed = {settings['seed']}\nvowel = {_toml_value(settings['vowel'])}\n\n"
        f"[lungs]\npressure_Pa = {settings['pressure_Pa']!r}\n\n[activation]\nCT = 0.0\nTA = 0.0\n{act}",
        encoding="utf-8",
    )
    exp = folder / "experiment.toml"
    exp.write_text(
        'description = "synth map: F0, SPL and phonation over CT x TA"\n\n[base]\nconfig = "base.toml"\n\n'
        f'[design]\ntype = "grid"\nseed = {settings["seed"]}\n\n[factors]\n'
        f'"hold.CT" = {settings["ct"]!r}\n"hold.TA" = {settings["ta"]!r}\n\n[measures]\nmax_syllables = {MAX_STRETCHES}\n',
        encoding="utf-8",
    )
    return exp


def cells(results_csv: Path, duration_s: float) -> list:
    """The map's rows from the sweep's results.csv."""
    rows = []
    with open(results_csv, newline="", encoding="utf-8") as f:
        for r in csv.DictReader(f):
            def num(key, r=r):
                v = r.get(key, "")
                return float(v) if v not in ("", None) else float("nan")

            n = int(r["n_voiced"]) if r.get("n_voiced", "").isdigit() else 0
            k = min(n, MAX_STRETCHES)
            on, off = (num(f"onset_{k}_s"), num(f"offset_{k}_s")) if k else (float("nan"), float("nan"))
            phon = r.get("status") == "ok" and phonates(n, on, off, duration_s)
            rows.append({"CT": float(r["factor:hold.CT"]), "TA": float(r["factor:hold.TA"]), "phonated": phon,
                         "f0_Hz": num("f0_pout_Hz") if phon else float("nan"),
                         "f0_contact_Hz": num("f0_Hz") if phon else float("nan"),
                         "spl_dB": num("spl_dB") if phon else float("nan"),
                         "status": r.get("status", "")})  # fmt: skip
    rows.sort(key=lambda c: (c["CT"], c["TA"]))
    return rows


def _write_map_csv(rows: list, path: Path) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["CT", "TA", "phonated", "f0_Hz", "f0_contact_Hz", "spl_dB"])
        for c in rows:
            measures = ("" if math.isnan(c[k]) else f"{c[k]:.2f}" for k in ("f0_Hz", "f0_contact_Hz", "spl_dB"))
            w.writerow([f"{c['CT']:g}", f"{c['TA']:g}", "true" if c["phonated"] else "false", *measures])


def run_map(out, settings: dict, *, workers: int | None = None, scheduler: str | None = None, force: bool = False,
            progress: bool | None = None, echo=print) -> dict:
    """Run the map into ``out`` (see the module docstring); returns the cells and the paths."""
    from .. import display
    from ..products import png
    from . import experiments
    from ..results.io import check_output_folder, replace_folder, resumable_partial, write_json
    from ..results.provenance import provenance

    out = Path(out)
    experiments.check_dask_options(workers, scheduler)  # before OUT.partial is made
    check_output_folder(out, force)  # refused now, before the work, if --force may not replace it

    record = {"settings": settings, "provenance": provenance({"command": "map", **settings}, seed=settings["seed"])}
    partial = resumable_partial(out, "map.json", lambda d: d["settings"] == settings)  # resume only the same map
    write_json(partial / "map.json", record)
    exp = _write_inputs(settings, partial)
    res = experiments.run_sweep(exp, partial / "sweep", workers=workers, scheduler=scheduler, force=True,
                                progress=progress, echo=echo)  # fmt: skip
    rows = cells(partial / "sweep" / "results.csv", settings["duration_s"])
    _write_map_csv(rows, partial / "map.csv")
    png.save(display.plot_voice_map(rows, pressure_Pa=settings["pressure_Pa"], vowel=settings["vowel"],
                                        hold=settings["hold"]), partial / "map.png")  # fmt: skip
    replace_folder(partial, out)  # only over a folder synth wrote (docs/reliability.md, "--force")
    return {"cells": rows, "failed": res["failed"], "csv": str(out / "map.csv"), "png": str(out / "map.png")}
