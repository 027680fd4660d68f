"""Issue 35, the work a file asks for: sweeps' designs, ``synth compare --warp``, the Dask
scheduler, ``--workers``, resumed folders and bad experiment files (items 5, 6, 7, 10 and 11), and
attacks of our own in classes the issue does not list (factor names that alias one another,
non-finite factor values, hostile scheduler addresses, compare inputs with absurd rates or forged
run folders, a damaged results.csv on resume, a voice map of too many cells).

Every attack runs through the command line in a child process under tests/hostile.py's
address-space limit (2 GiB) and a timeout, and is written from the issue's description, so the
same file runs against an old checkout (``SYNTH_HOSTILE_ROOT``) for the before/after table.
"""

from __future__ import annotations

import json
import os
import socket
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import hostile
import numpy as np
import pytest
import soundfile as sf

RECORDINGS = Path(__file__).resolve().parent / "data" / "recordings"
#: a sweep's refusal of a bad experiment file: imports, validation (the machine is shared)
REFUSAL_S = 60
#: the scheduler's timeout the issue names, and what a refusal may take beyond it
SCHEDULER_TIMEOUT_S = 20
SCHEDULER_GRACE_S = 5

SMALL_BASE = "[base]\nemg = 'bundled'\nduration_s = 0.3\n"


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def note(res: hostile.Result, **extra) -> None:
    """With HOSTILE_WORK_LOG set, append the attack's numbers (test, status, wall time, peak
    resident memory) to that file as a JSON line: the figures of the before/after table."""
    log = os.environ.get("HOSTILE_WORK_LOG")
    if log:
        with open(log, "a", encoding="utf-8") as f:
            f.write(json.dumps({"test": os.environ.get("PYTEST_CURRENT_TEST", "").split(" ")[0], "rc": res.rc,
                                "wall_s": round(res.wall_s, 2), "peak_MB": round(res.maxrss_bytes / 1e6), **extra}) + "\n")


def refused(res: hostile.Result, *words, **extra) -> str:
    """The one-line refusal of ``res``, which must name each of ``words``, within 1 GB."""
    note(res, **extra)
    line = res.one_line_error()
    for w in words:
        assert str(w) in line, line
    res.within_memory()
    return line


def in_parallel(calls):
    """Run the argument-less ``calls`` on threads (the children they start wait more than they
    compute) and return their results in order."""
    with ThreadPoolExecutor(max_workers=3) as ex:
        return list(ex.map(lambda f: f(), calls))


# --- item 5: the size of a grid ----------------------------------------------------------------------
def test_a_grid_of_1e10_runs_is_refused_from_its_size_before_it_is_built(tmp_path):
    """The issue's file of some 700 bytes: ten factors of ten levels, 1e10 runs."""
    levels = ", ".join(f"{i / 10:g}" for i in range(1, 11))
    exp = write(tmp_path / "huge_grid.toml", SMALL_BASE + "[factors]\n" + "".join(
        f"'{k}.{m}' = [{levels}]\n" for k in ("gain", "hold") for m in ("CT", "TA", "LCA", "PCA", "IA")))
    assert len(exp.read_bytes()) < 800
    res = hostile.synth("sweep", exp, "-o", tmp_path / "out", "--no-progress", timeout=REFUSAL_S)
    refused(res, "huge_grid.toml", "10000000000", "100000")
    assert not (tmp_path / "out").exists()


def test_a_grid_of_a_million_runs_has_the_random_designs_cap(tmp_path):
    exp = write(tmp_path / "million.toml", SMALL_BASE + "[factors]\n" + "".join(
        f"'{k}' = [{', '.join(f'{0.8 + i / 50:g}' for i in range(10))}]\n"
        for k in ("gain.CT", "gain.TA", "gain.LCA", "gain.PCA", "lungs.scale", "hold.IA")))
    res = hostile.synth("sweep", exp, "-o", tmp_path / "out", "--no-progress", timeout=REFUSAL_S)
    refused(res, "million.toml", "1000000", "100000")
    assert not (tmp_path / "out").exists()


