"""synth studio under a long session (issue 17; not in .ci/run): continuous streaming into headless
chromium for 10 minutes while a slider moves every half second.

Reports the transport latency the page measured for every move (slider event -> the first sample
computed with it leaving the worklet, plus AudioContext.baseLatency + outputLatency), the audio
underruns the page's worklet counted, the server's resident memory (VmRSS of the ``synth studio``
process) after a warm-up and at the end, the server's compute time per 20-ms block, and the load
average of the machine (others' work disturbs a live stream on a shared machine).  Targets:
latency <= 150 ms, no underruns, memory growth <= 50 MB.

    python benchmarks/bench_studio.py [--seconds 600] [--json OUT.json]
    python benchmarks/bench_studio.py --screenshot docs/figures/studio.png    # the page of docs/studio.md

Needs chromium (tests/setup_browser.sh) and Playwright (the test extra).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import socket
import subprocess
import sys
import time
import urllib.request

import numpy as np

WARMUP_S = 20.0


def rss_MB(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def cpu_s(pid: int) -> float:
    """CPU time (user + system, s) of a process so far."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(port: int) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", "synth", "studio", "--no-browser", "--port", str(port)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/health", timeout=2):
                return proc
        except OSError:
            time.sleep(0.2)
    proc.kill()
    raise SystemExit("synth studio did not start")


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=600.0)
    ap.add_argument("--move-every", type=float, default=0.5, help="seconds between slider moves")
    ap.add_argument("--json", help="write the figures here too")
    ap.add_argument("--screenshot", help="instead: a scripted session (CT steps, a PCA pull), then a screenshot (PNG)")
    ap.add_argument("--seed", type=int, default=17)
    args = ap.parse_args(argv)
    from playwright.sync_api import sync_playwright

    exe = os.environ.get("SYNTH_CHROMIUM") or shutil.which("chromium")
    if exe is None:
        raise SystemExit("no chromium: run tests/setup_browser.sh")
    rnd = random.Random(args.seed)
    port = free_port()
    server = start_server(port)
    samples = []
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=exe, args=["--autoplay-policy=no-user-gesture-required",
                                                                   "--no-sandbox", "--mute-audio"])  # fmt: skip
            page = browser.new_page(viewport={"width": 1400, "height": 820})
            problems = []
            page.on("pageerror", lambda e: problems.append(str(e)))
            page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
            page.goto(f"http://127.0.0.1:{port}/")
            page.click("#start")
            page.wait_for_function("window.studio.started && window.studio.receivedTotal > 44100", timeout=60000)
            if args.screenshot:  # a scripted session for docs/figures/studio.png, then no benchmark
                for key, v, wait in (("p_lung", 1.0, 1.0), ("CT", 0.1, 1.5), ("CT", 0.2, 1.5), ("CT", 0.3, 1.5),
                                     ("PCA", 0.6, 0.8), ("PCA", 0.0, 1.5)):  # fmt: skip
                    page.evaluate("([k, v]) => { const s = document.getElementById('s_' + k); s.value = v;"
                                  " s.dispatchEvent(new Event('input')); }", [key, v])
                    page.wait_for_timeout(wait * 1000)
                page.screenshot(path=args.screenshot)
                browser.close()
                print(f"wrote {args.screenshot}")
                return {}
            t_start = time.monotonic()
            moves = {"CT": (0.05, 0.4), "TA": (0.1, 0.5), "LCA": (0.3, 0.8), "p_lung": (0.6, 1.6)}
            base = None
            next_sample = 0.0
            while (now := time.monotonic() - t_start) < args.seconds:
                key = rnd.choice(list(moves))
                lo, hi = moves[key]
                page.evaluate("([k, v]) => { const s = document.getElementById('s_' + k); s.value = v;"
                              " s.dispatchEvent(new Event('input')); }", [key, round(rnd.uniform(lo, hi), 2)])
                if now >= WARMUP_S and base is None:
                    base = page.evaluate("({u: studio.underruns, s: studio.starvedFrames, n: studio.latencies_ms.length})")
                    base["rss_MB"] = rss_MB(server.pid)
                    base["cpu_s"], base["t"] = cpu_s(server.pid), time.monotonic()
                if now >= next_sample:
                    samples.append({"t_s": round(now, 1), "rss_MB": rss_MB(server.pid), "load1": os.getloadavg()[0],
                                    **page.evaluate("({u: studio.underruns, q: studio.queuedSamples})")})
                    next_sample += 10.0
                page.wait_for_timeout(args.move_every * 1000)
            end = page.evaluate("({u: studio.underruns, s: studio.starvedFrames, lat: studio.latencies_ms,"
                                " comp: studio.blocks.map(b => b.compute_ms), played: studio.played,"
                                " late: studio.lateBlocks, replaced: studio.replacedSamples, stale: studio.staleBlocks})")
            browser.close()
        rss_end = rss_MB(server.pid)
        cpu_share = (cpu_s(server.pid) - base["cpu_s"]) / (time.monotonic() - base["t"]) if base else float("nan")
    finally:
        server.terminate()
        server.wait(10)
    base = base or {"u": 0, "s": 0, "n": 0, "rss_MB": samples[0]["rss_MB"] if samples else float("nan")}
    lat = np.array(end["lat"][base["n"]:] if len(end["lat"]) > base["n"] else end["lat"])
    comp = np.array([c for c in end["comp"] if c is not None])
    loads = [s["load1"] for s in samples]
    res = {
        "seconds": args.seconds,
        "warmup_s": WARMUP_S,
        "moves_measured": int(lat.size),
        "latency_ms": {"median": float(np.median(lat)), "p95": float(np.percentile(lat, 95)),
                       "max": float(lat.max()), "over_150": int((lat > 150).sum())} if lat.size else None,
        "underruns_after_warmup": end["u"] - base["u"],
        "underruns_total": end["u"],
        "starved_ms_after_warmup": 1000.0 * (end["s"] - base["s"]) / 44100,
        "late_replacements": end["late"],
        "stale_blocks_played": end["stale"],
        "replaced_s_per_move": end["replaced"] / 44100 / max(1, len(end["lat"])),
        "server_rss_MB": {"after_warmup": base["rss_MB"], "end": rss_end, "growth": rss_end - base["rss_MB"],
                          "max": max(s["rss_MB"] for s in samples)},
        "server_cpu_share_of_one_core": cpu_share,
        "compute_ms_per_block_last_600": {"median": float(np.median(comp)), "p95": float(np.percentile(comp, 95)),
                                          "max": float(comp.max())} if comp.size else None,
        "load_average_1min": {"min": min(loads), "median": float(np.median(loads)), "max": max(loads)},
        "page_errors": problems,
        "samples": samples,
    }  # fmt: skip
    text = json.dumps(res, indent=2)
    print(text)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text)
    return res


if __name__ == "__main__":
    main()
