"""A long EMG recording (issue 18): a 1-hour, 8-channel file at 10 kHz, as CSV and as EDF.

    python benchmarks/bench_long_emg.py [--seconds 3600] [--formats csv edf] [--whole] [--dir /tmp]

Generates the file (in chunks: the generator never holds more than a few seconds of it), runs
``synth run FILE -o OUT`` on it in a child process and prints its wall time, exit status, first
line of stderr and peak resident memory (``resource.getrusage(RUSAGE_CHILDREN)`` of a wrapper
process that runs only that command), then deletes the file and OUT.  A file over
``corpora.emg.MAX_EMG_VALUES`` is refused up front, from its header or its size: that refusal
is what is timed, as a command and as the ``corpora.read_emg`` call alone.  ``--whole`` also
reads and processes the whole file in Python with the limit lifted (``corpora.read_emg(...,
max_values=None)`` and ``corpora.activations``), to show what the limit protects against (the
1-hour CSV takes about 11 GB: run it only where that much memory is free).

The signals are white noise shaped by a slow activation (raw EMG: negative values, so the whole
processing chain runs); the CSV is fixed width, 82 bytes a row (2.95 GB for an hour), the EDF
16-bit (0.58 GB).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CHANNELS = ("CT", "TA", "LCA", "PCA", "IA", "EMG6", "EMG7", "EMG8")
RATE_HZ = 10_000
CHUNK_S = 10


def _signal(k: int, n: int, sr: int, c: int, rng) -> np.ndarray:
    """Rows k .. k+n-1 of the c channels: noise times a slow activation, in uV (|x| < 10000)."""
    t = (k + np.arange(n)) / sr
    env = 0.2 + 0.8 * (0.5 + 0.5 * np.sin(2 * np.pi * 0.3 * t[:, None] + np.arange(c)[None, :]))
    return np.clip(rng.standard_normal((n, c)) * 1500.0 * env, -9999.99, 9999.99)


def _digits(v: np.ndarray, width: int) -> np.ndarray:
    """Non-negative integers as zero-padded ASCII digits, (len(v), width) uint8."""
    out = np.empty((v.size, width), dtype=np.uint8)
    v = v.astype(np.int64)
    for j in range(width - 1, -1, -1):
        out[:, j] = 48 + v % 10
        v = v // 10
    return out


def write_csv(path: Path, seconds: float, sr: int = RATE_HZ, channels=CHANNELS, seed: int = 1) -> None:
    """A fixed-width CSV: t_s as SSSS.ffff, each channel as +DDDD.dd (uV), 82 bytes a row at 8 channels."""
    rng = np.random.default_rng(seed)
    n_total, c = int(round(seconds * sr)), len(channels)
    with open(path, "wb") as f:
        f.write((",".join(("t_s",) + tuple(channels)) + "\n").encode())
        for k in range(0, n_total, CHUNK_S * sr):
            n = min(CHUNK_S * sr, n_total - k)
            i = k + np.arange(n)
            row = [_digits(i // sr, 4), np.full((n, 1), 46, np.uint8), _digits((i % sr) * (10_000 // sr), 4)]
            x = _signal(k, n, sr, c, rng)
            cents = np.rint(np.abs(x) * 100).astype(np.int64)
            for j in range(c):
                sign = np.where(x[:, j] < 0, 45, 43).astype(np.uint8)[:, None]
                row += [np.full((n, 1), 44, np.uint8), sign, _digits(cents[:, j] // 100, 4),
                        np.full((n, 1), 46, np.uint8), _digits(cents[:, j] % 100, 2)]  # fmt: skip
            row.append(np.full((n, 1), 10, np.uint8))
            f.write(np.ascontiguousarray(np.concatenate(row, axis=1)).tobytes())


def write_edf(path: Path, seconds: float, sr: int = RATE_HZ, channels=CHANNELS, seed: int = 1) -> None:
    """A 16-bit EDF of 1-s records: the header from corpora.edf.write (one record whose range sets
    the physical limits), the record count patched, then the records streamed."""
    from corpora import edf

    rng = np.random.default_rng(seed)
    n_rec, c = int(seconds), len(channels)
    one = np.zeros((sr, c))
    one[0], one[1] = -10000.0, 10000.0
    edf.write(path, one, list(channels), sr, record_s=1.0)
    blob = bytearray(Path(path).read_bytes())
    header = 256 * (c + 1)
    blob[236:244] = str(n_rec).ljust(8).encode()
    pmin = float(blob[256 + 104 * c:256 + 104 * c + 8])
    pmax = float(blob[256 + 112 * c:256 + 112 * c + 8])
    with open(path, "wb") as f:
        f.write(bytes(blob[:header]))
        for r in range(n_rec):
            x = _signal(r * sr, sr, sr, c, rng)
            d = np.rint((x - pmin) * (65535.0 / (pmax - pmin)) - 32768).astype("<i2")
            f.write(np.ascontiguousarray(d.T).tobytes())  # a record: each channel's second in turn


def _measured(cmd: list[str], env=None) -> dict:
    """Run ``cmd`` in a wrapper process; wall time, status, stderr's first line, peak RSS (MB)."""
    wrapper = ("import json, resource, subprocess, sys, time\n"
               "t = time.perf_counter()\n"
               "p = subprocess.run(sys.argv[1:], capture_output=True, text=True)\n"
               "dt = time.perf_counter() - t\n"
               "rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024\n"
               "print(json.dumps({'rc': p.returncode, 'wall_s': dt, 'peak_rss_MB': rss,"
               " 'stderr': (p.stderr.strip().splitlines() or [''])[-1][:400],"
               " 'stdout': (p.stdout.strip().splitlines() or [''])[-1][:400]}))\n")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", wrapper, *cmd], capture_output=True, text=True, env=env)
    return json.loads(out.stdout)