def test_a_factor_cannot_list_more_levels_than_the_cap(tmp_path):
    """TOML has no range syntax, so a factor's levels are as many as the file spells out; a random
    design may still draw from a list, which is bounded too (and {min, max} must be finite)."""
    many = ", ".join(f"{1 + i * 1e-6:.6f}" for i in range(20000))
    exp = write(tmp_path / "many.toml", SMALL_BASE + f"[design]\ntype = 'random'\nn = 3\n[factors]\n'gain.TA' = [{many}]\n")
    refused(hostile.synth("sweep", exp, "-o", tmp_path / "out", "--no-progress", timeout=REFUSAL_S),
            "many.toml", "gain.TA", "20000")  # fmt: skip
    assert not (tmp_path / "out").exists()


# --- item 6: compare --warp --------------------------------------------------------------------------
def _voiced_like(seconds: float, sr: int, seed: int, delay_s: float = 0.0) -> np.ndarray:
    """A voiced-like signal: a harmonic source at a wandering F0 (110-150 Hz), in syllables of
    0.25 s every 0.4 s, and a little noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * sr)) / sr
    phase = 2 * np.pi * np.cumsum(130 + 20 * np.sin(2 * np.pi * 0.3 * t)) / sr
    src = sum(np.sin(k * phase) / k for k in range(1, 12))
    gate = (((t - delay_s) % 0.4) < 0.25).astype(float)
    env = np.convolve(gate, np.ones(int(0.01 * sr)) / int(0.01 * sr), mode="same")
    return (0.2 * src * env + 0.002 * rng.standard_normal(t.size)).astype(np.float32)


#: the two-minute --warp's stated time (docs/reliability.md): about 30 s on the shared 2-core
#: development machine; the test allows for a busy one
WARP_120S_S = 180


def test_compare_warp_of_two_minute_recordings_stays_under_1_gb(tmp_path):
    """Two 120-s recordings (8 kHz, 16-bit: cheap to make): the full DTW's cost matrices alone
    were 12001 x 12001 x 24 doubles (25.8 GiB)."""
    a, b = tmp_path / "a.wav", tmp_path / "b.wav"
    sf.write(a, _voiced_like(120, 8000, 1), 8000, subtype="PCM_16")
    sf.write(b, _voiced_like(120, 8000, 2, delay_s=0.05), 8000, subtype="PCM_16")
    res = hostile.synth("compare", a, b, "-o", tmp_path / "out", "--warp", timeout=WARP_120S_S + 60)
    note(res)
    assert res.rc == 0, res.err[-3000:]
    res.within_memory()
    assert res.wall_s < WARP_120S_S
    out = json.loads((tmp_path / "out" / "compare.json").read_text())
    assert out["alignment"] == "dtw" and len(out["dtw_path_s"]) > 100
    # the path follows the 50-ms delay: the band (12 s each way here) does not bind
    path = np.array(out["dtw_path_s"])
    inside = (path[:, 0] > 5) & (path[:, 0] < 115)
    assert np.median(path[inside, 1] - path[inside, 0]) == pytest.approx(0.05, abs=0.02)


def test_a_side_longer_than_compare_takes_is_refused_from_its_header(tmp_path):
    """A side beyond compare's stated length (120 s; here 10 minutes at 8 kHz) is refused before
    it is read or analysed, with one line naming the file."""
    a, b = tmp_path / "short.wav", tmp_path / "ten_minutes.wav"
    sf.write(a, _voiced_like(2, 8000, 1), 8000, subtype="PCM_16")
    sf.write(b, np.zeros(600 * 8000, dtype=np.int16) + 1, 8000, subtype="PCM_16")
    res = hostile.synth("compare", a, b, "-o", tmp_path / "out", "--warp", timeout=WARP_120S_S)
    refused(res, "ten_minutes.wav", "120")
    assert res.wall_s < 60 and not (tmp_path / "out").exists()


def test_a_warp_whose_band_would_be_too_large_is_refused_before_the_analyses():
    """Through the Python API, which takes arrays of any length: sides of 20 and 15 minutes ask
    for more than MAX_DTW_CELLS, and are refused before they are analysed."""
    res = hostile.python("import time, numpy as np\n"
                         "from synth.measures import compare\n"
                         "from synth.exceptions import InputError\n"
                         "x = np.sin(np.arange(1200 * 1200) * 0.7)\n"
                         "t0 = time.monotonic()\n"
                         "try:\n"
                         "    compare.compare((x, 1200.0), (x[: 900 * 1200], 1200.0), warp=True)\n"
                         "except InputError as exc:\n"
                         "    print(round(time.monotonic() - t0, 2), exc)\n", timeout=300)  # fmt: skip
    note(res)
    assert res.rc == 0 and "MAX_DTW_CELLS" in res.out, res.err[-2000:]
    assert float(res.out.split()[0]) < 5
    res.within_memory()


_BAND_CHECK = r"""
import json, sys
import numpy as np
import soundfile as sf
from fractions import Fraction
from scipy.signal import resample_poly
from synth.measures import compare

