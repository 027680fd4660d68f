"""Hostile inputs to the configuration, area-function, TextGrid, label-table and replay readers and
to the posture integrator (issue 35, items 10 and 11 and the TOML keys that collide with internal
names), written from the issue's description and run through the command line.

Every attack runs in a child process under tests/hostile.py's address-space limit (2 GiB) and a
timeout; each must end in one line (``synth: error: ...``, exit status 2, no traceback) that
names the file and the key, row or value, at a peak resident memory of at most 1 GB.  The same
file runs against an old checkout with ``SYNTH_HOSTILE_ROOT`` set (the before/after table of
docs/reliability.md), so it uses nothing of the code under attack in this process: the attack
files are made here with the standard library and numpy, and every run is a child.

Attack classes of our own, beyond the issue's list: names with a NUL byte, a newline, a
bidirectional override or 100 000 characters (Unicode path and key tricks); keys equal but for
their case; a replayed configuration that reaches a device through ``../``; TextGrids with a
lying byte-order mark, an infinite or astronomic ``size`` and times of 1e300; a TOML of a million
breakpoints; an .npz whose array header declares more than its member holds.
"""

from __future__ import annotations

import io
import json
import os
import struct
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest

import hostile

MODAL = "duration_s = 0.05\nvowel = \"aa\"\n[activation]\nCT = 0.1\nTA = 0.25\nLCA = 0.5\nIA = 0.5\n"


def refused(result: hostile.Result, *names: str, max_s: float | None = None) -> str:
    """The one-line refusal of ``result``, which must name each of ``names``; within memory and,
    with ``max_s``, within that many seconds."""
    line = result.one_line_error()
    result.within_memory()
    for name in names:
        assert name in line, line
    if max_s is not None:
        assert result.wall_s <= max_s, f"{result.wall_s:.1f} s: {line}"
    return line


def device(tmp_path: Path, name: str, kind: str) -> Path:
    """``name`` in tmp_path as a symlink to /dev/zero or a FIFO that no one writes."""
    p = tmp_path / name
    if kind == "devzero":
        p.symlink_to("/dev/zero")
    else:
        os.mkfifo(p)
    return p


#: a child that runs several command lines in one process (synth.cli.main), so that the many
#: small cases of a class cost one interpreter; per case its status, stderr and any traceback
_BATCH = r"""
import contextlib, io, json, sys, traceback
from synth import cli
out = []
for argv in json.loads(sys.argv[1]):
    err, tb = io.StringIO(), ""
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = cli.main(argv)
        except SystemExit as exc:
            rc = exc.code
        except BaseException:
            rc, tb = None, traceback.format_exc()
    out.append({"rc": rc, "err": err.getvalue() + tb})
print("BATCH" + json.dumps(out))
"""


def batch(cases: dict, *, timeout: float = 120) -> dict:
    """{name: argv} run in one child under the limits; {name: its one-line error}.  Every case
    must be refused in one line (exit 2, no traceback); the child within memory."""
    names = list(cases)
    r = hostile.run([sys.executable, "-c", _BATCH, json.dumps([list(map(str, cases[n])) for n in names])],
                    timeout=timeout)  # fmt: skip
    assert not r.timed_out, f"the batch ran past {timeout} s: {r.err[-1500:]}"
    assert r.rc == 0 and "BATCH" in r.out, f"rc {r.rc}: {r.err[-3000:]}"
    r.within_memory()
    results = json.loads(r.out.split("BATCH", 1)[1])
    lines, bad = {}, []
    for name, res in zip(names, results):
        errs = [x for x in res["err"].splitlines() if x.strip()]
        if res["rc"] != 2 or "Traceback" in res["err"] or len(errs) != 1 or not errs[0].startswith("synth: error:"):
            bad.append(f"{name}: rc {res['rc']}: {res['err'][-600:]}")
        else:
            lines[name] = errs[0]
    assert not bad, "\n".join(bad)
    return lines


def toml_runs(tmp_path: Path, cases: dict, prefix: str = "") -> dict:
    """{name: the argv of ``synth run`` on a configuration file of ``cases[name]``'s text}, the
    file named after the case (spaces as underscores), or ``prefix`` and its index where a prefix
    is given (names that are no file names)."""
    argv = {}
    for k, (key, text) in enumerate(cases.items()):
        p = tmp_path / (f"{prefix}{k}.toml" if prefix else f"{key.replace(' ', '_')}.toml")
        p.write_text(text)
        argv[key] = ["run", p, "-o", tmp_path / "out", "--no-progress"]
    return argv