REFUSAL = ("import json, resource, sys, time, corpora\n"
           "before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024\n"
           "t = time.perf_counter()\n"
           "try:\n"
           "    corpora.read_emg(sys.argv[1])\n"
           "    refused = False\n"
           "except corpora.ParameterError:\n"
           "    refused = True\n"
           "dt = time.perf_counter() - t\n"
           "after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024\n"
           "print(json.dumps({'refused': refused, 'call_s': dt, 'rss_before_MB': before, 'rss_after_MB': after}))\n")  # fmt: skip

WHOLE = ("import sys, time, corpora\n"
         "t = time.perf_counter()\n"
         "rec = corpora.read_emg(sys.argv[1], max_values=None)\n"
         "t1 = time.perf_counter()\n"
         "act = corpora.activations(rec)\n"
         "print(f'read {t1 - t:.1f} s, activations {time.perf_counter() - t1:.1f} s, {rec.n} samples x {len(rec.channels)} channels')\n")  # fmt: skip


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3600.0)
    ap.add_argument("--formats", nargs="+", default=["csv", "edf"], choices=["csv", "edf"])
    ap.add_argument("--whole", action="store_true", help="also read and process the whole file with the limit lifted")
    ap.add_argument("--dir", default=tempfile.gettempdir())
    args = ap.parse_args(argv)
    synth = str(Path(sys.executable).with_name("synth"))
    work = Path(tempfile.mkdtemp(prefix="long_emg_", dir=args.dir))
    results = {}
    try:
        for fmt in args.formats:
            path = work / f"long.{fmt}"
            t0 = time.perf_counter()
            (write_csv if fmt == "csv" else write_edf)(path, args.seconds)
            gen_s = time.perf_counter() - t0
            print(f"{fmt}: {path.stat().st_size / 1e9:.2f} GB, {args.seconds:g} s x {len(CHANNELS)} channels at "
                  f"{RATE_HZ} Hz, generated in {gen_s:.0f} s", flush=True)  # fmt: skip
            r = _measured([synth, "run", str(path), "-o", str(work / f"out_{fmt}"), "--no-progress"])
            print(f"  synth run: status {r['rc']}, {r['wall_s']:.2f} s, peak RSS {r['peak_rss_MB']:.0f} MB", flush=True)
            print(f"    {r['stderr'] if r['rc'] else r['stdout']}", flush=True)
            q = json.loads(subprocess.run([sys.executable, "-c", REFUSAL, str(path)], capture_output=True, text=True,
                                          check=True).stdout)  # fmt: skip
            print(f"  corpora.read_emg alone: {'refused' if q['refused'] else 'READ'} in {q['call_s'] * 1e3:.1f} ms; "
                  f"peak RSS {q['rss_before_MB']:.0f} MB after the imports, {q['rss_after_MB']:.0f} MB after the call",
                  flush=True)  # fmt: skip
            results[fmt] = {"size_bytes": path.stat().st_size, "synth_run": r, "read_emg": q}
            if args.whole:
                w = _measured([sys.executable, "-c", WHOLE, str(path)])
                print(f"  whole file in Python (limit lifted): status {w['rc']}, {w['wall_s']:.1f} s, "
                      f"peak RSS {w['peak_rss_MB']:.0f} MB; {w['stdout'] if w['rc'] == 0 else w['stderr']}", flush=True)
                results[fmt]["whole"] = w
            path.unlink()
            shutil.rmtree(work / f"out_{fmt}", ignore_errors=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if os.environ.get("BENCH_JSON"):
        print(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