def full_dtw(sim_x, rec_x, sr):
    # the unconstrained DTW that --warp computed before the band (d672324), in plain numpy/Python
    ta, A = compare._band_frames(sim_x, sr)
    tb, B = compare._band_frames(rec_x, sr)
    cost = np.sqrt(((A[:, :, None] - B[:, None, :]) ** 2).sum(axis=0))
    n, m = cost.shape
    D = np.full((n + 1, m + 1), np.inf)
    D[0, 0] = 0.0
    for i in range(1, n + 1):
        row, up, c = D[i], D[i - 1], cost[i - 1]
        for j in range(1, m + 1):
            row[j] = c[j - 1] + min(up[j], row[j - 1], up[j - 1])
    i, j, path = n, m, []
    while i > 0 and j > 0:
        path.append((ta[i - 1], tb[j - 1]))
        k = int(np.argmin([D[i - 1, j - 1], D[i - 1, j], D[i, j - 1]]))
        i, j = (i - 1, j - 1) if k == 0 else (i - 1, j) if k == 1 else (i, j - 1)
    return np.array(path[::-1]), (A.shape[1], B.shape[1])

def side(path, delay_s=0.0, new_sr=None):
    x, sr = sf.read(path)
    x = x.mean(axis=1) if x.ndim > 1 else x
    x = np.concatenate([np.zeros(int(round(delay_s * sr))), x])
    if new_sr:
        q = Fraction(new_sr / sr).limit_denominator(1000)
        x, sr = resample_poly(x, q.numerator, q.denominator), new_sr
    return x, sr

rec = sys.argv[1]
report = {"same": [], "binds": None}
pairs = [(side(rec + "/hello.wav"), side(rec + "/hello.wav", 0.123, 22050)),
         (side(rec + "/kristoff.wav"), side(rec + "/kristoff.wav", 0.123, 22050)),
         (side(rec + "/vaiueo2d.wav"), side(rec + "/vaiueo2d.wav", 0.4, 22050)),
         (side(rec + "/hello.wav"), side(rec + "/kristoff.wav"))]
for (xs, ss), (xr, sr_) in pairs:
    sa, sb = compare.analyse(xs, ss), compare.analyse(xr, sr_)
    x1, x2, sr = compare.common_rate(sa, sb)
    ref, (n, m) = full_dtw(x1, x2, sr)
    got = compare.dtw_path(x1, x2, sr)
    report["same"].append(bool(got.shape == ref.shape and np.array_equal(got, ref)))
