"""The tools our users would otherwise pick, timed in the same run as ours (see
../shared/reference/anchors.md for what each is).

    python benchmarks/bench_anchors.py [--anchor-python /path/to/other/venv/bin/python] [--json]

* ours: ``synth run`` of the bundled |hi-hi-hi| (2.4 s, EMG in, all outputs written) and the
  in-memory synthesis of 10 s of modal /i/ (posture, glottis, tract), median of 5 after a warm-up;
* Praat's articulatory synthesizer (through parselmouth, installed with this project): a 1 s
  Artword with Interarytenoid, Lungs and LevatorPalatini targets on a 2-mass Speaker, at
  22.05 kHz with 25x oversampling, the settings anchors.md names;
* VocalTractLab and pyLeTalker, when ``--anchor-python`` names an interpreter of another
  environment that has them (``pip install vocaltractlab pyyaml pyLeTalker``; GPL, so kept out of
  this project's environment): VTL synthesises its bundled "hi hi hi"-like gestural score,
  pyLeTalker 1 s of /a/.  Anchors that are not installed are reported as such.

Realtime factor = seconds of audio / seconds of wall time; rates differ (Praat 22.05 kHz, ours
44.1 kHz), so the factor per output sample is also printed (``per_sample_ratio`` = ours / theirs
after normalising to 44.1 kHz).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def median_time(fn, repeat=5, warmup=1):
    for _ in range(warmup):
        fn()
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def ours(repeat):
    from synth import config, emgrun, pipeline

    cfg = config.resolve({"duration_s": 10.0, "activation": {"LCA": 0.5, "IA": 0.5, "CT": 0.1, "TA": 0.25}})
    t10 = median_time(lambda: pipeline.synthesize(cfg), repeat)
    with tempfile.TemporaryDirectory() as tmp:
        c, rec, act = emgrun.load_inputs(None)

        def hihihi():
            c2, r2, a2 = emgrun.load_inputs(None)
            emgrun.write_emg_run(Path(tmp) / "o", c2, a2, rec=r2, force=True, progress=False)

        th = median_time(hihihi, repeat)
    return {"synthesis_10s_rtf": 10.0 / t10, "hihihi_with_outputs_rtf": 2.4 / th, "sr_Hz": 44100}


PRAAT_SCRIPT = """
import time, parselmouth
from parselmouth.praat import call
sp = call('Create Speaker', 'speaker', 'Male', '2')
aw = call('Create Artword', 'hi', 1.0)
targets = [(0, 0.5, 'Interarytenoid'), (0.2, 0.0, 'Interarytenoid'), (0.4, 0.5, 'Interarytenoid'),
           (0.7, 0.0, 'Interarytenoid'), (1.0, 0.5, 'Interarytenoid'), (0, 0.2, 'Lungs'), (0.1, 0, 'Lungs'),
           (0, 1, 'LevatorPalatini'), (1.0, 1, 'LevatorPalatini'), (0, 0.6, 'Genioglossus'), (1.0, 0.6, 'Genioglossus')]
for t, v, m in targets:
    call(aw, 'Set target', t, v, m)
def run():
    return call([sp, aw], 'To Sound', 22050, 25, 0, 0, 0, 0, 0, 0, 0, 0, 0)
run()
ts = []
for _ in range({repeat}):
    t = time.perf_counter(); run(); ts.append(time.perf_counter() - t)
ts.sort(); print(ts[len(ts) // 2])
"""

VTL_SCRIPT = """
import time, vocaltractlab as vtl
ts = []
for _ in range({repeat} + 1):
    t = time.perf_counter()
    audio = vtl.gesture_file_to_audio(vtl.get_example_gesture_file() if hasattr(vtl, 'get_example_gesture_file') else None)
    ts.append(time.perf_counter() - t)
ts = sorted(ts[1:]); print(ts[len(ts) // 2], len(audio) / 44100)
"""

LETALKER_SCRIPT = """
import time, letalker as lt
def run():
    return lt.sim(44100, lt.LeTalkerVocalFolds(), lt.LeTalkerVocalTract('aa'), lt.LeTalkerLips())
run()
ts = []
for _ in range({repeat}):
    t = time.perf_counter(); run(); ts.append(time.perf_counter() - t)
ts.sort(); print(ts[len(ts) // 2], 1.0)
"""


def external(python, script, repeat):
    r = subprocess.run([python, "-c", script.format(repeat=repeat)], capture_output=True, text=True, timeout=1800)
    if r.returncode != 0:
        return {"status": "not available: " + (r.stderr.strip().splitlines() or ["?"])[-1][:200]}
    vals = [float(x) for x in r.stdout.split()]
    wall, audio = vals[0], (vals[1] if len(vals) > 1 else 1.0)
    return {"status": "ok", "wall_s": wall, "audio_s": audio, "rtf": audio / wall}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--anchor-python", help="interpreter of an environment with vocaltractlab / pyLeTalker")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    res = {"ours": ours(a.repeat)}
    praat = external(sys.executable, PRAAT_SCRIPT.replace("{repeat}", str(a.repeat)).replace("{{", "{"), a.repeat)
    if praat.get("status") == "ok":
        praat["audio_s"] = 1.0
        praat["rtf"] = 1.0 / praat["wall_s"]
        praat["sr_Hz"] = 22050
    res["praat_articulatory"] = praat
    for name, script in (("vocaltractlab", VTL_SCRIPT), ("pyletalker", LETALKER_SCRIPT)):
        res[name] = external(a.anchor_python, script, a.repeat) if a.anchor_python else {
            "status": "not measured: give --anchor-python of an environment that has it"}
    base = res["ours"]["synthesis_10s_rtf"]
    for name in ("praat_articulatory", "vocaltractlab", "pyletalker"):
        r = res[name]
        if r.get("status") == "ok":
            per_sample = r["rtf"] * r.get("sr_Hz", 44100) / 44100
            r["ratio_ours_synthesis_per_sample"] = base / per_sample
            r["ratio_ours_hihihi_with_outputs"] = res["ours"]["hihihi_with_outputs_rtf"] / per_sample
    if a.json:
        print(json.dumps(res, indent=2))
        return
    o = res["ours"]
    print(f"ours: synthesis (10 s modal /i/, in memory) {o['synthesis_10s_rtf']:.1f}x realtime; "
          f"bundled |hi-hi-hi| with all outputs {o['hihihi_with_outputs_rtf']:.1f}x")
    for name in ("praat_articulatory", "vocaltractlab", "pyletalker"):
        r = res[name]
        if r.get("status") == "ok":
            print(f"{name}: {r['rtf']:.2f}x realtime; ours is {r['ratio_ours_synthesis_per_sample']:.0f}x faster per "
                  f"output sample (synthesis), {r['ratio_ours_hihihi_with_outputs']:.1f}x (|hi-hi-hi| with outputs)")
        else:
            print(f"{name}: {r['status']}")


if __name__ == "__main__":
    main()
