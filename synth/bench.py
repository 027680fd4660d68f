"""``synth bench``: how fast the whole pipeline runs, measured as a user would run it.

* realtime factor (seconds of audio per second of wall time) of ``synth run`` on the bundled
  |hi-hi-hi| (2.4 s) and on 60 s of speech (the bundled EMG repeated 25 times), each the median
  of ``repeat`` runs after a warm-up: EMG reading and processing, posture, glottis and tract,
  and writing every output (audio.wav, signals.npz, emg.npz, figure.png, run.json);
* compile_s: numba compile time, from a first run in a fresh process with an empty cache minus
  the same run with the cache warm;
* cold_run_hihihi_s: a fresh process running the bundled case with a warm cache, timed from
  outside the process (interpreter start, imports, numba's cache loading: what a user waits);
* peak_memory_MB: peak resident memory of a fresh process synthesising the 60 s case to disk;
* split: where the time goes (posture, glottis + tract kernel, input/output);
* the 60-s run three ways in the same invocation, interleaved: pipelined (``--threads 2``, the
  default: signals.npz written on a second thread, then audio.wav and figure.png on two), serial
  (``--threads 1``), and the in-memory synthesis of the same run (EMG, posture, glottis and
  tract, only the radiated pressure kept): ``ratio_60s_to_in_memory`` is the pipelined run over
  it (the acceptance of issue 19), with the load average of the machine when measured.

The kernels are serial; the pipelined run uses a second core for the outputs.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _tiled_emg(path: Path, repeats: int = 25) -> Path:
    import corpora

    rec = corpora.read_emg(corpora.HIHIHI_EMG)
    data = np.tile(rec.data, (repeats, 1))
    corpora.write_emg(path, corpora.EmgRecording(data, rec.channels, rec.sr_Hz))
    return path


def _config_60s(path: Path, seconds: float) -> Path:
    import corpora

    from .scenario.config import read_toml

    raw = read_toml(corpora.HIHIHI_CONFIG)
    lines = [f'vowel = "{raw["vowel"]}"', "seed = 1", f"duration_s = {seconds}", "[lungs]",
             f"pressure_Pa = [[0.0, 1000.0], [{seconds}, 1500.0]]", "onset_s = 0.05", "[glottis]",
             "rest_length_m = 0.010", "[emg]", "hold = { IA = 0.35 }", "gain = { CT = 0.35 }"]  # fmt: skip
    path.write_text("\n".join(lines) + "\n")
    return path


def _time_run(emg, cfg, out: Path, threads: int | None = None, figure: bool = True) -> tuple[float, dict]:
    """Wall time of an EMG run to disk, into a new folder ``out``, and its split: EMG reading and
    processing, posture, glottis + tract kernel, collecting the signals (serial: writing them;
    pipelined: waiting for the writer thread), writing the outputs after the synthesis; pipelined
    also the writer thread's time, overlapped with the synthesis (not part of the sum)."""
    import shutil

    from .scenario.core import Scenario

    # each run writes a new folder: deleting the last one's 0.2 GB (0.04 s for 60 s; an overwrite with
    # --force deletes it too) is not timed
    if out.exists():
        shutil.rmtree(out)
    t0 = time.perf_counter()
    sc = Scenario.bundled(config=cfg) if emg is None else Scenario.from_files(emg, cfg)
    t1 = time.perf_counter()
    res = sc.write(out, force=True, progress=False, threads=threads, figure=figure)
    t2 = time.perf_counter()
    k = res["timing"]
    split = {"emg_s": t1 - t0, "posture_s": k["posture_s"], "glottis_tract_s": k["audio_s"],
             "collect_s": k["io_s"]}  # fmt: skip
    if "run_s" not in k:  # serial: the parts follow one another
        split["write_outputs_s"] = (t2 - t1) - k["posture_s"] - k["audio_s"] - k["io_s"]
        return t2 - t0, split
    # pipelined: posture (with the noise, counted in glottis_tract_s) on the preparing thread and the
    # signals.npz writer on a third, both overlapped with the kernel; what the kernel waited for each
    split.update(synthesis_wall_s=k["run_s"], wait_prepare_s=k["wait_prepare_s"], writer_thread_s=k["write_s"],
                 write_outputs_s=(t2 - t1) - k["run_s"])  # fmt: skip
    return t2 - t0, split


