"""Issue 6: experiments on Dask: speed-up, resumption, determinism, an external scheduler."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import figures

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "voice_onset_sweep.toml"
SYNTH = [sys.executable, "-m", "synth"]
DASK = Path(sys.executable).parent / "dask"

SMALL = """
[base]
emg = "bundled"
duration_s = 0.9

[design]
type = "{type}"
n = 6
seed = {seed}

[factors]
"shift_s.PCA" = [-0.03, 0.0, 0.03]
"lungs.scale" = [0.9, 1.1]
{extra}

[measures]
max_syllables = 3
"""


def small(tmp_path, name="exp.toml", type="grid", seed=1, extra=""):
    p = tmp_path / name
    p.write_text(SMALL.format(type=type, seed=seed, extra=extra))
    return p


def sweep(*args, check=True):
    r = subprocess.run([*SYNTH, "sweep", *map(str, args), "--no-progress"], capture_output=True, text=True)
    if check:
        assert r.returncode == 0, r.stderr[-2000:]
    return r


def rows(out):
    with open(Path(out) / "results.csv", newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.slow
def test_the_example_on_two_workers_runs_and_draws_every_panel(tmp_path, dask_scheduler):
    """The shipped example on 2 workers: its 200-run grid is what the file designs, and 24 of its
    runs (its factors, drawn at random: the whole grid is a minute and a half of the suite's 2
    cores) are all ok, with timing.json giving the number of workers, and the figure drawn: one
    framed panel per factor and per measure that has values and varies (no empty or constant
    panel), each with a line per level of another factor (two colours at least).  (How much
    faster 2 workers are is a wall-clock matter: benchmarks/bench_sweep.py.)"""
    from synth.sweep import experiments

    assert len(experiments.design_runs(experiments.load_experiment(EXAMPLE))) == 200
    text = EXAMPLE.read_text()
    assert 'type = "grid"' in text
    drawn = tmp_path / "example_24.toml"
    drawn.write_text(text.replace('type = "grid"', 'type = "random"\nn = 24'))
    sweep(drawn, "-o", tmp_path / "w1", "--scheduler", dask_scheduler)
    timing = json.loads((tmp_path / "w1" / "timing.json").read_text())
    assert timing["workers"] == 2 and timing["runs"] == 24
    r = rows(tmp_path / "w1")
    assert len(r) == 24 and all(x["status"] == "ok" for x in r)
    from synth.display import SWEEP_LINE_COLOURS, SWEEP_MEASURES, sweep_panels

    n_factors = len([k for k in r[0] if k.startswith("factor:")])
    exp = json.loads((tmp_path / "w1" / "experiment.json").read_text())["experiment"]
    ms = exp["measures"]["max_syllables"]
    img = figures.read_png(tmp_path / "w1" / "measures_vs_factors.png")
    panels = figures.black_framed_panels(img)
    # the measures that have values and vary over the runs, from the table itself: exactly those
    # have panels (no empty or constant one), in SWEEP_MEASURES's order
    varying = []
    for label, key, scale in SWEEP_MEASURES:
        cols = [key.format(k) for k in range(1, ms + 1)] if "{}" in key else [key]
        per_run = []
        for x in r:
            vals = [float(x[c]) for c in cols if x.get(c, "") not in ("", "true", "false")]
            per_run.append(round(sum(vals) / len(vals), 9) if vals else None)
        if len({v for v in per_run if v is not None}) > 1:
            varying.append(label)
    drawn = sweep_panels(r, exp)
    assert [m[0] for m in drawn["measures"]] == varying and len(varying) >= 8
    assert n_factors == 4 and drawn["factors"] == sorted(exp["factors"])
    assert len(panels) == len(varying) * n_factors
    # every panel: a line per level of another factor (at least two colours drawn) over the runs' dots
    for i, label in enumerate(varying):  # panels row by row: measure i, factor j
        for j in range(n_factors):
            box = panels[i * n_factors + j]
            lines = [c for c in SWEEP_LINE_COLOURS if figures.coloured(img, box, c) >= 10]
            assert len(lines) >= 2, (label, j, lines)


def test_killed_halfway_and_started_again_runs_only_what_is_missing(tmp_path):
    exp = small(tmp_path)
    ref = tmp_path / "ref"
    sweep(exp, "-o", ref, "--workers", 1)
    out = tmp_path / "out"
    proc = subprocess.Popen([*SYNTH, "sweep", str(exp), "-o", str(out), "--workers", "1", "--no-progress"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)  # fmt: skip
    table = out / "results.csv"
    deadline = time.time() + 120
    while time.time() < deadline:
        if table.exists() and len(table.read_text().splitlines()) >= 3:  # header + 2 runs
            break
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = len(rows(out))
    assert 2 <= before < 6
    r = sweep(exp, "-o", out, "--workers", 1)
    assert f"{before} runs already in" in r.stderr and f"{6 - before} to run" in r.stderr
    assert table.read_bytes() == (ref / "results.csv").read_bytes()


@pytest.mark.slow
def test_one_worker_and_two_give_the_same_results_csv(tmp_path, dask_scheduler):
    """A grid and a random design (the same seed) on 1 local worker and on 2 give results.csv
    byte for byte, timing.json counting the workers; another seed draws other values."""
    for name, kw in (("grid", {}), ("random", dict(type="random", seed=5, extra='"hold.IA" = { min = 0.2, max = 0.5 }'))):
        exp = small(tmp_path, f"{name}.toml", **kw)
        sweep(exp, "-o", tmp_path / f"{name}1", "--workers", 1)
        sweep(exp, "-o", tmp_path / f"{name}2", "--scheduler", dask_scheduler)
        for w in (1, 2):
            assert json.loads((tmp_path / f"{name}{w}" / "timing.json").read_text())["workers"] == w
        assert (tmp_path / f"{name}1" / "results.csv").read_bytes() == (tmp_path / f"{name}2" / "results.csv").read_bytes()
    other = small(tmp_path, "other.toml", type="random", seed=6, extra='"hold.IA" = { min = 0.2, max = 0.5 }')
    sweep(other, "-o", tmp_path / "c", "--scheduler", dask_scheduler)
    held = [x["factor:hold.IA"] for x in rows(tmp_path / "random1")]
    assert held != [x["factor:hold.IA"] for x in rows(tmp_path / "c")]
    assert all(x["status"] == "ok" and x["phonation"] == "true" for x in rows(tmp_path / "random1"))


def test_a_failed_run_is_recorded_and_the_others_go_on(tmp_path, dask_scheduler):
    exp = small(tmp_path, extra='"glottis.rest_length_m" = [0.010, 5.0, 0.012]')
    out = tmp_path / "out"
    res = sweep(exp, "-o", out, "--scheduler", dask_scheduler)
    r = rows(out)
    assert len(r) == 18
    bad = [x for x in r if x["factor:glottis.rest_length_m"] == "5.0"]
    assert bad and all(x["status"].startswith("error:") and "rest_length_m" in x["status"] for x in bad)
    assert all(x["status"] == "ok" for x in r if x["factor:glottis.rest_length_m"] != "5.0")
    # a partly failed sweep says how many failed, and which first (exit status 0: the rest are there)
    first = min(int(x["run_id"]) for x in bad)
    assert "6 of 18 runs failed" in res.stderr and f"the first: run {first}: error:" in res.stderr, res.stderr
    assert "18 runs (6 failed)" in res.stdout


def test_a_sweep_whose_runs_all_fail_exits_2_in_one_line(tmp_path):
    """Every run failing (here an EMG file the runs cannot read: a sweep reads its EMG in the
    runs) exits 2 with one error line saying so and quoting the first failure, with no traceback;
    the table and the figure are written all the same, for the statuses."""
    (tmp_path / "bad.csv").write_text("t_s,PCA,CT\n0,a,b\n0.001,c,d\n")
    p = tmp_path / "exp.toml"
    p.write_text('[base]\nemg = "bad.csv"\nduration_s = 0.5\n[factors]\n"lungs.scale" = [0.9, 1.1]\n')
    out = tmp_path / "out"
    r = sweep(p, "-o", out, "--workers", 1, check=False)
    assert r.returncode == 2, r.stderr
    errors = [line for line in r.stderr.splitlines() if line.startswith("synth:")]
    assert len(errors) == 1 and "every one of the 2 runs failed" in errors[0] and "bad.csv" in errors[0], r.stderr
    assert r.stderr.strip().splitlines()[-1] == errors[0]
    assert "Traceback" not in r.stderr and "Exception ignored" not in r.stderr, r.stderr
    assert [x["status"][:6] for x in rows(out)] == ["error:"] * 2
    assert (out / "measures_vs_factors.png").stat().st_size > 0


def test_it_runs_against_a_separately_started_scheduler_and_two_workers(tmp_path):
    sched_file = tmp_path / "scheduler.json"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = [subprocess.Popen([str(DASK), "scheduler", "--scheduler-file", str(sched_file), "--port", "0",
                               "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)]  # fmt: skip
    try:
        deadline = time.time() + 60
        while not sched_file.exists() and time.time() < deadline:
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        for _ in range(2):
            procs.append(subprocess.Popen([str(DASK), "worker", address, "--nthreads", "1", "--no-dashboard"],
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env))  # fmt: skip
        from distributed import Client

        with Client(address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
            seen = set()
        exp = small(tmp_path)
        out = tmp_path / "out"
        sweep(exp, "-o", out, "--scheduler", address)
        r = rows(out)
        assert len(r) == 6 and all(x["status"] == "ok" for x in r)
        with Client(address, timeout="30s") as c:
            seen = {w for w, info in c.scheduler_info()["workers"].items()}
        assert len(seen) == 2
    finally:
        for p in procs[::-1]:
            p.terminate()
        for p in procs:
            p.wait(timeout=30)


#: the [base] of the bad experiment files: the bundled EMG recording
BUNDLED = "[base]\nemg = 'bundled'\n"


@pytest.mark.parametrize("text, message", [
    (BUNDLED + "[factors]\nfoo = [1]\n", "factors.foo: unknown factor"),
    (BUNDLED + "[factors]\n'gain.XX' = [1]\n", "unknown muscle 'XX'"),
    (BUNDLED + "[factors]\n'gain.TA' = 3\n", "factors.gain.TA = 3: give a list"),
    ("[factors]\n'gain.TA' = [1]\n", "[base] needs emg"),
    (BUNDLED + "[design]\ntype = 'random'\n[factors]\n'gain.TA' = [1]\n", "design.n"),
    (BUNDLED + "[factors]\n'lungs.pressure_Pa' = [-5]\n", "lungs.pressure_Pa = -5"),
])  # fmt: skip
def test_bad_experiment_files_name_the_key(tmp_path, text, message):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    r = sweep(p, "-o", tmp_path / "o", check=False)
    assert r.returncode == 2 and message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "o").exists()


def test_the_onset_from_the_adductor_peak_is_signed():
    """The onset is measured from its own adduction gesture (TA's and LCA's peaks of a syllable):
    after the gesture or inside it from the latest peak before it (the value of before issue 36),
    before it from its first peak, negative (it was NaN, or from the previous syllable's gesture)."""
    from synth.measures import analysis

    gestures = analysis.adductor_gestures([0.643, 0.226, 0.241, 0.642])
    assert gestures == [[0.226, 0.241], [0.642, 0.643]]
    f = analysis.onset_from_gesture
    assert f(0.25, gestures) == pytest.approx(0.25 - 0.241)
    assert f(0.236, gestures) == pytest.approx(0.236 - 0.226)
    assert f(0.20, gestures) == pytest.approx(0.20 - 0.226)
    assert f(0.62, gestures) == pytest.approx(0.62 - 0.642)  # not 0.379 from the gesture before
    assert math.isnan(f(0.3, []))
    # in a run: every syllable of the bundled case with the adductors 150 ms later has a value, the
    # later ones negative (voicing starts before the adductors peak)
    from synth.sweep import experiments

    exp = experiments.validate({"base": {"emg": "bundled"}, "factors": {"shift_s.TA": [0.15], "shift_s.LCA": [0.15]},
                                "measures": {"max_syllables": 5}}, "test")  # fmt: skip
    row = experiments.run_one(exp, experiments.design_runs(exp)[0])
    v = [row[f"onset_{k}_from_adductor_peak_s"] for k in range(1, 6)]
    assert row["status"] == "ok" and all(math.isfinite(x) and abs(x) < 0.05 for x in v) and min(v) < 0, v


def test_the_acoustic_onset_of_an_h_initial_run_is_where_its_aspiration_starts():
    """On /i/ and on /aa/ alike, the bundled |hi-...| sounds from some 20-30 ms in (the aspiration,
    above the flow's onset pulse, which lies below 300 Hz), well before the voice; before issue 36
    the onset was 0-10 ms on /i/ (the pulse) and the voice onset on /aa/ (its /h/ 54 dB down)."""
    import synth
    from synth.measures import analysis

    for vowel in ("i", "aa"):
        sig = synth.Scenario.bundled().with_factors({"vowel": vowel}).synthesize(signals=analysis.MEASURE_SIGNALS).signals
        m = analysis.run_measures(sig)
        assert 0.015 <= m["acoustic_onset_s"] <= 0.04, (vowel, m["acoustic_onset_s"])
        assert m["onset_1_s"] - m["acoustic_onset_s"] > 0.15 and m["onset_1_from_acoustic_s"] == pytest.approx(
            m["onset_1_s"] - m["acoustic_onset_s"])
    t = np.arange(1000) / 1000.0
    assert math.isnan(analysis.acoustic_onset_s(t, np.zeros(1000)))


def test_a_worker_reads_the_base_emg_once_and_its_runs_are_the_same_as_read_afresh(monkeypatch):
    """build_run keeps the base's parsed EMG in the process (synth.sweep.experiments._BASE_EMG): the
    file is opened once for several runs, and each run's configuration and activations are those
    of a run that read the file itself."""
    import corpora.formats

    from synth.sweep import experiments as E

    exp = E.load_experiment(Path(__file__).parents[1] / "examples" / "voice_onset_sweep.toml")
    runs = E.design_runs(exp)[:3]
    opens = []
    real = corpora.formats.open_bytes
    monkeypatch.setattr(corpora.formats, "open_bytes", lambda *a, **k: opens.append(a) or real(*a, **k))
    monkeypatch.setattr(E, "_BASE_EMG", {})
    kept = [E.build_run(exp, r["factors"], origin="run") for r in runs]
    assert len(opens) == 1
    for r, (cfg, act, peaks) in zip(runs, kept):
        E._BASE_EMG.clear()  # read afresh
        cfg1, act1, peaks1 = E.build_run(exp, r["factors"], origin="run")
        assert cfg == cfg1 and peaks.keys() == peaks1.keys()
        assert all(np.array_equal(peaks[k], peaks1[k]) for k in peaks)
        assert np.array_equal(act.values, act1.values) and np.array_equal(act.t_s, act1.t_s)
    assert len(opens) == 1 + len(runs)


def test_a_worker_reads_the_base_emg_again_once_the_file_has_changed(tmp_path, monkeypatch):
    """The kept recording is the file's as it was read: an edited file (a long-lived scheduler's
    worker, a second sweep) is read again."""
    import shutil

    import corpora
    import corpora.formats

    from synth.sweep import experiments as E

    emg = tmp_path / "emg.csv"
    shutil.copy(corpora.HIHIHI_EMG, emg)
    exp_file = tmp_path / "exp.toml"
    exp_file.write_text(f'[base]\nemg = "{emg}"\nconfig = "{corpora.HIHIHI_CONFIG}"\n\n'
                        '[factors]\n"hold.IA" = [0.3, 0.4]\n')  # fmt: skip
    exp = E.load_experiment(exp_file)
    runs = E.design_runs(exp)
    opens = []
    real = corpora.formats.open_bytes
    monkeypatch.setattr(corpora.formats, "open_bytes", lambda *a, **k: opens.append(a) or real(*a, **k))
    monkeypatch.setattr(E, "_BASE_EMG", {})
    first = E.build_run(exp, runs[0]["factors"], origin="run")
    E.build_run(exp, runs[1]["factors"], origin="run")
    assert len(opens) == 1
    text = emg.read_text().splitlines()
    emg.write_text("\n".join(text[:-400]) + "\n")  # the same file, 400 samples shorter
    again = E.build_run(exp, runs[0]["factors"], origin="run")
    assert len(opens) == 2
    assert again[1].t_s.size < first[1].t_s.size