def run_json(folder: Path, config: dict, **extra) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "run.json").write_text(json.dumps({"config": config, "seed": 1, **extra}), encoding="utf-8")
    return folder / "run.json"


def activations_npz(path: Path) -> None:
    t = np.array([0.0, 0.05])
    np.savez(path, t_s=t, **{f"activation_{m}": np.full(2, v) for m, v in
                             (("CT", 0.1), ("TA", 0.25), ("LCA", 0.5), ("PCA", 0.0), ("IA", 0.5))})  # fmt: skip


def sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def npz_bomb(path: Path, name: str = "recording", n_values: int = 200_000_000) -> None:
    """An .npz whose one member, ``name``.npy, inflates to ``n_values`` float64 zeros (1.6 GB by
    default) from a file of 1.6 MB: a real archive (np.load reads it back), its deflate stream
    one 16-MB block of zeros repeated after full flushes."""
    hdr = io.BytesIO()
    np.lib.format.write_array_header_1_0(hdr, {"descr": "<f8", "fortran_order": False, "shape": (n_values,)})
    head = hdr.getvalue()
    zeros = bytes(16 << 20)
    k, rest = divmod(8 * n_values, len(zeros))
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    first = c.compress(head) + c.flush(zlib.Z_FULL_FLUSH)
    block = c.compress(zeros) + c.flush(zlib.Z_FULL_FLUSH)
    comp = first + block * k + c.compress(zeros[:rest]) + c.flush(zlib.Z_FINISH)
    crc = zlib.crc32(head)
    for _ in range(k):
        crc = zlib.crc32(zeros, crc)
    crc = zlib.crc32(zeros[:rest], crc)
    size = len(head) + 8 * n_values
    fname = f"{name}.npy".encode()
    local = struct.pack("<4sHHHHHIIIHH", b"PK\x03\x04", 20, 0, 8, 0, 0x21, crc, len(comp), size, len(fname), 0)
    central = struct.pack("<4sHHHHHHIIIHHHHHII", b"PK\x01\x02", 20, 20, 0, 8, 0, 0x21, crc, len(comp), size,
                          len(fname), 0, 0, 0, 0, 0, 0)  # fmt: skip
    eocd = struct.pack("<4sHHHHIIH", b"PK\x05\x06", 0, 0, 1, 1, len(central) + len(fname),
                       len(local) + len(fname) + len(comp), 0)  # fmt: skip
    path.write_bytes(local + fname + comp + central + fname + eocd)


def textgrid(path: Path, intervals, xmax: float, *, encoding: str = "utf-8", bom: bytes = b"") -> None:
    lines = ['File type = "ooTextFile"', 'Object class = "TextGrid"', "", "xmin = 0", f"xmax = {xmax!r}",
             "tiers? <exists>", "size = 1", "item []:", "    item [1]:", '        class = "IntervalTier"',
             '        name = "phones"', "        xmin = 0", f"        xmax = {xmax!r}",
             f"        intervals: size = {len(intervals)}"]  # fmt: skip
    for j, (a, b, label) in enumerate(intervals, 1):
        lines += [f"        intervals [{j}]:", f"            xmin = {a!r}", f"            xmax = {b!r}",
                  f'            text = "{label}"']  # fmt: skip
    path.write_bytes(bom + ("\n".join(lines) + "\n").encode(encoding))


# --- item 10: readers take regular files only, under a size cap ---------------------------------


@pytest.mark.parametrize("kind", ["devzero", "fifo"])
@pytest.mark.parametrize("route", ["run", "config", "sweep"])
def test_a_device_or_a_fifo_as_a_toml_file_is_refused(tmp_path, route, kind):
    """/dev/zero (a symlink x.toml) or a FIFO with no writer, as a run configuration, as the
    --config of the bundled EMG, or as synth sweep's experiment file (one shared TOML loader)."""
    x = device(tmp_path, "x.toml", kind)
    argv = {"run": ["run", x], "config": ["run", "--config", x], "sweep": ["sweep", x]}[route]
    refused(hostile.synth(*argv, "-o", tmp_path / "out", "--no-progress", timeout=30), "x.toml", max_s=30)
    assert not (tmp_path / "out").exists()


def test_a_million_breakpoints_are_refused_by_the_configuration_s_size(tmp_path):
    """A TOML of 10^6 lung-pressure breakpoints (about 16 MB) is over the configuration's size cap:
    refused before it is parsed, not parsed for a minute into hundreds of MB."""
    x = tmp_path / "million.toml"
    rows = ",".join(f"[{i * 1e-7:.7f},800]" for i in range(1_000_000))
    x.write_text(MODAL + "[lungs]\npressure_Pa = [" + rows + "]\n")
    refused(hostile.synth("run", x, "-o", tmp_path / "out", "--no-progress", timeout=60), "million.toml", "limit",
            max_s=20)  # fmt: skip