# where the band binds: the same 12 s, the recorded side 4 s later (and 4 s shorter at its end),
# so the unconstrained path runs 400 frames off the diagonal, past the band's 121
sr = 2000
rng = np.random.default_rng(5)
t = np.arange(12 * sr) / sr
voiced = np.searchsorted(np.cumsum(rng.uniform(0.1, 0.5, 60)), t) % 2 == 0  # stretches of 0.1-0.5 s
f0 = np.interp(t, np.linspace(0, 12, 40), rng.uniform(90, 400, 40))
x = np.sin(2 * np.pi * np.cumsum(f0) / sr) * voiced + 0.3 * rng.standard_normal(t.size) * ~voiced
y = np.concatenate([np.zeros(4 * sr), x[: x.size - 4 * sr]])
ref, (n, m) = full_dtw(x, y, sr)
got = compare.dtw_path(x, y, sr)
ta = compare._band_frames(x, sr)[0]
off = lambda p: int(np.max(np.abs(np.searchsorted(ta, p[:, 0]) - np.searchsorted(ta, p[:, 1]))))
report["binds"] = {"radius": compare.dtw_band_radius(n, m), "differs": not np.array_equal(got, ref),
                   "max_off": off(got), "max_off_unconstrained": off(ref)}
print(json.dumps(report))
"""


def test_the_band_leaves_the_warp_as_it_was_where_it_does_not_bind(tmp_path):
    """The banded DTW gives the unconstrained path bit for bit wherever that path keeps inside
    the band (every pair of the bundled recordings, and compare's own tests), and where the band
    binds its path keeps within the radius."""
    res = hostile.python(_BAND_CHECK.replace("sys.argv[1]", repr(str(RECORDINGS))), timeout=300)
    assert res.rc == 0, res.err[-3000:]
    report = json.loads(res.out.strip().splitlines()[-1])
    assert report["same"] == [True] * 4
    binds = report["binds"]
    assert binds["max_off_unconstrained"] > binds["radius"] >= binds["max_off"] and binds["differs"], binds


# --- item 7: a scheduler that never answers ------------------------------------------------------------
class _Listener:
    """A plain TCP server on loopback that accepts every connection and then never answers
    (``mode="silent"``) or closes it at once (``mode="close"``); records when it first accepted."""

    def __init__(self, mode: str):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(64)
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.mode, self.held, self.first_accept = mode, [], None
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            if self.first_accept is None:
                self.first_accept = time.monotonic()
            if self.mode == "close":
                conn.close()
            else:
                self.held.append(conn)

    def close(self):
        for c in self.held:
            c.close()
        self.sock.close()


def _timed(args, timeout):
    t0 = time.monotonic()
    res = hostile.synth(*args, timeout=timeout)
    return res, t0 + res.wall_s


def _scheduler_commands(tmp_path, address):
    exp = write(tmp_path / "exp.toml", SMALL_BASE + "[factors]\n'gain.TA' = [0.9, 1.1]\n")
    target = RECORDINGS / "hello.wav"
    return {
        "sweep": ["sweep", exp, "-o", tmp_path / "sweep", "--scheduler", address, "--no-progress"],
        "map": ["map", "--ct", "0.2,0.6", "--ta", "0.2", "--duration", "0.3", "-o", tmp_path / "map",
                "--scheduler", address, "--no-progress"],
        "fit": ["fit", target, "-o", tmp_path / "fit", "--scheduler", address, "--no-progress"],
    }  # fmt: skip


@pytest.mark.parametrize("mode", ["silent", "close"])
def test_a_scheduler_that_never_answers_fails_within_its_timeout(tmp_path, mode):
    """A server that accepts and never answers (or accepts and closes) ends synth sweep, synth map
    and synth fit with one line, within the 20-s timeout plus 5 s of the connection."""
    listeners = {k: _Listener(mode) for k in ("sweep", "map", "fit")}
    try:
        for k in listeners:
            (tmp_path / k).mkdir()
        cmds = {k: _scheduler_commands(tmp_path / k, listeners[k].address)[k] for k in listeners}
        limit = SCHEDULER_TIMEOUT_S + SCHEDULER_GRACE_S
        results = dict(zip(cmds, in_parallel([lambda a=a: _timed(a, timeout=limit + 60) for a in cmds.values()])))
        for k, (res, ended) in results.items():
            first = listeners[k].first_accept
            since = None if first is None else round(ended - first, 2)
            line = refused(res, "scheduler", listeners[k].address, command=k, since_accept_s=since)
            assert since is not None, f"{k} never connected: {line}"
            assert since <= limit, f"{k}: {since:.1f} s after the connection"
    finally:
        for lst in listeners.values():
            lst.close()


# --- item 10: --workers, a damaged folder on resume ----------------------------------------------------
def test_workers_has_a_cap(tmp_path):
    cap = 4 * (os.cpu_count() or 1)
    exp = write(tmp_path / "exp.toml", SMALL_BASE + "[factors]\n'gain.TA' = [1.0]\n")
    runs = [lambda: hostile.synth("sweep", exp, "-o", tmp_path / "a", "--workers", cap + 1, "--no-progress", timeout=90),
            lambda: hostile.synth("sweep", exp, "-o", tmp_path / "b", "--workers", 10**12, "--no-progress", timeout=90),
            lambda: hostile.synth("map", "--ct", "0.5", "--ta", "0.5", "-o", tmp_path / "m", "--workers", 10**12,
                                  "--no-progress", timeout=90)]  # fmt: skip
    for res in in_parallel(runs):
        assert res.wall_s < 60
        refused(res, "--workers", str(cap))
    assert not any((tmp_path / d).exists() for d in ("a", "b", "m", "m.partial"))


def _digest_of(exp: Path) -> str:
    res = hostile.python(f"from synth.sweep import experiments as e; "
                         f"print(e.experiment_digest(e.load_experiment({str(exp)!r})))", timeout=120)  # fmt: skip
    assert res.rc == 0, res.err[-2000:]
    return res.out.strip().splitlines()[-1]


def _snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): (os.readlink(p) if p.is_symlink() else p.read_bytes())
            for p in sorted(folder.rglob("*"))}


def test_a_cut_short_experiment_json_is_refused_on_resume(tmp_path):
    exp = write(tmp_path / "exp.toml", SMALL_BASE + "[factors]\n'gain.TA' = [0.9, 1.1]\n")
    out = tmp_path / "out"
    out.mkdir()
    stamp = json.dumps({"digest": _digest_of(exp), "experiment": {}, "source": str(exp)}, indent=2)
    (out / "experiment.json").write_text(stamp[: len(stamp) // 2])
    (out / "results.csv").write_text("run_id,status\n0,ok\n")
    before = _snapshot(out)
    refused(hostile.synth("sweep", exp, "-o", out, "--no-progress", timeout=REFUSAL_S), str(out), "experiment.json")
    assert _snapshot(out) == before


# own attack class: a damaged results.csv on resume (bytes that are not UTF-8, a field over the
# CSV reader's limit, a link to /dev/zero, whose one endless "line" it would read until memory ran
# out)
@pytest.mark.parametrize("damage", ["binary", "huge_field", "devzero"])
def test_a_damaged_results_csv_is_refused_on_resume(tmp_path, damage):
    exp = write(tmp_path / "exp.toml", SMALL_BASE + "[factors]\n'gain.TA' = [0.9, 1.1]\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / "experiment.json").write_text(json.dumps({"digest": _digest_of(exp)}))
    if damage == "binary":
        (out / "results.csv").write_bytes(b"run_id,status\n0,ok\n\xff\xfe\x00garbage\n")
    elif damage == "huge_field":
        (out / "results.csv").write_text('run_id,status\n0,"' + "x" * 200_000 + '"\n')
    else:
        (out / "results.csv").symlink_to("/dev/zero")
    before = _snapshot(out)
    refused(hostile.synth("sweep", exp, "-o", out, "--no-progress", timeout=REFUSAL_S), "results.csv")
    assert _snapshot(out) == before


# --- item 11: every bad experiment file gives one line naming the file and the key ---------------------
BIG = "9" * 400
BAD_FILES = {
    "level_of_400_digits": (SMALL_BASE + f"[factors]\n'gain.TA' = [1.0, {BIG}]\n", "factors.gain.TA"),
    "seed_of_400_digits": (SMALL_BASE + f"[design]\nseed = {BIG}\n[factors]\n'gain.TA' = [1.0]\n", "design.seed"),
    "duration_of_400_digits": (f"[base]\nemg = 'bundled'\nduration_s = {BIG}\n[factors]\n'gain.TA' = [1.0]\n", "duration_s"),
    "n_of_400_digits": (SMALL_BASE + f"[design]\ntype = 'random'\nn = {BIG}\n[factors]\n'gain.TA' = [1.0]\n", "design.n"),
    "integer_of_5000_digits": (SMALL_BASE + f"[factors]\n'gain.TA' = [{'9' * 5000}]\n", ""),
    "nested_5000_deep": (SMALL_BASE + "[factors]\n'gain.TA' = " + "[" * 5000 + "]" * 5000 + "\n", ""),
    "base_not_a_table": ("base = 'x'\n[factors]\n'gain.TA' = [1.0]\n", "base"),
    "design_not_a_table": ("design = 3\n" + SMALL_BASE + "[factors]\n'gain.TA' = [1.0]\n", "design"),
    "measures_not_a_table": ("measures = [1]\n" + SMALL_BASE + "[factors]\n'gain.TA' = [1.0]\n", "measures"),
    "emg_a_number": ("[base]\nemg = 3\n[factors]\n'gain.TA' = [1.0]\n", "base.emg"),
    "config_a_number": ("[base]\nconfig = 3\n[factors]\n'gain.TA' = [1.0]\n", "base.config"),
    "emg_path_too_long": ("[base]\nemg = '" + "a" * 5000 + "'\n[factors]\n'gain.TA' = [1.0]\n", "base.emg"),
    "seed_a_string": (SMALL_BASE + "[design]\nseed = 'x'\n[factors]\n'gain.TA' = [1.0]\n", "design.seed"),
    "random_with_a_negative_seed": (SMALL_BASE + "[design]\ntype = 'random'\nn = 2\nseed = -1\n[factors]\n'gain.TA' = [1.0]\n",
                                    "design.seed"),
    "a_bad_level_between_good_ones": (SMALL_BASE + "[factors]\n'gain.TA' = [0.9, 'x', 1.1]\n", "gain.TA"),
    "a_date_as_a_level": (SMALL_BASE + "[factors]\n'gain.TA' = [1979-05-27]\n", "factors.gain.TA"),
}  # fmt: skip


def all_refused(tmp_path: Path, files: dict, prefix: str = "") -> None:
    """Each of ``files`` ({name: (text, key)}) as the experiment file ``prefix + name``.toml:
    ``synth sweep`` refuses it in one line naming the file and the key, and makes no output
    folder; every failure is reported, not the first only."""
    paths = {name: write(tmp_path / f"{prefix}{name}.toml", text) for name, (text, _) in files.items()}
    results = in_parallel([lambda p=p, n=n: hostile.synth("sweep", p, "-o", tmp_path / f"out_{n}", "--no-progress",
                                                          timeout=REFUSAL_S) for n, p in paths.items()])  # fmt: skip
    failures = []
    for (name, (_, key)), res in zip(files.items(), results):
        try:
            refused(res, f"{prefix}{name}.toml", key)
            assert not (tmp_path / f"out_{name}").exists()
        except AssertionError as exc:
            failures.append(f"{name}: {str(exc)[:300]}")
    assert not failures, "\n".join(failures)


def test_every_bad_experiment_file_gives_one_line_naming_the_file_and_key(tmp_path):
    all_refused(tmp_path, BAD_FILES)


# --- attacks of our own --------------------------------------------------------------------------------
# class: factor names that alias one another or hide non-ASCII characters (case and Unicode case
# folding, leading zeros, Unicode digits, a Cyrillic letter that looks Latin)
ALIASES = {
    "case": ("'hold.IA' = [0.2]\n'hold.ia' = [0.5]\n", "hold.IA"),
    "dotless_i": ("'hold.IA' = [0.2]\n'hold.\u0131a' = [0.5]\n", "hold."),
    "leading_zero": ("'constriction.1.area_m2' = [0.0]\n'constriction.01.area_m2' = [0.0001]\n", "constriction."),
    "superscript_digit": ("'constriction.\u00b2.area_m2' = [0.0]\n", "constriction."),
    "cyrillic_letter": ("'gain.\u0422A' = [1.0]\n", "gain."),
}


def test_factor_names_that_alias_or_hide_characters_are_refused(tmp_path):
    all_refused(tmp_path, {k: (SMALL_BASE + "[factors]\n" + text, key) for k, (text, key) in ALIASES.items()}, "alias_")


# class: non-finite factor values (NaN and infinite levels, a {min, max} whose span overflows)
@pytest.mark.parametrize("factors, key", [
    ("'lungs.scale' = [1.0, nan]\n", "lungs.scale"),
    ("'shift_s.PCA' = [-inf, 0.0]\n", "shift_s.PCA"),
    ("'gain.TA' = {min = -1e308, max = 1e308}\n", "gain.TA"),
    ("'gain.TA' = {min = 0.5, max = inf}\n", "gain.TA"),
])  # fmt: skip
def test_non_finite_factor_values_are_refused(tmp_path, factors, key):
    exp = write(tmp_path / "nonfinite.toml", SMALL_BASE + "[design]\ntype = 'random'\nn = 4\n[factors]\n" + factors)
    refused(hostile.synth("sweep", exp, "-o", tmp_path / "out", "--no-progress", timeout=REFUSAL_S), "nonfinite.toml", key)
    assert not (tmp_path / "out").exists()


# class: hostile scheduler addresses (a Unix socket's path, 100 000 characters, an empty one,
# control characters), refused at once, never taken for "no scheduler" or looked up
@pytest.mark.parametrize("address", ["/tmp/dask.sock", "tcp://" + "a" * 100_000 + ":8786", "", "tcp://host\n:1"])
def test_hostile_scheduler_addresses_are_refused_at_once(tmp_path, address):
    exp = write(tmp_path / "exp.toml", SMALL_BASE + "[factors]\n'gain.TA' = [1.0]\n")
    res = hostile.synth("sweep", exp, "-o", tmp_path / "out", "--scheduler", address, "--no-progress", timeout=90)
    refused(res)
    assert res.wall_s < 60


# class: compare inputs with absurd rates or a forged run folder (a WAV at 1 Hz or 100 Hz, a
# signals.npz whose header declares 10^10 samples, one whose times do not advance)
def _forged_run(folder: Path, n_declared: int, t_s) -> Path:
    import zipfile

    folder.mkdir()
    with zipfile.ZipFile(folder / "signals.npz", "w") as zf:
        for name, arr, shape in (("t_s", np.asarray(t_s, dtype=np.float64), None),
                                 ("p_out_Pa", np.zeros(16, dtype=np.float32), (n_declared,))):  # fmt: skip
            header = {"descr": arr.dtype.str, "fortran_order": False, "shape": shape or arr.shape}
            with zf.open(f"{name}.npy", "w") as f:
                np.lib.format.write_array_header_1_0(f, header)
                f.write(arr.tobytes())
    return folder


@pytest.mark.parametrize("case", ["rate_1_Hz", "rate_100_Hz", "npz_declares_1e10", "npz_times_stand_still"])
def test_compare_refuses_absurd_rates_and_forged_run_folders(tmp_path, case):
    good = tmp_path / "good.wav"
    sf.write(good, _voiced_like(1.0, 16000, 1), 16000)
    if case.startswith("rate"):
        bad = tmp_path / f"{case}.wav"
        sr = int(case.split("_")[1])
        sf.write(bad, np.random.default_rng(1).standard_normal(1000) * 0.1, sr)
        words = [bad.name, "Hz"]
    elif case == "npz_declares_1e10":
        bad = _forged_run(tmp_path / "bomb", 10**10, np.arange(8) / 44100)
        words = ["signals.npz"]
    else:
        bad = _forged_run(tmp_path / "still", 16, np.zeros(8))
        words = ["signals.npz"]
    for args in ([good, bad], [bad, good, "--warp"]):
        res = hostile.synth("compare", *args, "-o", tmp_path / "out", timeout=120)
        refused(res, *words)
        assert not (tmp_path / "out").exists()


# class: a voice map of more cells than a sweep may have (--ct and --ta of 400 levels each)
def test_a_voice_map_of_too_many_cells_is_refused_before_its_folder_is_made(tmp_path):
    levels = ",".join(f"{i / 400:.4f}" for i in range(400))
    res = hostile.synth("map", "--ct", levels, "--ta", levels, "-o", tmp_path / "m", "--no-progress", timeout=REFUSAL_S)
    refused(res, "--ct", "160000", "100000")
    assert not (tmp_path / "m").exists() and not (tmp_path / "m.partial").exists()


# red team C08: compare's and fit's readers take regular files only (a run folder's signals.npz or
# run.json, or the recording, linked to /dev/zero or made a FIFO with no writer)
@pytest.mark.parametrize("case", ["npz_devzero", "npz_fifo", "recording_fifo", "fit_npz_devzero", "fit_runjson_devzero"])
def test_compare_and_fit_read_no_device_or_fifo(tmp_path, case):
    good = tmp_path / "good.wav"
    sf.write(good, _voiced_like(1.0, 16000, 1), 16000)
    run = tmp_path / "run"
    run.mkdir()
    if case in ("npz_devzero", "fit_npz_devzero"):
        (run / "signals.npz").symlink_to("/dev/zero")
    elif case == "npz_fifo":
        os.mkfifo(run / "signals.npz")
    elif case == "fit_runjson_devzero":
        sf.write(run / "audio.wav", _voiced_like(1.0, 16000, 1), 16000)
        (run / "run.json").symlink_to("/dev/zero")
    if case == "recording_fifo":
        fifo = tmp_path / "rec.wav"
        os.mkfifo(fifo)
        res = hostile.synth("compare", good, fifo, "-o", tmp_path / "out", timeout=REFUSAL_S)
        refused(res, "rec.wav", "regular file")
    elif case.startswith("fit"):
        res = hostile.synth("fit", run, "-o", tmp_path / "out", "--workers", "1", "--no-progress", timeout=REFUSAL_S)
        refused(res, "regular file")
    else:
        res = hostile.synth("compare", run, good, "-o", tmp_path / "out", timeout=REFUSAL_S)
        refused(res, "signals.npz", "regular file")
    res.within_memory()
    assert not (tmp_path / "out").exists()


# red team W01: a sweep run too long to measure in memory (100 s at 192 kHz: 19.2 million samples,
# a worker at 1.6 GB before) is a failed row, refused before it is synthesized
def test_a_sweep_run_too_long_to_measure_in_memory_is_refused_before_it_runs(tmp_path):
    base = tmp_path / "base.toml"
    base.write_text('duration_s = 0.1\nsample_rate_Hz = 192000\nvowel = "i"\n[activation]\nLCA = 0.5\nIA = 0.5\n')
    exp = tmp_path / "exp.toml"
    exp.write_text(f'[base]\nconfig = "{base}"\n[factors]\nduration_s = [100]\n')
    res = hostile.synth("sweep", exp, "-o", tmp_path / "sw", "--workers", "1", "--no-progress", timeout=180)
    line = refused(res, "19200000 samples")
    res.within_memory()
    assert "limit of 6000000" in line
