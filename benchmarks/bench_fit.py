"""``synth fit``'s acceptance fits (issue 16): identifiability on the bundled case, with EMG, and
(``--recordings``) the fits of real recordings without EMG.

    python benchmarks/bench_fit.py [--seeds 1 2] [--max-evaluations 140] [--default-set] [--workers 2]
                                   [--out /tmp/bench_fit] [--figure docs/figures/fit.png] [--json]
    python benchmarks/bench_fit.py --recordings [--workers 2] [--out /tmp/bench_fit]
                                   [--figure-dir docs/figures] [--json]

``--recordings`` fits allison's "hello" (examples/fit_hello.toml) and kristoff's "hi"
(examples/fit_hi.toml, kristoff.wav 0.90-1.45 s) as the examples say, and prints, against the
issue's targets: the voicing agreement (>= 0.85), every voiced stretch's onset and offset
difference (within 20 ms), the F0 RMSE (<= 150 cents) and the intensity correlation over the
target's frames above its noise floor (>= 0.8); ``--figure-dir`` copies each fit.png there as
fit_hello.png and fit_hi.png.

A target is made from the bundled |hi-hi-hi| with known changes (lungs.scale 0.9: pressure_Pa
[[0, 900], [2.4, 1350]] against the bundled [[0, 1000], [2.4, 1500]]; shift_s.PCA +0.03 s:
[emg] delay_s = { PCA = 0.03 }; gain.TA 0.8: gain = { CT = 0.35, TA = 0.8 }), written as a
``synth run`` folder.  ``synth fit TARGET --emg <the bundled EMG> --config FIT.toml`` with
parameters = ["lungs.scale", "shift_s.PCA", "gain.TA"], started from the bundled defaults
(1.0, 0 s, 1.0), is run once per seed; then (``--default-set``) again with the default parameter
set.  For each fit it prints the fitted values and their errors against the truth, the largest
difference of the best run's onsets and offsets (from contact, synth.measures.analysis) from
the target's, the number of evaluations, the wall time and the evaluations per second, and
whether the issue's tolerances hold (lungs.scale +-0.05, shift_s.PCA +-5 ms, gain.TA +-0.15,
onsets and offsets +-5 ms).  The seeds' fits are deterministic; the times depend on the machine.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

TRUTH = {"lungs.scale": 0.9, "shift_s.PCA": 0.03, "gain.TA": 0.8}
TOLERANCE = {"lungs.scale": 0.05, "shift_s.PCA": 0.005, "gain.TA": 0.15}
TIMING_TOLERANCE_S = 0.005


def make_target(out: Path) -> Path:
    import corpora

    from synth.scenario import config as cfgmod
    from synth.scenario.core import Scenario

    raw = cfgmod.read_toml(corpora.HIHIHI_CONFIG)
    raw["lungs"]["pressure_Pa"] = [[0.0, 900.0], [2.4, 1350.0]]
    raw["emg"]["delay_s"] = {"PCA": 0.03}
    raw["emg"]["gain"] = {"CT": 0.35, "TA": 0.8}
    target = out / "TARGET"
    Scenario.from_files(emg=corpora.HIHIHI_EMG, config=raw).write(target, force=True, progress=False)
    return target


def contact_intervals(run: Path) -> list:
    from synth.measures.analysis import voiced_stretches

    with np.load(run / "signals.npz") as d:
        return [(s.onset_s, s.offset_s) for s in voiced_stretches(d["t_s"], d["contact_area_m2"])]


def fit_once(target: Path, out: Path, toml: str, workers: int) -> dict:
    import corpora

    from synth.fit.run import run_fit

    cfg = out.with_suffix(".toml")
    cfg.write_text(toml, encoding="utf-8")
    t = time.perf_counter()
    res = run_fit(target, out, emg=str(corpora.HIHIHI_EMG), config=cfg, workers=workers, force=True,
                  progress=False, echo=lambda s: None)  # fmt: skip
    res["bench_wall_s"] = time.perf_counter() - t
    a, b = contact_intervals(target), contact_intervals(out / "best")
    res["contact_intervals"] = {"target": a, "best": b}
    if len(a) == len(b):
        res["max_contact_timing_error_s"] = float(max(max(abs(x[0] - y[0]), abs(x[1] - y[1])) for x, y in zip(a, b)))
    else:
        res["max_contact_timing_error_s"] = float("inf")
    return res


def report(label: str, res: dict) -> dict:
    row = {"fit": label, "n_evaluations": res["n_evaluations"], "wall_s": res["bench_wall_s"],
           "evaluations_per_s": res["timing"]["evaluations_per_s"], "objective": res["objective"]["total"],
           "max_contact_timing_error_ms": res["max_contact_timing_error_s"] * 1e3}  # fmt: skip
    ok = res["max_contact_timing_error_s"] <= TIMING_TOLERANCE_S
    print(f"{label}: {res['n_evaluations']} evaluations in {res['bench_wall_s']:.0f} s "
          f"({res['timing']['evaluations_per_s'] or 0:.2f} evaluations/s on {res['timing']['workers']} workers), "
          f"objective {res['objective']['total']:.4g}")  # fmt: skip
    for name, truth in TRUTH.items():
        p = res["parameters"].get(name)
        if p is None:
            continue
        err = p["value"] - truth
        good = abs(err) <= TOLERANCE[name]
        ok &= good
        unit = 1e3 if name.startswith("shift_s") else 1.0
        print(f"  {name:14s} {p['value'] * unit:8.4f} (truth {truth * unit:g}; error {err * unit:+.4f}; "
              f"tolerance {TOLERANCE[name] * unit:g}; +- {p['uncertainty'] * unit:.3g}) {'ok' if good else 'FAILS'}")
        row[name] = p["value"]
        row[f"{name}_error"] = err
    others = {k: round(v["value"], 4) for k, v in res["parameters"].items() if k not in TRUTH}
    if others:
        print(f"  other parameters: {others}")
    e = res["max_contact_timing_error_s"]
    print(f"  onsets/offsets from contact: largest difference {e * 1e3:.2f} ms "
          f"(tolerance {TIMING_TOLERANCE_S * 1e3:g} ms) {'ok' if e <= TIMING_TOLERANCE_S else 'FAILS'}")
    if res["correlations"]:
        c = res["correlations"][0]
        print(f"  strongest correlation: {c['parameters'][0]} ~ {c['parameters'][1]}: r = {c['r']:+.2f}")
    row["within_tolerance"] = bool(ok)
    return row


RECORDINGS = {"hello": ("tests/data/recordings/hello.wav", "examples/fit_hello.toml"),
              "hi": ("tests/data/recordings/kristoff.wav", "examples/fit_hi.toml")}
REAL = {"voicing_agreement": 0.85, "timing_s": 0.020, "f0_rmse_cents": 150.0, "intensity_r": 0.8}


def fit_recordings(out: Path, workers: int, figure_dir) -> list:
    from synth.fit.run import run_fit

    rows = []
    for label, (wav, toml) in RECORDINGS.items():
        t = time.perf_counter()
        res = run_fit(ROOT / wav, out / f"fit_{label}", config=ROOT / toml, workers=workers, force=True,
                      progress=False, echo=lambda s: None)  # fmt: skip
        wall = time.perf_counter() - t
        m = res["measures"]
        ivs = res["voiced_intervals_s"]
        d = list(m["onset_differences_s"]) + list(m["offset_differences_s"])
        paired = len(ivs["target"]) == len(ivs["best"]) == len(m["onset_differences_s"])
        worst = max(abs(v) for v in d) if d and paired else float("inf")
        f0 = m["f0_rmse_cents"] if m["f0_rmse_cents"] is not None else float("inf")
        r = res["intensity_correlation_above_floor"]
        row = {"fit": label, "voicing_agreement": m["voicing_agreement"], "onset_differences_ms":
               [v * 1e3 for v in m["onset_differences_s"]], "offset_differences_ms":
               [v * 1e3 for v in m["offset_differences_s"]], "f0_rmse_cents": f0, "intensity_r_above_floor": r,
               "n_evaluations": res["n_evaluations"], "wall_s": wall, "pitch_range_Hz": res["pitch_range_Hz"],
               "parameters": {k: v["value"] for k, v in res["parameters"].items()}}  # fmt: skip
        row["within_targets"] = bool(m["voicing_agreement"] >= REAL["voicing_agreement"] and worst <= REAL["timing_s"]
                                     and f0 <= REAL["f0_rmse_cents"] and r >= REAL["intensity_r"])  # fmt: skip
        print(f"{label}: {res['n_evaluations']} evaluations in {wall:.0f} s, "
              f"objective {res['objective']['total']:.4g}, "
              f"pitch range {res['pitch_range_Hz'][0]:g}-{res['pitch_range_Hz'][1]:g} Hz")  # fmt: skip
        print(f"  voicing agreement {m['voicing_agreement']:.3f} (>= 0.85); onsets "
              f"{', '.join(f'{v:+.0f}' for v in row['onset_differences_ms'])} ms, offsets "
              f"{', '.join(f'{v:+.0f}' for v in row['offset_differences_ms'])} ms (within 20 ms"
              f"{'' if paired else '; the stretches do not pair'}); F0 RMSE {f0:.0f} cents (<= 150); intensity r "
              f"above the floor {r:.3f} (>= 0.8): {'ok' if row['within_targets'] else 'FAILS'}")  # fmt: skip
        print(f"  parameters: { {k: round(v, 4) for k, v in row['parameters'].items()} }")
        if figure_dir:
            shutil.copy(out / f"fit_{label}" / "fit.png", ROOT / figure_dir / f"fit_{label}.png")
        rows.append(row)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--max-evaluations", type=int, default=140)
    ap.add_argument("--default-set", action="store_true", help="also fit the default parameter set (seed 1)")
    ap.add_argument("--default-max-evaluations", type=int, default=300)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="/tmp/bench_fit")
    ap.add_argument("--figure", help="copy the first seed's fit.png here (e.g. docs/figures/fit.png)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--recordings", action="store_true", help="fit the real recordings without EMG instead")
    ap.add_argument("--figure-dir", help="with --recordings: copy the fits' fit.png here (e.g. docs/figures)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.recordings:
        rows = fit_recordings(out, args.workers, args.figure_dir)
        if args.json:
            print(json.dumps(rows, indent=2))
        return 0
    target = make_target(out)
    rows = []
    for seed in args.seeds:
        toml = (f'parameters = ["lungs.scale", "shift_s.PCA", "gain.TA"]\nseed = {seed}\n'
                f"max_evaluations = {args.max_evaluations}\n")  # fmt: skip
        res = fit_once(target, out / f"fit3_seed{seed}", toml, args.workers)
        rows.append(report(f"3 parameters, seed {seed}", res))
        if args.figure and seed == args.seeds[0]:
            shutil.copy(out / f"fit3_seed{seed}" / "fit.png", ROOT / args.figure)
    if args.default_set:
        toml = f"seed = {args.seeds[0]}\nmax_evaluations = {args.default_max_evaluations}\n"
        res = fit_once(target, out / "fit_default", toml, args.workers)
        rows.append(report(f"default parameter set ({len(res['parameters'])} parameters), seed {args.seeds[0]}", res))
    if args.json:
        print(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