@pytest.mark.parametrize("kind", ["devzero", "fifo"])
def test_a_device_or_a_fifo_as_a_vowel_is_refused(tmp_path, kind):
    x = device(tmp_path, "x.csv", kind)
    cfg = tmp_path / "c.toml"
    cfg.write_text(MODAL.replace('vowel = "aa"', f'vowel = "{x}"'))
    refused(hostile.synth("run", cfg, "-o", tmp_path / "out", "--no-progress", timeout=30), "x.csv", max_s=30)


@pytest.mark.parametrize("kind", ["devzero", "fifo"])
def test_a_device_or_a_fifo_as_a_textgrid_is_refused(tmp_path, kind):
    x = device(tmp_path, "x.TextGrid", kind)
    cfg = tmp_path / "c.toml"
    cfg.write_text(MODAL)
    refused(hostile.synth("run", cfg, "--articulation", x, "-o", tmp_path / "out", "--no-progress", timeout=30),
            "x.TextGrid", max_s=30)  # fmt: skip


@pytest.mark.parametrize("kind", ["devzero", "fifo"])
def test_a_device_or_a_fifo_as_a_label_table_is_refused(tmp_path, kind):
    x = device(tmp_path, "x.csv", kind)
    cfg = tmp_path / "c.toml"
    cfg.write_text(MODAL)
    tg = tmp_path / "p.TextGrid"
    textgrid(tg, [(0.0, 0.05, "AA1")], 0.05)
    refused(hostile.synth("run", cfg, "--articulation", tg, "--phone-table", x, "-o", tmp_path / "out",
                          "--no-progress", timeout=30), "x.csv", max_s=30)  # fmt: skip


@pytest.mark.parametrize("kind", ["devzero", "fifo"])
def test_a_device_or_a_fifo_as_a_replayed_run_json_is_refused(tmp_path, kind):
    folder = tmp_path / "run"
    folder.mkdir()
    device(folder, "run.json", kind)
    refused(hostile.synth("run", "--replay", folder, "-o", tmp_path / "out", timeout=30), "run.json", max_s=30)


@pytest.mark.parametrize("case", ["absolute-devzero", "dotdot", "symlink-out", "symlink-devzero", "fifo"])
def test_a_replay_reads_its_stored_activations_inside_its_run_folder_only(tmp_path, case):
    """activations.npz as run.json names it: an absolute /dev/zero (with a sha256, which the old
    replay hashed forever), ../ to a real table outside the folder, a symlink out of it, a
    symlink to /dev/zero, a FIFO: each refused in one line naming run.json and the file."""
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    activations_npz(outside / "activations.npz")
    folder = tmp_path / "run"
    folder.mkdir()
    name = "activations.npz"
    if case == "absolute-devzero":
        name = "/dev/zero"
    elif case == "dotdot":
        name = "../elsewhere/activations.npz"
    elif case == "symlink-out":
        (folder / name).symlink_to(outside / "activations.npz")
    elif case == "symlink-devzero":
        (folder / name).symlink_to("/dev/zero")
    else:
        os.mkfifo(folder / name)
    digest = sha256(outside / "activations.npz")
    cfg = {"duration_s": 0.05, "vowel": "aa", "activation": "activations.npz"}
    run_json(folder, cfg, activation_input={"file": name, "sha256": digest})
    line = refused(hostile.synth("run", "--replay", folder, "-o", tmp_path / "out", timeout=30), "run.json", max_s=30)
    assert "outside the run folder" in line or "regular file" in line, line
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("case", ["emg-file-devzero", "emg-npz-fifo", "emg-npz-symlink-out"])
def test_a_replay_refuses_an_emg_file_that_is_a_device_or_outside_its_folder(tmp_path, case):
    """An EMG run's file: /dev/zero named as the EMG file (the old replay hashed it forever); the
    stored recording emg.npz as a FIFO, or as a symlink out of the run folder."""
    folder = tmp_path / "run"
    folder.mkdir()
    emg = {"file": "emg.npz", "kind": "raw"}
    if case == "emg-file-devzero":
        emg["file"] = "/dev/zero"
    elif case == "emg-npz-fifo":
        os.mkfifo(folder / "emg.npz")
    else:
        np.savez(tmp_path / "emg.npz", recording=np.zeros((100, 1)), recording_channels=np.array(["CT"]),
                 recording_sr_Hz=1000.0, recording_t0_s=0.0)  # fmt: skip
        (folder / "emg.npz").symlink_to(tmp_path / "emg.npz")
    run_json(folder, {"duration_s": 0.05, "vowel": "aa", "emg": emg}, emg_input={"sha256": "0" * 64})
    line = refused(hostile.synth("run", "--replay", folder, "-o", tmp_path / "out", timeout=30), "run.json", max_s=30)
    assert "regular file" in line or "outside the run folder" in line, line


