"""synth studio (issue 17): the live synthesizer, the server's API and security, and the page in a
real browser (Debian's chromium driven by Playwright; tests/setup_browser.sh installs it).

The server runs as ``synth studio --no-browser`` in a child process on a free loopback port, as a
user starts it.  Without chromium (or Playwright) the browser tests skip, except under CI=true,
where they fail: a missing browser is never a silent skip there.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import tomllib
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from synth import cli
from synth.studio import live, session

ROOT = Path(__file__).resolve().parents[1]
MODAL_I = ROOT / "examples" / "modal_i.toml"
HIHIHI_EMG = ROOT / "corpora" / "hihihi" / "hihihi_emg_reconstructed.csv"


# --- the server ------------------------------------------------------------------------------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def server():
    port = _free_port()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "synth", "studio", "--no-browser", "--port", str(port)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env, text=True)  # fmt: skip
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while True:
        try:
            with urllib.request.urlopen(base + "/api/health", timeout=2) as r:
                if r.status == 200:
                    break
        except OSError:
            pass
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"synth studio did not start: {proc.stdout.read()}")
        time.sleep(0.2)
    yield {"base": base, "port": port, "proc": proc}
    proc.terminate()
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()


def request(base, path, body=None, headers=None, method=None):
    """(status, content type, body bytes) of one request; errors are answers too."""
    req = urllib.request.Request(base + path, data=body, headers=headers or {}, method=method)
    try:
        with urllib.request.urlopen(req, timeout=120) as r:
            return r.status, r.headers.get("content-type"), r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.headers.get("content-type"), e.read()


def cli_line(capsys, *argv) -> str:
    """The one line ``synth ARGV`` prints on stderr for bad input (exit status 2)."""
    capsys.readouterr()
    assert cli.main(list(argv)) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def cli_message(capsys, tmp_path, text: str, name="bad.toml") -> str:
    """What ``synth run`` prints for a configuration file holding ``text``, less the prefix
    ``synth: error: FILE: `` (the API has no file to name)."""
    path = tmp_path / name
    path.write_text(text)
    line = cli_line(capsys, "run", str(path), "-o", str(tmp_path / "out"))
    prefix = f"synth: error: {path}: "
    assert line.startswith(prefix), line
    return line[len(prefix):]


# --- the live synthesizer ----------------------------------------------------------------------------
def test_the_live_synthesizer_carries_its_state_and_follows_its_inputs():
    """Blocks follow each other without a reset (the posture state and the kernel state carry
    over), CT raises F0, PCA at 1 parts the folds, and a bad input gets the configuration's message
    and changes nothing."""
    s = live.LiveSynth()
    infos = [s.step()["info"] for _ in range(40)]  # 0.8 s
    assert [i["t_s"] for i in infos] == pytest.approx(np.arange(40) * live.BLOCK_S)
    f0_low = [i["f0_Hz"] for i in infos[-10:] if "f0_Hz" in i]
    s.set_levels({"CT": 0.3})
    infos = [s.step()["info"] for _ in range(40)]
    f0_high = [i["f0_Hz"] for i in infos[-10:] if "f0_Hz" in i]
    assert all(f0_low) and all(f0_high) and min(f0_high) > 1.05 * max(f0_low)
    with pytest.raises(live.InputError, match=r"activation.CT = 2 is outside the allowed range \[0, 1\]"):
        s.set_levels({"CT": 2})
    assert s.levels["CT"] == 0.3
    s.set_levels({"PCA": 1.0})
    infos = [s.step()["info"] for _ in range(30)]
    assert max(i["block_contact_max_mm2"] for i in infos[-10:]) == 0.0
    v = s.view()
    assert v["xi02_mm"] > 3.0 and len(v["arytenoids"]) == 2 and len(v["glottis"]) == 5
    before = s.engine.posture_state.copy()
    s.set_vowel("aa")  # a new tube, the same posture
    assert s.model.config["vowel"] == "aa" and np.array_equal(s.engine.posture_state, before)
    assert s.step()["info"]["n"] == int(live.BLOCK_S * 44100)


def _modal_i_settings() -> dict:
    """examples/modal_i.toml's inputs, in LiveSynth.settings()' form."""
    raw = tomllib.loads(MODAL_I.read_text())
    return {"vowel": raw["vowel"], "p_lung_Pa": float(raw["lungs"]["pressure_Pa"]),
            "levels": {m: float(v) for m, v in raw["activation"].items()}}  # fmt: skip


#: a modal voice's F0 (Hz), wide: the start state gives some 200 Hz once settled
PLAUSIBLE_F0_HZ = (80.0, 400.0)


def test_the_live_synthesizer_starts_in_a_modal_voice_on_i():
    """The start state is examples/modal_i.toml's (CT 0.1, TA 0.25, LCA 0.5, PCA 0, IA 0.5,
    800 Pa, /i/), and its first second phonates: the folds touch once a cycle from the first
    0.1 s on, at a steady rate, and the radiated sound has the same F0 (Praat)."""
    assert live.start_settings() == _modal_i_settings()
    s = live.LiveSynth()
    assert s.settings() == _modal_i_settings() and s.model.config["vowel"] == "i"
    audio, contact = [], []
    for _ in range(int(round(1.0 / live.BLOCK_S))):
        audio.append(s.step()["audio"])
        contact.append(s.sink.block["contact"].copy())
    audio, contact = np.concatenate(audio), np.concatenate(contact)
    sr = s.sr
    touch = contact > 1e-6  # 1 mm^2: the project's voicing criterion
    onsets = np.flatnonzero(touch[1:] & ~touch[:-1]) + 1
    assert onsets.size and onsets[0] < 0.1 * sr  # voicing from the start
    late = onsets[onsets >= 0.5 * sr]
    periods = np.diff(late) / sr
    f0_contact = 1.0 / float(np.median(periods))
    assert PLAUSIBLE_F0_HZ[0] < f0_contact < PLAUSIBLE_F0_HZ[1], f0_contact
    assert late.size >= 0.5 * PLAUSIBLE_F0_HZ[0] and np.ptp(periods) < 0.1 * np.median(periods)  # a cycle each, steady
    f0_audio = _praat_f0(audio[int(0.5 * sr):].astype(np.float64))
    assert f0_audio is not None and f0_audio == pytest.approx(f0_contact, rel=0.03)


def test_the_recorder_writes_the_slider_steps_as_breakpoints():
    settings = {"vowel": "i", "p_lung_Pa": 800.0, "levels": dict(live.MODAL)}
    rec = live.Recorder(settings, t0_s=1.0)
    rec.block(1.0, settings["levels"], 800.0, 0.02)
    rec.block(1.02, {**settings["levels"], "CT": 0.4}, 900.0, 0.02)
    cfg = tomllib.loads(rec.toml())
    assert cfg["activation"]["CT"] == [[0.0, 0.1], [pytest.approx(0.02 - 2.5e-4), 0.1], [pytest.approx(0.02), 0.4]]
    assert cfg["activation"]["TA"] == 0.25 and cfg["duration_s"] == pytest.approx(0.04)
    assert cfg["lungs"]["pressure_Pa"][-1] == [pytest.approx(0.02), 900.0]


def test_a_snapshot_of_the_live_synthesizer_continues_exactly():
    """The server's rollback: restoring a snapshot and stepping again gives the same samples, and
    a new input applied there gives what an uninterrupted larynx given it there gives."""
    s = live.LiveSynth()
    for _ in range(10):
        s.step()
    snap = s.snapshot()
    first = [s.step()["audio"] for _ in range(3)]
    s.set_levels({"CT": 0.3})
    s.step()
    s.restore(snap)
    again = [s.step()["audio"] for _ in range(3)]
    assert all(np.array_equal(a, b) for a, b in zip(first, again))
    s.restore(s.snapshot())
    s.set_levels({"CT": 0.3})
    other = live.LiveSynth()
    for _ in range(13):
        other.step()
    other.set_levels({"CT": 0.3})
    assert np.array_equal(s.step()["audio"], other.step()["audio"])
    assert s.samples == other.samples and s.levels == other.levels


def test_the_recorder_forgets_the_blocks_computed_again():
    settings = {"vowel": "i", "p_lung_Pa": 800.0, "levels": dict(live.MODAL)}
    rec = live.Recorder(settings, t0_s=1.0)
    rec.block(1.0, settings["levels"], 800.0, 0.02)
    rec.block(1.02, {**settings["levels"], "CT": 0.4}, 800.0, 0.02)
    rec.truncate(1.02)  # the server rolled back to 1.02 s and computes it again with CT 0.3
    rec.block(1.02, {**settings["levels"], "CT": 0.3}, 800.0, 0.02)
    assert rec.config()["activation"]["CT"] == [[0.0, 0.1], [pytest.approx(0.02 - 2.5e-4), 0.1], [pytest.approx(0.02), 0.3]]
    rec.truncate(0.99)  # ... to before the recording started: its first value is what was then held
    rec.block(0.99, {**settings["levels"], "CT": 0.2}, 800.0, 0.02)
    rec.block(1.01, {**settings["levels"], "CT": 0.2}, 800.0, 0.02)
    cfg = rec.config()
    assert cfg["activation"]["CT"] == 0.2 and cfg["duration_s"] == pytest.approx(0.03)


# --- the API -----------------------------------------------------------------------------------------
def test_health(server):
    status, ctype, body = request(server["base"], "/api/health")
    assert status == 200 and json.loads(body)["status"] == "ok"


def test_synthesize_returns_the_audio_of_synth_run(server, tmp_path):
    """POST /api/synthesize with examples/modal_i.toml's keys: the bytes of synth run's audio.wav."""
    raw = tomllib.loads(MODAL_I.read_text())
    status, ctype, wav = request(server["base"], "/api/synthesize", json.dumps(raw).encode(),
                                 {"Content-Type": "application/json"})  # fmt: skip
    assert status == 200 and ctype == "audio/wav"
    assert cli.main(["run", str(MODAL_I), "-o", str(tmp_path / "run"), "--no-progress"]) == 0
    assert wav == (tmp_path / "run" / "audio.wav").read_bytes()


@pytest.mark.parametrize("case, toml_text, body", [
    ("unknown key", "bogus = 1\n", {"bogus": 1}),
    ("out of range", "[activation]\nCT = 2.0\n", {"activation": {"CT": 2.0}}),
    ("wrong type", 'duration_s = "long"\n', {"duration_s": "long"}),
])  # fmt: skip
def test_a_bad_configuration_gets_400_and_the_cli_message(server, tmp_path, capsys, case, toml_text, body):
    status, _, answer = request(server["base"], "/api/synthesize", json.dumps(body).encode())
    assert status == 400
    assert json.loads(answer)["error"] == cli_message(capsys, tmp_path, toml_text)


def test_bad_json_and_a_body_over_the_limit(server):
    from synth.studio.server import MAX_JSON_BYTES

    status, _, answer = request(server["base"], "/api/synthesize", b'{"duration_s": 0.5,')
    assert status == 400 and json.loads(answer)["error"].startswith("request body: not valid JSON (")
    big = json.dumps({"duration_s": 0.5, "pad": "x" * (MAX_JSON_BYTES + 10)}).encode()
    status, _, answer = request(server["base"], "/api/synthesize", big)
    assert status == 413 and "over the limit" in json.loads(answer)["error"]
    status, _, _ = request(server["base"], "/api/health")  # and the server goes on serving
    assert status == 200


def test_no_file_of_the_server_is_read_through_the_api(server, tmp_path):
    csv = tmp_path / "area.csv"
    csv.write_text("# x\nsection,x_start_cm,length_cm,area_cm2\n1,0,1,1\n")
    for raw in ({"vowel": str(csv)}, {"tract": {"subglottal": str(csv)}}, {"vowel": [[0.0, "i"], [0.1, str(csv)]]}):
        status, _, answer = request(server["base"], "/api/synthesize", json.dumps(raw).encode())
        assert status == 400 and "preset names, not files" in json.loads(answer)["error"]
    for path in ("/static/../pyproject.toml", "/static/live.py", "/static/%2e%2e%2fserver.py"):
        status, _, _ = request(server["base"], path)
        assert status == 404


def test_host_and_origin_are_checked_on_http_and_websocket(server):
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    base, port = server["base"], server["port"]
    assert request(base, "/api/health", headers={"Host": f"evil.example:{port}"})[0] == 403
    assert request(base, "/api/health", headers={"Origin": "http://evil.example"})[0] == 403
    assert request(base, "/api/health", headers={"Origin": f"http://localhost:{port}"})[0] == 200
    assert request(base, "/", headers={"Host": f"attacker.example:{port}"})[0] == 403
    with pytest.raises(InvalidStatus) as e:
        connect(f"ws://127.0.0.1:{port}/ws", origin="http://evil.example", open_timeout=10).close()
    assert e.value.response.status_code == 403
    with pytest.raises(InvalidStatus):
        connect(f"ws://127.0.0.1:{port}/ws", additional_headers={"Host": "evil.example"}, open_timeout=10).close()


def _hello(ws):
    msg = json.loads(ws.recv(timeout=60))
    assert msg["type"] == "hello", msg
    return msg


def _blocks(ws, n, messages=None):
    """n blocks' headers, acknowledging each as played (as the page's worklet does); the JSON
    messages met on the way go to ``messages``."""
    import struct

    out, played = [], 0
    while len(out) < n:
        m = ws.recv(timeout=30)
        if isinstance(m, str):
            if messages is not None:
                messages.append(json.loads(m))
            continue
        hl = struct.unpack("<I", m[:4])[0]
        info = json.loads(m[4:4 + hl])
        played += info["n"]
        ws.send(json.dumps({"type": "played", "samples": played}))
        out.append(info)
    return out


def test_clients_have_their_own_larynx_and_the_server_serves_the_others(server):
    """Two WebSocket clients: PCA at 1 on one parts its folds only; a bad input gets the
    configuration's message; the HTTP API answers meanwhile."""
    from websockets.sync.client import connect

    port = server["port"]
    url = f"ws://127.0.0.1:{port}/ws"
    with connect(url, origin=f"http://127.0.0.1:{port}", open_timeout=30) as a, \
            connect(url, origin=f"http://127.0.0.1:{port}", open_timeout=30) as b:  # fmt: skip
        _hello(a), _hello(b)
        a.send(json.dumps({"type": "set", "seq": 1, "levels": {"PCA": 1.0}}))
        a.send(json.dumps({"type": "set", "seq": 2, "levels": {"CT": 7}}))
        assert request(server["base"], "/api/health")[0] == 200
        msgs = []
        ba, bb = _blocks(a, 40, msgs), _blocks(b, 40)
        assert max(i["block_contact_max_mm2"] for i in ba[-10:]) == 0.0 and ba[-1]["activation"]["PCA"] == 1.0
        assert min(i["block_contact_max_mm2"] for i in bb[-10:]) > 0.0 and bb[-1]["activation"]["PCA"] == 0.0
        assert ba[-1]["activation"]["CT"] == live.MODAL["CT"]  # the bad input changed nothing
        errors = [m["message"] for m in msgs if m["type"] == "error"]
        a.send(json.dumps({"type": "save"}))
        while True:
            m = a.recv(timeout=30)
            if isinstance(m, str):
                msg = json.loads(m)
                if msg["type"] == "error":
                    errors.append(msg["message"])
                if msg["type"] == "toml":
                    break
        assert errors == ["activation.CT = 7 is outside the allowed range [0, 1]"]
        assert tomllib.loads(msg["text"])["activation"]["PCA"] == 1.0


