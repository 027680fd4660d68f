"""The pipelined run (``synth run``, the default on two cores: the next block prepared and the
last one written to signals.npz beside the kernel, the figure's first phase drawn beside the
run, audio.wav and the figure after the run on two threads) against the serial one (``--threads 1``): the same
files byte for byte, the same one-line errors, and no thread left running after an error.
Short runs cut into blocks of 0.1 s, so that several blocks are in flight; about 10 s in all."""

from __future__ import annotations

import errno
import functools
import os
import threading
from contextlib import contextmanager

import numpy as np
import pytest

from synth.cli import main
from synth.engine import kernels as SK
from synth.engine import pipeline
from synth.engine.engine import KernelState
from synth.products import audio, png
from synth.scenario import writing
from synth.results.sink import NpzSink
from synth.scenario import config


def _short_blocks(monkeypatch):
    """write_run's engine in blocks of 0.1 s (three blocks for 0.3 s)."""
    monkeypatch.setattr(writing, "Engine", functools.partial(pipeline.Engine, block_s=0.1))


def _cfg(tmp_path, duration_s=0.3):
    p = tmp_path / "c.toml"
    p.write_text(f"duration_s = {duration_s}\n")
    return p


@contextmanager
def no_thread_left():
    """The threads alive after the block are those alive before it."""
    before = set(threading.enumerate())
    yield
    assert set(threading.enumerate()) <= before, [t.name for t in set(threading.enumerate()) - before]


SCORED = ('duration_s = 0.3\nvowel = "aa"\n[[constriction]]\nplace = "labial"\nclosing_s = 0.1\nrelease_s = 0.2\n'
          "area_m2 = 0.0\n")  # fmt: skip


@pytest.mark.parametrize("case", ["static", "scored", "emg"])
def test_pipelined_and_serial_runs_write_the_same_bytes(tmp_path, monkeypatch, case):
    _short_blocks(monkeypatch)
    if case == "emg":  # the bundled |hi-hi-hi|: the figure's EMG panels
        args = []
        expect = ["audio.wav", "emg.npz", "emg_log.txt", "figure.png", "run.json", "signals.npz"]
    else:
        cfg = _cfg(tmp_path)
        if case == "scored":  # the articulation's panels, and events.TextGrid
            cfg.write_text(SCORED)
        args = [str(cfg)]
        expect = ["audio.wav", "figure.png", "run.json", "signals.npz"] + (["events.TextGrid"] if case == "scored" else [])
    files = {}
    for threads in ("1", "2"):
        out = tmp_path / f"out{threads}"
        with no_thread_left():
            assert main(["run", *args, "-o", str(out), "--no-progress", "--threads", threads]) == 0
        files[threads] = {p.name: p.read_bytes() for p in sorted(out.iterdir())}
    assert sorted(files["1"]) == sorted(expect + [".synth-written.json"])  # the manifest: what --force may replace
    for name in files["1"]:  # the figure too: drawn from the same envelopes, by the same code
        assert files["1"][name] == files["2"][name], name


def test_a_failure_drawing_the_figure_is_the_same_one_line_on_either_path(tmp_path, monkeypatch, capsys):
    cfg = _cfg(tmp_path, 0.05)

    def broken(*a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(png, "save", broken)
    errors = {}
    for threads in ("1", "2"):
        capsys.readouterr()
        with no_thread_left():
            assert main(["run", str(cfg), "-o", str(tmp_path / "out"), "--no-progress", "--threads", threads]) == 2
        errors[threads] = capsys.readouterr().err
        assert not (tmp_path / "out").exists()
    assert errors["1"] == errors["2"] == (f"synth: error: output folder {tmp_path / 'out'}: cannot write figure.png "
                                          "(No space left on device)\n")  # fmt: skip


def test_the_python_api_gives_the_same_signals_on_either_path():
    model = pipeline.build_model(config.resolve({"duration_s": 0.3}))
    got = {}
    for threads in (1, 2):
        sink = pipeline.MemorySink(model.n_samples)
        summary = pipeline.run(model, sink, block_s=0.1, threads=threads)
        got[threads] = sink.arrays
    assert ("write_s" in summary["timing"]) and set(got[1]) == set(got[2])
    for k in got[1]:
        assert np.array_equal(got[1][k], got[2][k]), k
    with pytest.raises(pipeline.InputError, match="threads = 3"):
        pipeline.run(model, pipeline.MemorySink(model.n_samples), threads=3)


def test_a_full_disk_in_the_writer_thread_is_the_same_one_line(tmp_path, monkeypatch, capsys):
    _short_blocks(monkeypatch)
    cfg = _cfg(tmp_path)
    real = NpzSink.write
    calls = {"n": 0}

    def second_block_fails(self, i0, t_s, out):
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(self, i0, t_s, out)

    monkeypatch.setattr(NpzSink, "write", second_block_fails)
    errors = {}
    for threads in ("1", "2"):
        calls["n"] = 0
        out = tmp_path / "out"
        capsys.readouterr()
        with no_thread_left():
            assert main(["run", str(cfg), "-o", str(out), "--no-progress", "--threads", threads]) == 2
        errors[threads] = capsys.readouterr().err
        assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml"]  # no partial folder
    assert errors["1"] == errors["2"]
    assert errors["2"].splitlines() == [f"synth: error: output folder {out}: cannot write signals.npz "
                                        "(No space left on device)"]  # fmt: skip


def test_a_divergence_stops_the_pipelined_run_with_its_time_and_quantity(tmp_path, monkeypatch, capsys):
    _short_blocks(monkeypatch)
    cfg = _cfg(tmp_path)
    real = KernelState.run
    calls = {"n": 0}

    def diverges_in_the_second_block(self, i0, n, *a, **k):
        calls["n"] += 1
        status, bad = real(self, i0, n, *a, **k)
        return (SK.STATUS_FLOW, 7) if calls["n"] == 2 else (status, bad)

    monkeypatch.setattr(KernelState, "run", diverges_in_the_second_block)
    errors = {}
    for threads in ("1", "2"):
        calls["n"] = 0
        capsys.readouterr()
        with no_thread_left():  # the run's executor has ended with it
            assert main(["run", str(cfg), "-o", str(tmp_path / "out"), "--no-progress", "--threads", threads]) != 0
        errors[threads] = capsys.readouterr().err
        assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml"]
    assert errors["1"] == errors["2"]
    t_bad = (4410 + 7) / 44100  # the second block of 0.1 s at 44.1 kHz, its eighth sample
    assert "glottal flow" in errors["2"] and f"t={t_bad:.5f} s" in errors["2"]


def test_an_error_of_the_wav_thread_is_raised_after_the_figure(tmp_path, monkeypatch, capsys):
    cfg = _cfg(tmp_path, 0.05)

    def no_space(*a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(audio, "write_wav", no_space)
    monkeypatch.setattr(png, "save", no_space)  # both fail: the WAV is named, as serially
    for threads in ("1", "2"):
        capsys.readouterr()
        with no_thread_left():
            assert main(["run", str(cfg), "-o", str(tmp_path / "out"), "--no-progress", "--threads", threads]) == 2
        assert capsys.readouterr().err.splitlines() == [
            f"synth: error: output folder {tmp_path / 'out'}: cannot write audio.wav (No space left on device)"]