def test_a_stored_recording_bomb_is_refused_before_it_inflates(tmp_path):
    """An emg.npz of 1.6 MB whose recording inflates to 1.6 GB: refused from its zip directory
    (the member's declared size) before a byte is inflated."""
    folder = tmp_path / "run"
    folder.mkdir()
    npz_bomb(folder / "emg.npz")
    run_json(folder, {"duration_s": 0.05, "vowel": "aa", "emg": {"file": "emg.npz", "kind": "raw"}},
             emg_input={"sha256": sha256(folder / "emg.npz")})  # fmt: skip
    refused(hostile.synth("run", "--replay", folder, "-o", tmp_path / "out", timeout=60), "emg.npz", max_s=30)


def test_an_npz_whose_header_declares_more_than_its_member_holds_is_refused(tmp_path):
    """activations.npz whose t_s.npy declares 10^12 values in a member of a few hundred bytes
    (np.load would allocate 8 TB from the header before reading)."""
    import zipfile

    folder = tmp_path / "run"
    folder.mkdir()
    activations_npz(tmp_path / "real.npz")
    hdr = io.BytesIO()
    np.lib.format.write_array_header_1_0(hdr, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)})
    with zipfile.ZipFile(tmp_path / "real.npz") as src, zipfile.ZipFile(folder / "activations.npz", "w") as zf:
        for info in src.infolist():
            data = hdr.getvalue() + bytes(16) if info.filename == "t_s.npy" else src.read(info)
            zf.writestr(info.filename, data)
    run_json(folder, {"duration_s": 0.05, "vowel": "aa", "activation": "activations.npz"},
             activation_input={"file": "activations.npz"})  # fmt: skip
    refused(hostile.synth("run", "--replay", folder, "-o", tmp_path / "out", timeout=30), "activations.npz",
            "t_s.npy", max_s=30)  # fmt: skip


def test_posture_steps_are_bounded_before_they_are_allocated(tmp_path):
    """synth posture with 100 s at dt 1e-6 (10^8 steps, 35 GB of track) and posture.simulate of
    an hour at 1e-7, both inside their documented ranges: refused before allocating."""
    line = refused(hostile.synth("posture", "--activate", "PCA=1", "--duration", "100", "--dt", "1e-6", "-o",
                                 tmp_path / "out", timeout=30), "duration", "dt", "limit", max_s=30)  # fmt: skip
    assert "100" in line and "1e-06" in line
    r = hostile.python("import sys, posture\n"
                       "try:\n    posture.simulate(posture.Activation.constant(PCA=1.0), 3600.0, dt_s=1e-7)\n"
                       "except posture.ParameterError as exc:\n    print(exc); sys.exit(2)\n", timeout=30)  # fmt: skip
    assert r.rc == 2 and "limit" in r.out, (r.rc, r.out, r.err[-2000:])
    r.within_memory()


def test_a_textgrid_of_1e5_intervals_is_refused_for_a_short_run(tmp_path):
    """10^5 phones of 10 ms for a run of 0.5 s: the phone tier is bounded by the run's duration
    (the old reader took 154 s, re-reading a preset at every vowel breakpoint)."""
    cfg = tmp_path / "c.toml"
    cfg.write_text(MODAL.replace("duration_s = 0.05", "duration_s = 0.5"))
    tg = tmp_path / "long.TextGrid"
    labels = ("AA1", "IY1", "UW1", "EH1")
    textgrid(tg, [(j * 0.01, (j + 1) * 0.01, labels[j % 4]) for j in range(100_000)], 1000.0)
    line = refused(hostile.synth("run", cfg, "--articulation", tg, "-o", tmp_path / "out", "--no-progress",
                                 timeout=90), "long.TextGrid", "100000 intervals", max_s=45)  # fmt: skip
    assert "c.toml" not in line