def test_the_stream_starts_in_a_modal_voice_with_the_figures_colours(server):
    """The WebSocket's first second: the hello holds examples/modal_i.toml's settings and the
    muscle colours of the figures (synth.display.MUSCLE_COLOURS), and the stream phonates (the
    folds touch in every block of its second half, F0 in the headers and in the sound)."""
    from matplotlib.colors import to_hex
    from websockets.sync.client import connect

    from synth import display

    port = server["port"]
    with connect(f"ws://127.0.0.1:{port}/ws", origin=f"http://127.0.0.1:{port}", open_timeout=30) as ws:
        hello = _hello(ws)
        assert hello["settings"] == _modal_i_settings() and "i" in hello["vowels"]
        assert hello["muscle_colours"] == {m: to_hex(c) for m, c in display.MUSCLE_COLOURS.items()}
        heads, audio, played = [], [], 0
        while played < hello["sample_rate_Hz"]:
            m = ws.recv(timeout=30)
            if isinstance(m, str):
                continue
            info, x = _block(m)
            heads.append(info)
            audio.append(x)
            played += info["n"]
            ws.send(json.dumps({"type": "played", "samples": played}))
    second_half = [h for h in heads if h["t_s"] >= 0.5]
    assert second_half and all(h["block_contact_max_mm2"] > 1.0 for h in second_half)
    f0s = [h["f0_Hz"] for h in second_half if "f0_Hz" in h]
    assert f0s and all(f is not None and PLAUSIBLE_F0_HZ[0] < f < PLAUSIBLE_F0_HZ[1] for f in f0s), f0s
    x = np.concatenate(audio).astype(np.float64)
    f0_audio = _praat_f0(x[x.size // 2:])
    assert f0_audio is not None and f0_audio == pytest.approx(float(np.median(f0s)), rel=0.05)


def test_the_page_carries_the_start_state_escaped(monkeypatch):
    """index.html gets the start state as JSON that cannot close its script element."""
    from synth.studio import server as srv

    html = (ROOT / "synth" / "studio" / "static" / "index.html").read_bytes()
    assert srv.START_STATE_TAG in html
    state = json.loads(srv.render_index(html).split(b'type="application/json">')[1].split(b"</script>")[0])
    assert state["settings"] == _modal_i_settings() and state["vowels"] == live.vowels()
    assert state["muscle_colours"] == live.muscle_colours()
    monkeypatch.setattr(srv, "page_state", lambda: {"x": "</script><script>alert(1)</script>&"})
    out = srv.render_index(html)
    assert out.count(b"</script>") == html.count(b"</script>") and b"alert(1)</script>" not in out
    inner = out.split(b'type="application/json">')[1].split(b"</script>")[0]
    assert json.loads(inner) == {"x": "</script><script>alert(1)</script>&"}


def _block(m):
    import struct

    hl = struct.unpack("<I", m[:4])[0]
    off = 4 + hl + (-(4 + hl)) % 4
    return json.loads(m[4:4 + hl]), np.frombuffer(m[off:], "<f4")


def test_a_move_replaces_the_queued_blocks_from_just_past_the_playback(server):
    """The speculative queue: the server runs up to LEAD_MAX_S ahead of the playback; a move rolls
    the larynx back to the first block MARGIN_S past it and sends the blocks from there again,
    computed with the move, and they are what an uninterrupted larynx given the move there gives."""
    from websockets.sync.client import connect

    from synth.studio import server as srv

    port = server["port"]
    with connect(f"ws://127.0.0.1:{port}/ws", origin=f"http://127.0.0.1:{port}", open_timeout=30) as ws:
        hello = _hello(ws)
        assert hello["margin_s"] == srv.MARGIN_S and hello["lead_max_s"] == srv.LEAD_MAX_S
        sr, n_block = hello["sample_rate_Hz"], int(round(live.BLOCK_S * hello["sample_rate_Hz"]))
        blocks, end = [], 0
        played = 2 * n_block  # the page has played two blocks, and goes on playing
        ws.send(json.dumps({"type": "played", "samples": played}))
        while end < played + srv.LEAD_MAX_S * sr:  # the queue fills up to the deepest lead
            info, audio = _block(ws.recv(timeout=30))
            assert info["i0"] == end and info["seq"] == 0
            blocks.append(audio)
            end += info["n"]
        played = 4 * n_block
        ws.send(json.dumps({"type": "played", "samples": played}))
        ws.send(json.dumps({"type": "set", "seq": 1, "levels": {"CT": 0.3}}))
        t_sent = time.monotonic()
        while True:
            info, audio = _block(ws.recv(timeout=30))
            if info["seq"] == 1:
                break
            assert info["i0"] == end  # blocks computed before the move arrived: more of the queue
            end += info["n"]
        late_s = time.monotonic() - t_sent + session.ROLLBACK_EVERY_S  # the server may have extrapolated this far
        assert info["i0"] % n_block == 0 and info["i0"] < end  # a replacement, at a block boundary
        assert played + srv.MARGIN_S * sr <= info["i0"] <= played + (srv.MARGIN_S + late_s) * sr + n_block
    k = info["i0"] // n_block
    other = live.LiveSynth()
    kept = [other.step()["audio"] for _ in range(k)]
    assert all(np.array_equal(a, b) for a, b in zip(kept, blocks))  # the stream up to there, unchanged
    other.set_levels({"CT": 0.3})
    assert np.array_equal(other.step()["audio"], audio)


def test_an_emg_upload_goes_through_the_cli_readers_and_is_removed(server, tmp_path, capsys):
    before = set(Path(tempfile.gettempdir()).glob("synth-studio-emg-*"))
    data = HIHIHI_EMG.read_bytes()
    status, _, answer = request(server["base"], "/api/emg?name=my_emg.csv", data)
    res = json.loads(answer)
    assert status == 200 and res["duration_s"] > 2.0 and set(res["trace"]) >= {"t_s", "CT", "PCA"}
    bad = tmp_path / "broken.csv"
    bad.write_text("time,CT\n0,0.1\n0.001,abc\n")
    status, _, answer = request(server["base"], "/api/emg?name=broken.csv", bad.read_bytes())
    line = cli_line(capsys, "run", str(bad), "-o", str(tmp_path / "o")).replace(str(bad), "broken.csv")
    assert status == 400
    assert "synth: error: " + json.loads(answer)["error"] == line
    assert set(Path(tempfile.gettempdir()).glob("synth-studio-emg-*")) == before


# --- the page in a real browser ------------------------------------------------------------------------
def _chromium() -> str | None:
    return os.environ.get("SYNTH_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def browser(server):
    exe = _chromium()
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        sync_playwright = None
    if exe is None or sync_playwright is None:
        why = "no chromium (tests/setup_browser.sh installs it)" if exe is None else "Playwright is not installed"
        if os.environ.get("CI") == "true":
            pytest.fail(f"the browser tests need a browser under CI: {why}")
        pytest.skip(why)
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, args=["--autoplay-policy=no-user-gesture-required",
                                                         "--no-sandbox", "--mute-audio"])  # fmt: skip
        yield b
        b.close()


def _open(browser, server):
    """A new page of the studio, not started; its console errors and warnings in .problems."""
    pg = browser.new_page(accept_downloads=True, viewport={"width": 1400, "height": 820})
    problems = []
    pg.on("console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type in ("error", "warning") else None)
    pg.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    pg.goto(server["base"] + "/")
    pg.problems = problems
    return pg


@pytest.fixture(scope="module")
def page(browser, server):
    pg = _open(browser, server)
    pg.click("#start")
    pg.wait_for_function("window.studio.started && window.studio.receivedTotal > 44100 * 0.5", timeout=60000)
    yield pg
    pg.close()


def _set(pg, key, value):
    """Move a slider as a user does: its value, then its input event."""
    pg.evaluate("([k, v]) => { const s = document.getElementById('s_' + k); s.value = v;"
                " s.dispatchEvent(new Event('input')); }", [key, value])


def _received(pg, seconds):
    return np.array(pg.evaluate(f"Array.from(studio.lastReceived({int(seconds * 44100)}))"))


def _praat_f0(x):
    import parselmouth

    pitch = parselmouth.Sound(x, 44100).to_pitch(pitch_floor=75, pitch_ceiling=800)
    f = pitch.selected_array["frequency"]
    f = f[f > 0]
    return float(np.median(f)) if f.size > 0.5 * pitch.n_frames else None


def _wait_blocks(pg, seconds):
    """Wait until the page has received ``seconds`` more of audio."""
    n = pg.evaluate("studio.receivedTotal") + int(seconds * 44100)
    pg.wait_for_function(f"studio.receivedTotal >= {n}", timeout=int(30000 + seconds * 5000))


def test_the_page_loads_without_console_errors(page):
    assert page.problems == []
    assert page.inner_text("#status").startswith("playing")
    for c in ("topview", "traces", "f0plot"):
        assert page.evaluate(f"document.getElementById('{c}').getContext('2d').getImageData(0,0,300,300).data.some(v => v)")


def _display_colours() -> dict:
    from matplotlib.colors import to_hex

    from synth import display

    return {m: to_hex(c) for m, c in display.MUSCLE_COLOURS.items()}


#: a page function: the pixels of a canvas, read from a copy (a second readback of the page's own
#: canvas would have chromium warn on the console, which the tests count as a problem)
PIXELS = """(id) => { const c = document.getElementById(id), k = document.createElement('canvas');
  k.width = c.width; k.height = c.height; const g = k.getContext('2d'); g.drawImage(c, 0, 0);
  return g.getImageData(0, 0, k.width, k.height).data; }"""


def _ink(pg, canvas, boxes) -> list:
    """The dark pixels (text, ticks) of a canvas inside each box [x0, y0, x1, y1]."""
    return pg.evaluate("""([id, boxes]) => {
      const c = document.getElementById(id), d = (""" + PIXELS + """)(id);
      return boxes.map(([x0, y0, x1, y1]) => {
        let n = 0;
        for (let y = y0; y < y1; y++) for (let x = x0; x < x1; x++) {
          const i = 4 * (y * c.width + x);
          if (d[i + 3] > 128 && d[i] + d[i + 1] + d[i + 2] < 3 * 140) n++;
        }
        return n; }); }""", [canvas, boxes])


def _check_axes(pg):
    """The F0 and SPL plot's tick labels: the values of the ticks, each label drawn (ink in its
    box, within the canvas), the F0 labels left of the F0 panel and above the SPL labels."""
    axes = pg.evaluate("studio.axes")
    assert [t["label"] for t in axes["f0"]] == ["50", "100", "200", "500", "1000"]
    assert [t["label"] for t in axes["spl"]] == ["40", "60", "80", "100"]
    assert [t["label"] for t in axes["time"]] == ["-6", "-4", "-2", "0 s"]
    w, h = pg.evaluate("[document.getElementById('f0plot').width, document.getElementById('f0plot').height]")
    ticks = axes["f0"] + axes["spl"] + axes["time"]
    for t in ticks:
        x0, y0, x1, y1 = t["box"]
        assert 0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h, t
    for t, ink in zip(ticks, _ink(pg, "f0plot", [t["box"] for t in ticks])):
        assert ink >= 4, (t, ink)  # the label is drawn there
    ys = lambda ticks: [t["box"][1] for t in ticks]  # noqa: E731
    assert ys(axes["f0"]) == sorted(ys(axes["f0"]), reverse=True)  # higher up the higher the value
    assert max(ys(axes["f0"])) < min(ys(axes["spl"])) and ys(axes["spl"]) == sorted(ys(axes["spl"]), reverse=True)


def test_the_page_shows_the_start_state_before_it_is_started(browser, server):
    """Before Start: the sliders and the vowel menu hold examples/modal_i.toml's settings (the
    larynx's start state), the muscles wear the figures' colours, the F0 and SPL plot has its
    axes with their tick labels; the controls wait for the connection."""
    pg = _open(browser, server)
    try:
        pg.wait_for_function("document.getElementById('vowel').options.length > 0", timeout=10000)
        want = _modal_i_settings()
        for m, v in want["levels"].items():
            assert float(pg.input_value(f"#s_{m}")) == v, m
            assert pg.is_disabled(f"#s_{m}")
        assert float(pg.input_value("#s_p_lung")) == want["p_lung_Pa"] / 1000
        assert pg.input_value("#vowel") == want["vowel"] == "i"
        assert pg.evaluate("Array.from(document.getElementById('vowel').options).map(o => o.value)") == live.vowels()
        rgb = pg.evaluate("Object.fromEntries(['CT','TA','LCA','PCA','IA'].map(m => "
                          "[m, getComputedStyle(document.getElementById('sw_' + m)).backgroundColor]))")
        for m, hexc in _display_colours().items():
            r, g, b = (int(hexc[i:i + 2], 16) for i in (1, 3, 5))
            assert rgb[m] == f"rgb({r}, {g}, {b})", (m, rgb[m], hexc)
        _check_axes(pg)
        assert pg.problems == []
    finally:
        pg.close()


def test_the_f0_and_spl_plot_has_tick_labels_and_the_running_values(page):
    """Playing: the axes keep their tick labels, and the start state's F0 and SPL are drawn as
    dots inside the panels."""
    _wait_blocks(page, 0.3)
    _check_axes(page)
    dots = page.evaluate("""() => {
      const d = (""" + PIXELS + """)('f0plot');
      let f0 = 0, spl = 0;
      for (let i = 0; i < d.length; i += 4) {
        if (d[i] === 0x1f && d[i + 1] === 0x77 && d[i + 2] === 0xb4) f0++;
        if (d[i] === 0xd6 && d[i + 1] === 0x27 && d[i + 2] === 0x28) spl++;
      }
      return {f0, spl}; }""")
    assert dots["f0"] > 20 and dots["spl"] > 20, dots


def test_moving_ct_raises_the_f0_of_the_audio_the_page_receives(page):
    """Measured by Praat on the samples the page received; the latency of the move is measured
    and shown (its size is the benchmark's business: benchmarks/bench_studio.py)."""
    _set(page, "CT", 0.1)
    _wait_blocks(page, 1.0)
    f0_low = _praat_f0(_received(page, 0.4))
    n_lat = page.evaluate("studio.latencies_ms.length")
    _set(page, "CT", 0.35)
    _wait_blocks(page, 1.0)  # a CT step reaches 90 % of its F0 change in about 300 ms
    f0_high = _praat_f0(_received(page, 0.4))
    assert f0_low is not None and f0_high is not None
    assert f0_high > 1.1 * f0_low, (f0_low, f0_high)
    assert page.evaluate("studio.latencies_ms.length") > n_lat
    assert "latency" in page.inner_text("#transport") and "underruns" in page.inner_text("#transport")
    _set(page, "CT", 0.1)


def test_pca_at_one_stops_the_voicing(page):
    _set(page, "PCA", 1.0)
    _wait_blocks(page, 0.8)
    blocks = page.evaluate("studio.blocks.slice(-15)")
    assert all(b["activation"]["PCA"] == 1.0 for b in blocks)
    assert max(b["block_contact_max_mm2"] for b in blocks) == 0.0
    _set(page, "PCA", 0.0)
    _wait_blocks(page, 0.8)
    assert max(b["block_contact_max_mm2"] for b in page.evaluate("studio.blocks.slice(-10)")) > 0.0


def _download_and_run(page, button, path) -> dict:
    """Click ``button`` and save the TOML it downloads as ``path``; ``synth run`` must accept it
    (its run folder: ``out`` beside it).  The TOML read back."""
    with page.expect_download() as dl:
        page.click(button)
    dl.value.save_as(path)
    assert cli.main(["run", str(path), "-o", str(path.parent / "out"), "--no-progress"]) == 0
    return tomllib.loads(path.read_text())


def test_save_gives_a_toml_that_synth_run_accepts(page, tmp_path):
    _set(page, "TA", 0.3)
    _wait_blocks(page, 0.1)
    cfg = _download_and_run(page, "#save", tmp_path / "studio.toml")
    assert cfg["activation"]["TA"] == 0.3 and cfg["activation"]["CT"] == 0.1


def test_record_gives_breakpoints_that_synth_run_replays(page, tmp_path):
    page.click("#record")
    _wait_blocks(page, 0.2)
    _set(page, "LCA", 0.7)
    _wait_blocks(page, 0.3)
    cfg = _download_and_run(page, "#record", tmp_path / "recording.toml")
    lca = cfg["activation"]["LCA"]
    start = live.MODAL["LCA"]  # the studio starts in the modal posture (synth.scenario.config.MODAL_ACTIVATION)
    assert isinstance(lca, list) and lca[0][1] == start and lca[-1][1] == 0.7 and 0.15 < lca[-1][0] < cfg["duration_s"]
    with np.load(tmp_path / "out" / "signals.npz") as z:
        t, a = z["t_s"], z["activation_LCA"]
    assert a[t < lca[-1][0] - 0.01].max() == pytest.approx(start) and a[-1] == pytest.approx(0.7)


def test_an_emg_file_plays_and_moves_the_sliders(page):
    """Play shows a spinner and the reading's progress until the server has read the file (Play
    waits meanwhile), then plays it; the file's trace wears the figures' muscle colours."""
    page.set_input_files("#emgfile", str(HIHIHI_EMG))
    n_phases = page.evaluate("studio.emgPhases.length")
    page.evaluate("""() => {  // what the spinner's element shows each time it is shown or hidden
      const b = document.getElementById('emgbusy');
      window.busySeen = [];
      new MutationObserver(() => busySeen.push({hidden: b.hidden, text: document.getElementById('emgprogress').textContent,
        play: document.getElementById('playemg').disabled, spin: getComputedStyle(b.querySelector('.spinner')).animationName}))
        .observe(b, {attributes: true, attributeFilter: ['hidden']}); }""")  # fmt: skip
    page.click("#playemg")
    page.wait_for_function("studio.blocks.length && studio.blocks[studio.blocks.length - 1].playing_file", timeout=30000)
    _wait_blocks(page, 0.5)
    phases = page.evaluate("studio.emgPhases")[n_phases:]
    assert [p["phase"] for p in phases] == ["reading", "done"], phases
    assert re.fullmatch(r"reading hihihi_emg_reconstructed\.csv \(\d+ kB\): 0\.\d s", phases[0]["text"]), phases[0]
    seen = page.evaluate("busySeen")
    assert [b["hidden"] for b in seen] == [False, True], seen
    assert seen[0]["text"].startswith("reading hihihi_emg_reconstructed.csv") and seen[0]["play"] and seen[0]["spin"] == "spin"
    assert page.is_hidden("#emgbusy") and page.is_enabled("#playemg")
    assert page.inner_text("#status").startswith("playing hihihi_emg_reconstructed.csv")
    assert page.inner_text("#emglog").strip() != ""
    legend = page.evaluate("""() => {
      const d = (""" + PIXELS + """)('emgtrace').subarray(0, 4 * 300 * 14), seen = new Set();
      for (let i = 0; i < d.length; i += 4) if (d[i + 3] === 255)
        seen.add('#' + [d[i], d[i + 1], d[i + 2]].map(v => v.toString(16).padStart(2, '0')).join(''));
      return Array.from(seen); }""")
    assert set(_display_colours().values()) <= set(legend), legend
    assert page.problems == []


def test_an_emg_file_the_server_refuses_ends_the_spinner_with_its_message(page, tmp_path):
    bad = tmp_path / "broken.csv"
    bad.write_text("time,CT\n0,0.1\n0.001,abc\n")
    n_phases = page.evaluate("studio.emgPhases.length")
    page.set_input_files("#emgfile", str(bad))
    page.click("#playemg")
    page.wait_for_function(f"studio.emgPhases.length >= {n_phases + 2}", timeout=30000)
    phases = page.evaluate("studio.emgPhases")[n_phases:]
    assert [p["phase"] for p in phases] == ["reading", "error"] and phases[1]["text"].startswith("broken.csv")
    assert page.is_hidden("#emgbusy") and page.is_enabled("#playemg")
    assert page.inner_text("#emglog") == phases[1]["text"]
    page.evaluate("studio.errors.length = 0")  # (the error was this test's)


# --- the command ----------------------------------------------------------------------------------------
def test_the_player_places_each_block_at_its_sample_of_the_stream(page):
    """The worklet's stream, run in the page (its AudioWorkletProcessor stubbed): a block is
    written at its samples of the stream over what was queued there, a late one plays only its
    rest, and an empty queue is one underrun however long it lasts."""
    src = (ROOT / "synth" / "studio" / "static" / "worklet.js").read_text()
    res = page.evaluate("""(src) => {
      class AudioWorkletProcessor { constructor() { this.port = {postMessage: () => {}}; } }
      let Player = null;
      const registerProcessor = (name, cls) => { Player = cls; };
      new Function("AudioWorkletProcessor", "registerProcessor", "currentFrame", "currentTime", src)(
        AudioWorkletProcessor, registerProcessor, 0, 0);
      const p = new Player({processorOptions: {prebuffer: 1}});
      const block = (i0, n, v, seq) => p.place({samples: new Float32Array(n).fill(v), i0, seq});
      const played = [];
      const run = (quanta) => { for (let q = 0; q < quanta; q++) { const o = new Float32Array(128);
        p.process([], [[o]]); played.push(...o); } };
      block(0, 300, 1, 0); block(300, 300, 2, 0);
      run(1);
      block(400, 200, 3, 1);          // replaces 400..599 (in the second block)
      run(3);                           // plays to 512
      block(450, 200, 4, 2);          // late: 450..511 played already
      run(2);                           // to 768: 650..767 starve
      block(768, 128, 5, 3); run(2);   // 768..895, then starve again
      const first = {played: played.splice(0), underruns: p.underruns, late: p.late, replaced: p.replaced,
                     pos: p.pos, stale: p.stale};
      const q = new Player({processorOptions: {prebuffer: 1}});
      const seen = [];
      q.port.postMessage = (msg) => { if (msg.type === "playing") seen.push(msg.seq); };
      q.place({samples: new Float32Array(512).fill(1), i0: 0, seq: 0});
      const o = new Float32Array(128); q.process([], [[o]]);
      q.place({samples: new Float32Array(100).fill(2), i0: 200, seq: 1});  // 300..511 stay as they were
      const rest = [];
      for (let k = 0; k < 3; k++) { const o = new Float32Array(128); q.process([], [[o]]); rest.push(...o); }
      return {first, rest, stale: q.stale, seen, underruns: q.underruns};
    }""", src)
    first = res["first"]
    want = np.concatenate([np.full(300, 1.0), np.full(100, 2.0), np.full(112, 3.0), np.full(138, 4.0),
                           np.zeros(118), np.full(128, 5.0), np.zeros(128)])  # fmt: skip
    assert np.array_equal(np.array(first["played"]), want)
    assert first["underruns"] == 2 and first["late"] == 1 and first["pos"] == 896 and first["stale"] == 0
    assert first["replaced"] == 200 + 88  # 400..599 of the second block, then 512..599 of the third
    # a replacement that does not reach the end of the queue: the older samples after it play on,
    # and count as stale (one block of them), after the newer input's first sample was reported
    assert np.array_equal(np.array(res["rest"]), np.concatenate([np.full(72, 1.0), np.full(100, 2.0), np.full(212, 1.0)]))
    assert res["stale"] == 1 and res["seen"] == [1] and res["underruns"] == 0


def test_a_bad_port_is_one_line_and_status_2(capsys, server):
    assert cli_line(capsys, "studio", "--no-browser", "--port", "70000") == \
        "synth: error: --port 70000: expected a TCP port, 1..65535"  # fmt: skip
    line = cli_line(capsys, "studio", "--no-browser", "--port", str(server["port"]))  # in use by the fixture's
    assert line.startswith(f"synth: error: --host 127.0.0.1 --port {server['port']}: cannot listen there (")


def test_another_host_than_loopback_is_warned_about():
    port = _free_port()
    proc = subprocess.Popen([sys.executable, "-m", "synth", "studio", "--no-browser", "--host", "127.0.0.2",
                             "--port", str(port)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        warning = proc.stderr.readline()
        assert warning.startswith("synth studio: warning: listening on 127.0.0.2, not only on this machine")
        assert proc.stdout.readline().startswith(f"synth studio on http://127.0.0.2:{port}/")
    finally:
        proc.terminate()
        proc.wait(10)