def _median(runs: list) -> tuple[float, dict]:
    """The median wall time of ``runs`` (each a (wall time, split) of :func:`_time_run`) and the
    split of the median run."""
    return statistics.median(r[0] for r in runs), sorted(runs, key=lambda r: r[0])[len(runs) // 2][1]


def _time_memory(emg, cfg) -> float:
    """Wall time of the same EMG run synthesised in memory (EMG reading and processing, posture,
    glottis and tract, serial; only p_out_Pa kept, no file written)."""
    from .scenario.core import Scenario

    t0 = time.perf_counter()
    sc = Scenario.bundled(config=cfg) if emg is None else Scenario.from_files(emg, cfg)
    sc.synthesize(signals=["p_out_Pa"])
    return time.perf_counter() - t0


def compare(emg, cfg, out: Path, repeat: int = 3) -> dict:
    """The 60-s run pipelined, serial and in memory, interleaved ``repeat`` times after a warm-up
    of each: the medians, the runs, the pipelined and serial splits, and the load average before
    and after (under :func:`run`'s keys)."""
    load0 = os.getloadavg()
    _time_run(emg, cfg, out, 2), _time_run(emg, cfg, out, 1), _time_memory(emg, cfg)
    piped, serial, memory = [], [], []
    for _ in range(repeat):
        piped.append(_time_run(emg, cfg, out, 2))
        serial.append(_time_run(emg, cfg, out, 1))
        memory.append(_time_memory(emg, cfg))
    (p, p_split), (s, s_split), m = _median(piped), _median(serial), statistics.median(memory)
    return {"wall_s_60s": p, "split_60s_s": p_split, "in_memory_60s_s": m, "ratio_60s_to_in_memory": p / m,
            "wall_s_60s_serial": s, "split_60s_serial_s": s_split,
            "runs_60s_s": {"pipelined": [x[0] for x in piped], "serial": [x[0] for x in serial], "in_memory": memory},
            "load_average": {"before": load0, "after": os.getloadavg()}}  # fmt: skip


def _child(kind: str, tmp: str) -> None:
    """Run in a fresh process; print one JSON line."""
    import resource

    t = time.perf_counter()
    if kind == "tiny":
        from .scenario import config
        from .engine import pipeline

        pipeline.synthesize(config.resolve({"duration_s": 0.05}))
    elif kind == "60s":
        from .scenario.core import Scenario

        sc = Scenario.from_files(emg=Path(tmp) / "emg60.csv", config=Path(tmp) / "cfg60.toml")
        sc.write(Path(tmp) / "mem60", force=True, progress=False)
    wall = time.perf_counter() - t
    print(json.dumps({"wall_s": wall, "peak_rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))


def _spawn(kind: str, tmp: str, env=None) -> dict:
    """Run a child; its JSON line plus ``process_s``, the wall time of the whole process as seen
    from outside (interpreter start and every import included: what a user waits).  ``kind``
    "hihihi": ``python -m synth run`` of the bundled case, which prints no JSON line."""
    cmd = [sys.executable, "-m", "synth.bench", kind, tmp]
    if kind == "hihihi":
        cmd = [sys.executable, "-m", "synth", "run", "-o", str(Path(tmp) / "cold"), "--force", "--no-progress"]
    t = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    elapsed = time.perf_counter() - t
    if r.returncode != 0:
        raise RuntimeError(f"benchmark child {kind} failed: {r.stderr[-500:]}")
    res = {} if kind == "hihihi" else json.loads(r.stdout.strip().splitlines()[-1])
    res["process_s"] = elapsed
    return res


def only_60s(repeat: int = 3, seconds: float = 60.0, figure: bool = True) -> dict:
    """The long run alone (``synth bench --only 60s``): its median wall time over ``repeat`` runs
    after a warm-up, at the default threads, with or without figure.png; for comparing two
    commits run by run (docs/benchmarks.md)."""
    with tempfile.TemporaryDirectory(prefix="synth-bench-") as tmp:
        tmpp = Path(tmp)
        emg = _tiled_emg(tmpp / "emg60.csv", repeats=int(np.ceil(seconds / 2.4)))
        cfg = _config_60s(tmpp / "cfg60.toml", seconds)
        load0 = os.getloadavg()
        runs = [_time_run(emg, cfg, tmpp / "long", figure=figure) for _ in range(repeat + 1)][1:]  # after a warm-up
    wall, split = _median(runs)
    return {"wall_s_60s": wall, "realtime_factor_60s": seconds / wall, "audio_s_60s": seconds, "figure": figure,
            "runs_60s_s": [r[0] for r in runs], "split_60s_s": split,
            "load_average": {"before": load0, "after": os.getloadavg()}}  # fmt: skip


def run(repeat: int = 3, seconds: float = 60.0) -> dict:
    with tempfile.TemporaryDirectory(prefix="synth-bench-") as tmp:
        tmpp = Path(tmp)
        _tiled_emg(tmpp / "emg60.csv", repeats=int(np.ceil(seconds / 2.4)))
        _config_60s(tmpp / "cfg60.toml", seconds)
        with tempfile.TemporaryDirectory() as cache:
            env = {**os.environ, "NUMBA_CACHE_DIR": cache}
            cold = _spawn("tiny", tmp, env)
            warm = _spawn("tiny", tmp, env)
        cold_run = min(_spawn("hihihi", tmp)["process_s"] for _ in range(2))  # default cache, warm after the first
        mem = _spawn("60s", tmp)
        hi = [_time_run(None, None, tmpp / "hi") for _ in range(repeat + 1)][1:]
        three = compare(tmpp / "emg60.csv", tmpp / "cfg60.toml", tmpp / "long", repeat)
    hi_s, long_s = _median(hi)[0], three["wall_s_60s"]
    return {
        "machine": {"cpu_count": os.cpu_count(), "python": sys.version.split()[0], "platform": sys.platform},
        "realtime_factor_hihihi": 2.4 / hi_s,
        "realtime_factor_60s": seconds / long_s,
        "wall_s_hihihi": hi_s,
        "wall_s_60s": long_s,
        "audio_s_60s": seconds,
        "compile_s": cold["wall_s"] - warm["wall_s"],
        "cold_run_hihihi_s": cold_run,
        "peak_memory_MB": mem["peak_rss_MB"],
        "repeat": repeat,
        **three,  # (its wall_s_60s is long_s, above)
    }


if __name__ == "__main__":
    _child(sys.argv[1], sys.argv[2])