def test_many_vowel_breakpoints_cost_linear_time(tmp_path):
    """100 000 vowel breakpoints in a configuration of 0.05 s: each preset is read once, not at
    every breakpoint (the old score re-read it three times per breakpoint: minutes)."""
    cfg = tmp_path / "c.toml"
    n = 100_000
    rows = ",".join(f'[{k * 1e-3:.3f},"{"i" if k == n - 1 else "aa"}"]' for k in range(n))
    cfg.write_text(MODAL.replace('vowel = "aa"', f"vowel = [{rows}]"))
    r = hostile.synth("run", cfg, "-o", tmp_path / "out", "--no-progress", timeout=90)
    assert r.rc == 0, r.err[-2000:]
    r.within_memory()
    assert r.wall_s < 45, r.wall_s


def test_many_first_order_vowel_breakpoints_cost_linear_time(tmp_path):
    """A first-order score of 4 000 vowel breakpoints over 15 s (the red team's S03 at a quarter of
    its size: 17 000 over 60 s held the studio's only synthesis slot for minutes): each block adds
    its settled switches once, so the run costs what its synthesis costs."""
    cfg = tmp_path / "c.toml"
    n = 4000
    rows = ",".join(f'[{k * 15.0 / n:.5f},"{("aa", "i", "u")[k % 3]}"]' for k in range(n))
    text = MODAL.replace('vowel = "aa"', f"vowel = [{rows}]").replace("duration_s = 0.05", "duration_s = 15.0")
    cfg.write_text("sample_rate_Hz = 8000\n" + text + '[articulation]\ntransition = "first_order"\n')
    r = hostile.synth("run", cfg, "-o", tmp_path / "out", "--no-progress", "--threads", "1", timeout=120)
    assert r.rc == 0, r.err[-2000:]
    r.within_memory()
    assert r.wall_s < 60, r.wall_s


# --- item 11: one line, not a traceback -----------------------------------------------------------


def test_integers_of_hundreds_of_digits_are_one_line_naming_the_key(tmp_path):
    big = "9" * 400
    cases = {
        "seed": f"seed = {big}\n",
        "sample_rate_Hz": f"sample_rate_Hz = {big}\n",
        "duration_s": f"duration_s = -{big}\n",
        "lungs.pressure_Pa": f"[lungs]\npressure_Pa = [[{big}, 800]]\n",
        "glottis.rest_length_m": f"[glottis]\nrest_length_m = {big}\n",
        "posture.dt_s": f"[posture]\ndt_s = {big}\n",
        "activation.CT": f"[activation]\nCT = {big}\n",
        "int-str limit": f"seed = {'9' * 5000}\n",
    }
    argv = toml_runs(tmp_path, cases)
    folder = tmp_path / "replayed"
    (folder).mkdir()
    (folder / "run.json").write_text('{"config": {"duration_s": 0.05, "seed": ' + big + "}}")
    argv["run.json seed"] = ["run", "--replay", folder, "-o", tmp_path / "out"]
    lines = batch(argv)
    for key, line in lines.items():
        file = "run.json" if key == "run.json seed" else f"{key.replace(' ', '_')}.toml"
        assert file in line, line
        if key not in ("int-str limit",):
            assert key.split(".")[-1].split(" ")[-1] in line and "allowed range" in line, line
        assert len(line) < 400, line


def test_nesting_thousands_deep_is_one_line(tmp_path):
    cases = {
        "arrays 5000": "a = " + "[" * 5000 + "1" + "]" * 5000 + "\n",
        "arrays 500": "a = " + "[" * 500 + "1" + "]" * 500 + "\n",
        "inline tables 3000": "a = " + "{b = " * 3000 + "1" + "}" * 3000 + "\n",
        "dotted headers 3000": "[" + ".".join(["a"] * 3000) + "]\nx = 1\n",
    }
    argv = toml_runs(tmp_path, cases)
    exp = tmp_path / "experiment.toml"
    exp.write_text("[base]\n" + "x = " + "[" * 3000 + "]" * 3000 + "\n")
    argv["experiment"] = ["sweep", exp, "-o", tmp_path / "sweep"]
    folder = tmp_path / "replayed"
    folder.mkdir()
    (folder / "run.json").write_text('{"config": ' + "[" * 100_000 + "]" * 100_000 + "}")
    argv["run.json"] = ["run", "--replay", folder, "-o", tmp_path / "out"]
    for key, line in batch(argv).items():
        file = {"experiment": "experiment.toml", "run.json": "run.json"}.get(key, f"{key.replace(' ', '_')}.toml")
        assert file in line, line


def _area_csv(rows, header="section,x_start_cm,length_cm,area_cm2"):
    return "# a hostile area function\n" + header + "\n" + "".join(f"{k + 1},{k * 0.4:.4f},{ln},{a}\n"
                                                                 for k, (ln, a) in enumerate(rows))  # fmt: skip


