"""The run folder's sink and its taps (synth.results.sink, synth.results.taps): what they keep of
a run in blocks of 0.1 s is what the whole signal gives, read back from signals.npz."""

from __future__ import annotations

import numpy as np
import pytest

from synth.engine import pipeline
from synth.engine.model import build_model, signal_keys
from synth.results.npzread import read_chunks
from synth.results.sink import NpzSink
from synth.results.taps import ContactOutlineTap, EnvelopeTap, Fanout, PeakTap
from synth.scenario import config

SCORED = {"duration_s": 0.3, "vowel": "aa", "posture": {"start": "settled"}, "constriction": [{"place": "labial", "closing_s": 0.1,
                                                              "release_s": 0.2, "area_m2": 0.0}]}  # fmt: skip


def outline_of(t, c, step):
    """The contact outline of the whole signal, chunk by chunk of ``step`` samples."""
    ts, cs = [], []
    for k in range(0, c.size, step):
        tk, ck = t[k:k + step], c[k:k + step]
        on = ck > 0
        starts = np.concatenate([[0], np.flatnonzero(on[1:] != on[:-1]) + 1])
        ends = np.concatenate([starts[1:], [ck.size]]) - 1
        ts.append(np.stack([tk[starts], tk[ends]], axis=1).ravel())
        cs.append(np.repeat(np.maximum.reduceat(ck, starts).astype(np.float64), 2))
    return np.concatenate(ts), np.concatenate(cs)


@pytest.fixture(scope="module")
def run_in_blocks(tmp_path_factory):
    """A scored 0.3-s run in three blocks of 0.1 s into signals.npz, with every tap (the contact
    outline with chunks shorter than a block, of a block's length, longer than the run)."""
    model = build_model(config.resolve(SCORED))
    path = tmp_path_factory.mktemp("taps") / "signals.npz"
    sink = NpzSink(path, model.n_samples, signal_keys(model))
    env, peak = EnvelopeTap(model.n_samples, model.sr_Hz, sink.keys, bins=1500), PeakTap()
    outlines = {step: ContactOutlineTap(sink.keys, chunk=step) for step in (37, 1000, 4410, 1 << 20)}
    memory = pipeline.MemorySink(model.n_samples, available=signal_keys(model))
    both = Fanout(sink, [env, peak, *outlines.values()])

    class Two:  # the same blocks to the memory sink too (the float64 signals)
        def write(self, i0, t_s, out):
            both.write(i0, t_s, out)
            memory.write(i0, t_s, out)

    pipeline.run(model, Two(), block_s=0.1, threads=2)
    sink.close()
    return model, path, env, peak, outlines, memory.arrays


def test_the_envelopes_are_the_min_and_max_of_the_signals_as_written(run_in_blocks):
    model, path, env, _, _, _ = run_in_blocks
    d = np.load(path)
    got = env.result()
    n, B = model.n_samples, env.bin
    assert env.times()[1] == B / model.sr_Hz and got["t_s"][0].size == 2 * -(-n // B)
    for key in signal_keys(model)[1:]:
        x = d[key]
        lo = [x[k:k + B].min() for k in range(0, n, B)]
        hi = [x[k:k + B].max() for k in range(0, n, B)]
        np.testing.assert_array_equal(got[key][1], np.stack([lo, hi], axis=1).ravel().astype(np.float64), key)


def test_the_peak_is_that_of_the_float64_pressure(run_in_blocks):
    _, _, _, peak, _, arrays = run_in_blocks
    assert peak.result() == float(np.max(np.abs(arrays["p_out_Pa"])))


def test_the_contact_outline_is_that_of_the_whole_signal_and_keeps_its_episodes(run_in_blocks, same_episodes):
    """Runs of samples that span blocks and chunks come out as those of the whole signal cut
    chunk by chunk, and the contact episodes, their peaks and the voiced stretches of the
    outline are the full signal's."""
    model, path, _, _, outlines, _ = run_in_blocks
    d = np.load(path)
    t, c = d["t_s"], d["contact_area_m2"]
    assert (c > 0).any() and not (c > 0).all()
    for step, tap in outlines.items():
        to, co = tap.result()
        ref = outline_of(t, c, step)
        np.testing.assert_array_equal(to, ref[0], err_msg=str(step))
        np.testing.assert_array_equal(co, ref[1], err_msg=str(step))
        if step >= 1000:
            assert to.size < t.size / 10
        same_episodes(to, co, t, c)


def test_a_signal_reads_back_chunk_by_chunk_as_written(run_in_blocks):
    model, path, *_ = run_in_blocks
    d = np.load(path)
    for key in ("t_s", "p_out_Pa", "contact_area_m2"):
        parts = list(read_chunks(path, key, step=1000))
        assert [p.size for p in parts[:-1]] == [1000] * (len(parts) - 1) and parts[0].dtype == d[key].dtype
        np.testing.assert_array_equal(np.concatenate(parts), d[key])