def test_hostile_area_functions_are_one_line_naming_the_row(tmp_path):
    good = [(0.4, 2.0)] * 10
    files = {
        "inf": _area_csv(good[:3] + [(0.4, "inf")] + good[:3]),
        "huge": _area_csv(good[:3] + [(0.4, "1e10")]),
        "negative": _area_csv(good[:3] + [(0.4, "-1")]),
        "nan": _area_csv(good[:3] + [(0.4, "nan")]),
        "long_sections": _area_csv([(1e10, 2.0)] * 2),
        "too_many": _area_csv([(0.001, 2.0)] * 20_001),
        "too_long": _area_csv([(5.0, 2.0)] * 40),
    }
    argv = {}
    for key, text in files.items():
        (tmp_path / f"{key}.csv").write_text(text)
    (tmp_path / "binary.csv").write_bytes(np.random.default_rng(35).bytes(4000))
    (tmp_path / "nul.csv").write_bytes(_area_csv(good).encode().replace(b"2.0", b"2\x00", 1))
    for key in list(files) + ["binary", "nul"]:
        cfg = tmp_path / f"{key}.toml"
        cfg.write_text(MODAL.replace('vowel = "aa"', f'vowel = "{tmp_path / (key + ".csv")}"'))
        argv[key] = ["run", cfg, "-o", tmp_path / "out", "--no-progress"]
    lines = batch(argv)
    for key, line in lines.items():
        assert f"{key}.csv" in line, line
    for key in ("inf", "huge", "negative", "nan"):
        assert "row 6" in lines[key] or "row 5" in lines[key], lines[key]
        assert "area_cm2" in lines[key] and "allowed range (0, 100] cm^2" in lines[key], lines[key]
    assert "length_cm" in lines["long_sections"] and "row 3" in lines["long_sections"]


def test_a_textgrid_s_bad_times_name_the_textgrid_not_the_toml(tmp_path):
    cfg = tmp_path / "modal.toml"
    cfg.write_text(MODAL)
    grids = {
        "late": ([(0.0, 1.0, "sil"), (1.0, 5000.0, "AA1")], 5000.0),
        "astronomic": ([(0.0, 1.0, "sil"), (1.0, 1e300, "AA1")], 1e300),
        "stop_late": ([(0.0, 1.0, "AA1"), (1.0, 4000.0, "P"), (4000.0, 4001.0, "IY1")], 4001.0),
    }
    argv = {}
    for key, (intervals, xmax) in grids.items():
        textgrid(tmp_path / f"{key}.TextGrid", intervals, xmax)
        argv[key] = ["run", cfg, "--articulation", tmp_path / f"{key}.TextGrid", "-o", tmp_path / "out", "--no-progress"]
    for key, line in batch(argv).items():
        assert f"{key}.TextGrid" in line and "modal.toml" not in line, line
        assert "interval 2" in line and "3600" in line, line


# --- keys that collide with internal names ---------------------------------------------------------


def test_keys_that_collide_with_internal_names_are_refused(tmp_path):
    cases = {
        "__class__": "__class__ = 1\n",
        "model": "model = 1\n",
        "config": "[config]\nvowel = \"i\"\n",
        "__init__": "__init__ = 1\n",
        "glottis.__dict__": "[glottis]\n__dict__ = 1\n",
        "tract.__class__": "[tract]\n__class__ = 1\n",
        "posture.__init__": "[posture]\n__init__ = 1\n",
        "activation.__class__": "[activation]\n__class__ = 1\n",
        "lungs.__class__": "[lungs]\n__class__ = 1\n",
        "articulation.__class__": "vowel = [[0, \"i\"], [0.04, \"aa\"]]\n[articulation]\n__class__ = 1\n",
        "constriction[1].__class__": "[[constriction]]\nplace = \"labial\"\nclosing_s = 0.01\nrelease_s = 0.02\n"
                                     "__class__ = 1\n",
        "vowel = __init__": "vowel = \"__init__\"\n",
        "posture.parameter_set": "[posture]\nparameter_set = \"__class__\"\n",
        "tract.subglottal": "[tract]\nsubglottal = \"__class__\"\n",
    }
    argv = toml_runs(tmp_path, cases, prefix="c")
    for key, line in batch(argv).items():
        word = key.split(" = ")[-1].split(".")[-1]
        assert word in line, line


# --- attacks of our own -----------------------------------------------------------------------------


def test_unicode_tricks_in_names_and_keys_stay_one_line(tmp_path):
    """A NUL byte in a preset name and in a CSV path, names of 100 000 characters, a newline and
    a right-to-left override in a key, and a configuration file whose name holds a newline and a
    forged second error line: each one line, the characters escaped."""
    cases = {
        "nul name": 'vowel = "i\\u0000"\n',
        "nul path": 'vowel = "/tmp/x\\u0000.csv"\n',
        "long name": f'vowel = "{"a" * 100_000}"\n',
        "long path": f'vowel = "/{"b" * 100_000}.csv"\n',
        "newline key": '"dur\\nation_s" = 1\n',
        "rtl key": '[activation]\n"\\u202eCT" = 1\n',
    }
    argv = toml_runs(tmp_path, cases, prefix="u")
    forged = tmp_path / "x\nsynth: error: forged.toml"
    forged.write_text("duration_s = [1\n")
    argv["newline file"] = ["run", str(forged), "-o", tmp_path / "out", "--no-progress"]
    lines = batch(argv)
    assert "\u202e" not in lines["rtl key"] and "\\u202e" in lines["rtl key"]
    assert "\\n" in lines["newline key"] and "\\n" in lines["newline file"]
    for key in ("long name", "long path"):
        assert len(lines[key]) < 1000, len(lines[key])


def test_keys_equal_but_for_their_case_are_refused(tmp_path):
    p = tmp_path / "case.toml"
    p.write_text(MODAL.replace("CT = 0.1", "ct = 0.1\nCT = 0.9"))
    refused(hostile.synth("run", p, "-o", tmp_path / "out", "--no-progress", timeout=30), "case.toml", "CT", "twice")


@pytest.mark.parametrize("key", ["vowel", "tract.subglottal"])
def test_a_replayed_configuration_that_reaches_a_device_through_dotdot_is_refused(tmp_path, key):
    """run.json's config names an area function as ../../../dev/zero (a preset name with ../)."""
    folder = tmp_path / "run"
    cfg = {"duration_s": 0.05, "activation": {"CT": 0.1}}
    dotdot = "../" * (len(tmp_path.parts) + 2) + "dev/zero"
    if key == "vowel":
        cfg["vowel"] = dotdot
    else:
        cfg["tract"] = {"subglottal": dotdot}
    run_json(folder, cfg)
    refused(hostile.synth("run", "--replay", folder, "-o", tmp_path / "out", timeout=30), "run.json", "dev/zero",
            max_s=30)  # fmt: skip


def test_textgrid_encoding_and_count_tricks_are_one_line(tmp_path):
    """A UTF-16 byte-order mark before UTF-8 text of odd length (a lying BOM), a UTF-8 BOM before
    bytes that are not UTF-8, 'size = 1e999' (infinite), 'size = 1e300' with nothing after it, and a TextGrid
    over the size cap: one line naming the TextGrid."""
    cfg = tmp_path / "modal.toml"
    cfg.write_text(MODAL)
    ok = [(0.0, 0.05, "AA1")]
    textgrid(tmp_path / "lying_bom.TextGrid", ok, 0.05, bom=b"\xff\xfe")
    with open(tmp_path / "lying_bom.TextGrid", "ab") as f:
        f.write(b"x" if (tmp_path / "lying_bom.TextGrid").stat().st_size % 2 == 0 else b"")
    (tmp_path / "utf8_bom.TextGrid").write_bytes(b"\xef\xbb\xbf" + b'File type = "ooTextFile"\n\xff\xfe\xfd\n')
    base = (tmp_path / "lying_bom.TextGrid").read_bytes()[2:].decode("utf-8", "replace")
    for key, size in (("size_inf", "1e999"), ("size_1e300", "1e300")):
        (tmp_path / f"{key}.TextGrid").write_text(base.replace("intervals: size = 1", f"intervals: size = {size}"))
    big = tmp_path / "oversized.TextGrid"
    textgrid(big, ok, 0.05)
    with open(big, "a") as f:
        f.write(("! " + "x" * 1_000_000 + "\n") * 17)
    argv = {key: ["run", cfg, "--articulation", tmp_path / f"{key}.TextGrid", "-o", tmp_path / "out", "--no-progress"]
            for key in ("lying_bom", "utf8_bom", "size_inf", "size_1e300", "oversized")}  # fmt: skip
    for key, line in batch(argv).items():
        assert f"{key}.TextGrid" in line, line


# --- the red team's findings (kept apart, run against the hardened code) ---------------------------
@pytest.mark.parametrize("band", ["[30000, 40000]", "[7990, 7999]", "[1e300, 1e308]"])
def test_an_aspiration_band_above_nyquist_is_one_line(tmp_path, band):
    """S02/C01: the noise filter's band must lie below half the sample rate (a 35-line traceback,
    or a 'diverged' line blaming the sample rate, before)."""
    cfg = tmp_path / "c.toml"
    cfg.write_text("sample_rate_Hz = 16000\n" + MODAL + f"[tract]\naspiration_band_Hz = {band}\n")
    refused(hostile.synth("run", cfg, "-o", tmp_path / "out", "--no-progress"), "aspiration_band_Hz", "0.45 x the sample rate")


def test_an_empty_phone_table_is_refused(tmp_path):
    """C03: an empty --phone-table was ignored silently."""
    table = tmp_path / "empty.csv"
    table.write_text("# nothing here\n")
    grid = tmp_path / "p.TextGrid"
    grid.write_text('File type = "ooTextFile"\nObject class = "TextGrid"\n\nxmin = 0\nxmax = 0.05\ntiers? <exists>\n'
                    'size = 1\nitem []:\n    item [1]:\n        class = "IntervalTier"\n        name = "phones"\n'
                    '        xmin = 0\n        xmax = 0.05\n        intervals: size = 1\n        intervals [1]:\n'
                    '            xmin = 0\n            xmax = 0.05\n            text = "aa"\n')  # fmt: skip
    cfg = tmp_path / "c.toml"
    cfg.write_text(MODAL)
    res = hostile.synth("run", cfg, "--articulation", grid, "--phone-table", table, "-o", tmp_path / "out",
                        "--no-progress")  # fmt: skip
    refused(res, "empty.csv", "maps no label")


@pytest.mark.parametrize("damage", ["encrypted", "complex"])
def test_a_stored_table_that_is_encrypted_or_complex_is_one_line(tmp_path, damage):
    """C06: a replayed activations.npz whose member is flagged encrypted (RuntimeError from
    zipfile) or holds complex numbers (numpy's ComplexWarning, and a run)."""
    t = np.linspace(0.0, 0.05, 6)
    code = (f"import numpy as np, synth; t = np.linspace(0, 0.05, 6); "
            f"synth.Scenario.from_activations(t, {{'LCA': 0.5 + 0 * t, 'IA': 0.5 + 0 * t}}).write({str(tmp_path / 'run')!r})")  # fmt: skip
    assert hostile.python(code).rc == 0
    npz = tmp_path / "run" / "activations.npz"
    if damage == "complex":
        arrays = dict(np.load(npz))
        arrays["activation_TA"] = arrays["activation_TA"].astype(complex) + 1j
        np.savez(npz, **arrays)
        blob = json.loads((tmp_path / "run" / "run.json").read_text())
        blob["activation_input"].pop("sha256", None)
        (tmp_path / "run" / "run.json").write_text(json.dumps(blob))
    else:
        raw = bytearray(npz.read_bytes())
        at = 0
        while (at := raw.find(b"PK\x03\x04", at)) >= 0:  # every local header, and the directory's entries
            raw[at + 6] |= 1
            at += 4
        at = 0
        while (at := raw.find(b"PK\x01\x02", at)) >= 0:
            raw[at + 8] |= 1
            at += 4
        npz.write_bytes(bytes(raw))
        blob = json.loads((tmp_path / "run" / "run.json").read_text())
        blob["activation_input"].pop("sha256", None)
        (tmp_path / "run" / "run.json").write_text(json.dumps(blob))
    del t
    res = hostile.synth("run", "--replay", tmp_path / "run" / "run.json", "-o", tmp_path / "again", "--no-progress")
    refused(res, "activations.npz")
    assert "Warning" not in res.err


def test_a_nul_byte_in_an_argument_is_one_line(tmp_path):
    """F12: from Python (a shell cannot pass a NUL) a ValueError traceback before."""
    code = (f"import sys; from synth.cli import main; "
            f"sys.exit(main(['run', {str(tmp_path / 'c.toml')!r}, '-o', 'o\\x00x']))")
    (tmp_path / "c.toml").write_text(MODAL)
    refused(hostile.python(code), "NUL byte")


def test_an_edf_record_of_nan_seconds_is_one_line(tmp_path):
    """A red-team 'fragile' case: a record duration of nan passed the > 0 check."""
    import corpora

    path = tmp_path / "nan.edf"
    corpora.write_emg(path, corpora.EmgRecording(np.zeros((2000, 2)), ("PCA", "TA"), 1000.0, path=str(path)))
    raw = bytearray(path.read_bytes())
    raw[244:252] = b"nan     "
    path.write_bytes(bytes(raw))
    refused(hostile.synth("run", path, "-o", tmp_path / "out", "--no-progress"), "nan.edf", "record duration")
