"""The ``synth studio`` server: the page, its WebSocket stream and a plain API, on Starlette.

Starlette (the ASGI toolkit under FastAPI) with uvicorn: a small, well-kept stack that does HTTP and
WebSocket in one process and one event loop, without FastAPI's schema layer, which we do not need
since every input goes through the configuration's own validation (synth.scenario.config).

Routes:

- ``GET /`` and ``GET /static/NAME``: the page and its scripts, packaged files read once at start
  (nothing else of the file system is served);
- ``GET /api/health``: ``{"status": "ok", "version", "clients"}``;
- ``POST /api/synthesize``: a JSON run configuration (the TOML's keys) -> ``audio/wav``, the bytes
  ``synth run`` writes to audio.wav for the same configuration; a bad one gets 400 and the
  one-line message ``synth run`` prints for it;
- ``POST /api/emg?name=FILE.EXT[&channels=..][&kind=..][&rate=..]``: an EMG file as the body, read
  by the CLI's readers from a private temporary file that is removed at once; answers the
  activations (for the page's traces) and a token for the WebSocket's ``play_emg``;
- ``WS /ws``: one live larynx per connection (synth.studio.live.LiveSynth), see :func:`stream`.

Security: the server binds to loopback unless told otherwise (synth.cli warns then); every HTTP
and WebSocket request must carry a Host of this server (against DNS rebinding) and, if it has an
Origin, this server's (against cross-site requests to localhost); bodies are limited in size (413).
"""

from __future__ import annotations

import asyncio
import json
import os
import secrets
import shutil
import struct
import tempfile
import threading
import time
from collections import OrderedDict
from importlib import resources
from pathlib import Path

import numpy as np

from ..exceptions import InputError, SynthError

#: largest JSON body (bytes) of /api/synthesize and of a WebSocket message
MAX_JSON_BYTES = 256 * 1024
#: largest EMG upload (bytes)
MAX_UPLOAD_BYTES = 32 * 1024 * 1024
#: /api/synthesize runs at most this long a configuration (s): longer runs belong to synth run
MAX_API_DURATION_S = 60.0
#: live clients at once (each costs a share of a core)
MAX_CLIENTS = 4
#: The stream is speculative.  The server synthesizes up to LEAD_MAX_S ahead of what the page
#: reports played, a queue deep enough to absorb the jitter of a shared machine (a stall of the
#: server, of the browser's main thread or of its audio thread), and keeps the larynx's state at
#: the start of every block in that queue.  A new input rolls the larynx back to the first block
#: that starts at least MARGIN_S past the playback, and the blocks from there are computed again
#: with it and sent; the page's player writes them over the queued samples.  So the
#: transport latency is MARGIN_S and a block, not the queue: the queue costs latency nothing, and
#: a late replacement costs no underrun (the old samples play until it comes).  After a rollback
#: the lead starts again from LEAD_MIN_S and grows by LEAD_GROWTH seconds per second, so a slider
#: dragged continuously costs the server (1 + LEAD_GROWTH) times the realtime synthesis, not a
#: deep queue per event; rollbacks come at most every ROLLBACK_EVERY_S (later inputs wait).
MARGIN_S = 0.04
LEAD_MIN_S = 0.08
LEAD_MAX_S = 0.25
LEAD_GROWTH = 1.0
ROLLBACK_EVERY_S = 0.03
#: between two reports of the page's playback the server assumes it goes on at the audio rate, for
#: at most this long (s): a page that stops playing (a suspended tab) stops the stream soon after
EXTRAPOLATE_S = 0.1
#: uploaded EMG activation tables kept for play_emg (the oldest dropped first)
MAX_TABLES = 8
STATIC = ("index.html", "studio.js", "worklet.js", "studio.css")
MIME = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8", ".css": "text/css; charset=utf-8"}


class TooLarge(Exception):
    pass


def message(exc: BaseException) -> str:
    """The one-line message of an error, as ``synth run`` prints it (after ``synth: error: ``)."""
    return " ".join(str(exc).split("\n")).strip()


def allowed_hosts(host: str, port: int, extra=()) -> set:
    """The Host headers this server answers: loopback names with the port, the bound host's, and
    any given with --allow-host."""
    names = {"127.0.0.1", "localhost", "[::1]"}
    if host not in ("0.0.0.0", "::", ""):
        names.add(f"[{host}]" if ":" in host else host)
    names |= set(extra)
    return {f"{n}:{port}" for n in names} | ({n for n in names} if port == 80 else set())


class GuardMiddleware:
    """Rejects HTTP (403) and WebSocket (closed before the handshake, 403) requests whose Host is
    not this server's or whose Origin, when there is one, is not ``http://`` + an allowed Host."""

    def __init__(self, app, hosts: set):
        self.app = app
        self.hosts = {h.lower() for h in hosts}
        self.origins = {f"http://{h}" for h in self.hosts}

    def _refusal(self, scope) -> str | None:
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])}
        host = headers.get("host", "").lower()
        if host not in self.hosts:
            return f"Host {host!r} is not this server's (DNS rebinding?)"
        origin = headers.get("origin")
        if origin is not None and origin.lower() not in self.origins:
            return f"Origin {origin!r} is not this server's (a cross-site request)"
        return None

    async def __call__(self, scope, receive, send):
        if scope["type"] in ("http", "websocket"):
            why = self._refusal(scope)
            if why is not None:
                if scope["type"] == "websocket":
                    await send({"type": "websocket.close", "code": 1008, "reason": why[:120]})
                    return
                body = json.dumps({"error": why}).encode()
                await send({"type": "http.response.start", "status": 403,
                            "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]})  # fmt: skip
                await send({"type": "http.response.body", "body": body})
                return
        await self.app(scope, receive, send)


async def read_body(request, limit: int) -> bytes:
    """The request body, or TooLarge past ``limit`` bytes (by Content-Length or as it streams)."""
    n = request.headers.get("content-length")
    if n is not None and n.isdigit() and int(n) > limit:
        raise TooLarge
    chunks, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise TooLarge
        chunks.append(chunk)
    return b"".join(chunks)


def refuse_paths(raw: dict, origin: str = "") -> None:
    """The studio serves no files: an area function must be a preset, not a CSV path."""
    where = f"{origin}: " if origin else ""

    def check(name, key):
        if isinstance(name, str) and (name.lower().endswith(".csv") or "/" in name or "\\" in name):
            raise InputError(f"{where}{key} = {name!r}: the studio takes preset names, not files (tract.available() lists them)")

    v = raw.get("vowel")
    if isinstance(v, list):
        for i, row in enumerate(v):
            if isinstance(row, list) and len(row) == 2:
                check(row[1], f"vowel[{i}] preset")
    else:
        check(v, "vowel")
    tr = raw.get("tract")
    if isinstance(tr, dict):
        check(tr.get("subglottal"), "tract.subglottal")


def synthesize_wav(raw) -> bytes:
    """A JSON run configuration -> the bytes of the audio.wav that ``synth run`` writes for it."""
    from ..engine.pipeline import synthesize_model
    from ..results.output import write_wav
    from ..results.output import SIGNAL_DTYPE
    from ..scenario.core import Scenario

    if isinstance(raw, dict):
        refuse_paths(raw)
    sc = Scenario.from_config(raw)
    if sc.config["duration_s"] > MAX_API_DURATION_S:
        raise InputError(f"duration_s = {sc.config['duration_s']:g} s is over the studio's limit of "
                         f"{MAX_API_DURATION_S:g} s (use synth run for longer runs)")  # fmt: skip
    res = synthesize_model(sc.model, signals=["p_out_Pa"])
    p = res["p_out_Pa"]
    peak = float(np.max(np.abs(p)))  # as DiskSink: the peak of the float64 signal
    stored = p.astype(SIGNAL_DTYPE).astype(np.float64)  # as signals.npz holds it, whence audio.wav
    d = tempfile.mkdtemp(prefix="synth-studio-")
    try:
        path = Path(d) / "audio.wav"
        write_wav(path, [stored], peak, sc.model.sr_Hz)
        return path.read_bytes()
    finally:
        shutil.rmtree(d, ignore_errors=True)


def _safe_name(name: str) -> str:
    base = os.path.basename(name.replace("\\", "/")).strip()
    keep = "".join(c if (c.isalnum() or c in "._-") else "_" for c in base)
    return keep.lstrip(".") or "upload"


def read_emg_upload(data: bytes, name: str, *, channels=None, kind=None, rate=None) -> dict:
    """An uploaded EMG file through the CLI's readers (synth.Scenario.from_files, as ``synth run
    EMG_FILE``): written to a private temporary folder (mode 0700) under its own name, read, and
    removed.  A bad file gets the CLI's message, naming the file as it was uploaded."""
    from ..scenario.core import Scenario

    fname = _safe_name(name)
    d = tempfile.mkdtemp(prefix="synth-studio-emg-")  # 0700: private to this user
    path = Path(d) / fname
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        try:
            sc = Scenario.from_files(emg=str(path), channels=channels, emg_kind=kind, emg_rate=rate)
        except SynthError as exc:
            raise type(exc)(str(exc).replace(str(path), fname).replace(d + os.sep, "")) from None
    finally:
        shutil.rmtree(d, ignore_errors=True)
    act = sc.activation
    log = [line.replace(str(path), fname) for line in (sc.emg_activation.log if sc.emg_activation else [])]
    return {"activation": act, "log": log, "name": fname}


def _trace_table(act, max_points: int = 2000) -> dict:
    import posture

    step = max(1, int(np.ceil(act.t_s.size / max_points)))
    t = act.t_s[::step]
    return {"t_s": np.round(t, 5).tolist(),
            **{m: np.round(act.values[::step, j], 4).tolist() for j, m in enumerate(posture.MUSCLES)}}  # fmt: skip


def pack(info: dict, audio: np.ndarray) -> bytes:
    """One block for the page: uint32 length of the JSON header, the header, padding to 4 bytes,
    then the float32 samples."""
    head = json.dumps(info, separators=(",", ":")).encode()
    pad = (-(4 + len(head))) % 4
    return struct.pack("<I", len(head)) + head + b" " * pad + audio.astype("<f4").tobytes()


class Studio:
    """The server's state: the live clients and the uploaded activation tables."""

    def __init__(self):
        self.clients = 0
        self.tables: OrderedDict = OrderedDict()
        self.lock = threading.Lock()
        self.api_slots = asyncio.Semaphore(1)

    def keep_table(self, act) -> str:
        token = secrets.token_urlsafe(12)
        with self.lock:
            self.tables[token] = act
            while len(self.tables) > MAX_TABLES:
                self.tables.popitem(last=False)
        return token


def _static_files() -> dict:
    root = resources.files("synth.studio") / "static"
    return {n: (root / n).read_bytes() for n in STATIC}


def make_app(*, host: str = "127.0.0.1", port: int = 8765, allow_hosts=()):
    from starlette.applications import Starlette
    from starlette.responses import JSONResponse, Response
    from starlette.routing import Route, WebSocketRoute

    from ..results.provenance import package_version

    files = _static_files()
    studio = Studio()

    def error(status: int, message: str):
        return JSONResponse({"error": message}, status_code=status)

    async def index(request):
        return Response(files["index.html"], media_type=MIME[".html"], headers={"Cache-Control": "no-store"})

    async def static(request):
        name = request.path_params["name"]
        if name not in files:
            return error(404, f"no such file: {name}")
        return Response(files[name], media_type=MIME[Path(name).suffix], headers={"Cache-Control": "no-store"})

    async def health(request):
        return JSONResponse({"status": "ok", "version": package_version(), "clients": studio.clients})

    async def synthesize(request):
        try:
            body = await read_body(request, MAX_JSON_BYTES)
        except TooLarge:
            return error(413, f"request body: over the limit of {MAX_JSON_BYTES} bytes")
        try:
            raw = json.loads(body.decode("utf-8"))
        except UnicodeDecodeError:
            return error(400, "request body: not UTF-8 text")
        except json.JSONDecodeError as exc:
            return error(400, f"request body: not valid JSON ({exc})")
        import anyio

        try:
            async with studio.api_slots:
                wav = await anyio.to_thread.run_sync(synthesize_wav, raw)
        except SynthError as exc:
            return error(400, message(exc))
        return Response(wav, media_type="audio/wav")

    async def emg(request):
        q = request.query_params
        unknown = sorted(set(q) - {"name", "channels", "kind", "rate"})
        if unknown:
            return error(400, f"unknown parameter {unknown[0]!r}; allowed: channels, kind, name, rate")
        name = q.get("name", "")
        if not name:
            return error(400, "name: give the EMG file's name (its extension chooses the reader)")
        kind = q.get("kind") or None
        if kind is not None and kind not in ("auto", "raw", "envelope"):
            return error(400, f"kind = {kind!r}: choose auto, raw or envelope")
        rate = None
        if q.get("rate"):
            try:
                rate = float(q["rate"])
            except ValueError:
                return error(400, f"rate = {q['rate']!r}: expected a number (Hz)")
        try:
            data = await read_body(request, MAX_UPLOAD_BYTES)
        except TooLarge:
            return error(413, f"{name}: over the upload limit of {MAX_UPLOAD_BYTES // (1024 * 1024)} MB")
        import anyio

        try:
            res = await anyio.to_thread.run_sync(
                lambda: read_emg_upload(data, name, channels=q.get("channels") or None, kind=kind, rate=rate))
        except SynthError as exc:
            return error(400, message(exc))
        act = res["activation"]
        token = studio.keep_table(act)
        return JSONResponse({"token": token, "name": res["name"], "duration_s": float(act.t_s[-1] - act.t_s[0]),
                             "log": res["log"], "trace": _trace_table(act)})  # fmt: skip

    async def ws_endpoint(websocket):
        await stream(websocket, studio)

    routes = [
        Route("/", index),
        Route("/static/{name}", static),
        Route("/api/health", health),
        Route("/api/synthesize", synthesize, methods=["POST"]),
        Route("/api/emg", emg, methods=["POST"]),
        WebSocketRoute("/ws", ws_endpoint),
    ]
    app = Starlette(routes=routes)
    app.state.studio = studio
    return GuardMiddleware(app, allowed_hosts(host, port, allow_hosts))


async def stream(ws, studio: Studio) -> None:
    """One live client.  The page sends JSON messages:

    - {"type": "set", "seq": N, "levels": {...}, "p_lung_Pa": P, "vowel": V} (any of the three):
      held from the first block that starts MARGIN_S past the playback (the queued blocks from
      there are computed again); the blocks carry the last seq number they were computed with;
    - {"type": "played", "samples": N}: the stream's sample the page's audio output plays next;
      the server stays up to LEAD_MAX_S ahead of it (between reports it assumes the playback goes
      on at the audio rate), so the queue is bounded;
    - {"type": "save"}, {"type": "record", "on": true|false}, {"type": "play_emg", "token": T}.

    The server sends binary blocks (:func:`pack`: a header with the block's first sample i0 in
    the stream, F0, SPL, traces, the activations in effect, the folds' top view, the seq number;
    a block whose i0 is before the end of what was sent is written over the stream from i0) and JSON messages (types hello,
    toml and error: a bad input gets the configuration's one-line message and changes nothing).
    """
    import anyio
    import tract
    from starlette.websockets import WebSocketDisconnect

    from . import live

    with studio.lock:
        if studio.clients >= MAX_CLIENTS:
            full = True
        else:
            full = False
            studio.clients += 1
    if full:
        await ws.accept()
        await ws.send_json({"type": "error", "message": f"the studio has {MAX_CLIENTS} clients already; try later"})
        await ws.close(code=1013)
        return
    try:
        await ws.accept()
        synth_ = await anyio.to_thread.run_sync(live.LiveSynth)
        sr = synth_.sr
        st = {"seq": 0, "played": 0, "played_at": 0.0, "produced": 0, "recorder": None, "ver": 0,
              "want": {"levels": None, "p_lung_Pa": None, "vowel": None, "table": None},
              "snaps": [], "rollback": False, "rolled_at": time.monotonic()}  # fmt: skip
        loop = asyncio.get_running_loop()
        cond, stop = threading.Condition(), threading.Event()
        outbox = asyncio.Queue()  # blocks (and the synthesis thread's messages) to send: at most the lead's worth
        await ws.send_json({"type": "hello", "sample_rate_Hz": sr, "block_s": synth_.block_s, "margin_s": MARGIN_S,
                            "lead_max_s": LEAD_MAX_S, "settings": synth_.settings(), "full_scale_Pa": live.FULL_SCALE_PA,
                            "max_p_lung_Pa": live.MAX_P_LUNG_PA,
                            "vowels": [v for v in tract.available() if "_" not in v],
                            "view": synth_.view()})  # fmt: skip

        def apply_wanted() -> None:
            """The inputs the page wants that the larynx does not hold yet (each input has a
            version; a rolled-back larynx holds older ones, and gets them again)."""
            want, done = st["want"], synth_.applied
            for key, setter in (("levels", synth_.set_levels), ("p_lung_Pa", synth_.set_lung_pressure),
                                ("vowel", synth_.set_vowel), ("table", synth_.play_table)):  # fmt: skip
                w = want[key]
                if w is not None and w[0] > done[key]:
                    setter(w[1])
                    done[key] = w[0]

        def apply_and_step():
            c0 = time.perf_counter()
            seq = st["seq"]  # read before the inputs: a block never claims a newer seq than it used
            i0 = st["produced"]
            st["snaps"].append((i0, synth_.snapshot()))  # the state this block starts from
            apply_wanted()
            settings = synth_.settings()
            r = synth_.step()
            rec = st["recorder"]
            if rec is not None:
                levels = r["info"]["activation"] if synth_.playing_table or r["info"]["playing_file"] else settings["levels"]
                rec.block(synth_.samples / sr - r["info"]["n"] / sr, levels, settings["p_lung_Pa"], r["info"]["n"] / sr)
            r["info"]["seq"] = seq
            r["info"]["i0"] = i0
            r["info"]["compute_ms"] = round((time.perf_counter() - c0) * 1e3, 2)
            return r, pack(r["info"], r["audio"])

        def played_now() -> float:
            """The stream's sample the page plays now (estimated): its last report, carried on at
            the audio rate since it came (for at most EXTRAPOLATE_S, so a page that stops playing
            stops the stream soon after)."""
            since = min(time.monotonic() - st["played_at"], EXTRAPOLATE_S) if st["played"] else 0.0
            return st["played"] + since * sr

        def ahead_s() -> float:
            """How far the synthesis is ahead of the page's playback (s)."""
            return (st["produced"] - played_now()) / sr

        def lead_s() -> float:
            return min(LEAD_MAX_S, LEAD_MIN_S + LEAD_GROWTH * (time.monotonic() - st["rolled_at"]))

        def rollback() -> None:
            """Back to the first kept block start MARGIN_S or more past the playback, if the
            stream has gone past it (else the new input simply comes with the next block)."""
            st["rollback"] = False
            st["rolled_at"] = time.monotonic()
            target = played_now() + MARGIN_S * sr
            snaps = st["snaps"]
            k = next((k for k, (i0, _) in enumerate(snaps) if i0 >= target), None)
            if k is None or snaps[k][0] >= st["produced"]:
                return
            i0, snap = snaps[k]
            synth_.restore(snap)
            del snaps[k:]
            st["produced"] = i0
            if st["recorder"] is not None:
                st["recorder"].truncate(synth_.samples / sr)

        def prune() -> None:
            """Forget the states of blocks that have been played."""
            snaps, now = st["snaps"], played_now()
            k = 0
            while k + 1 < len(snaps) and snaps[k + 1][0] <= now:
                k += 1
            del snaps[:k]

        def producer() -> None:
            """The client's synthesis thread: a block whenever the lead needs one (the kernel and
            the posture integration release the GIL, so the event loop answers meanwhile), a
            rollback when a new input asks for one; each block is handed to the event loop's
            sender.  It ends when ``stop`` is set."""
            while True:
                with cond:
                    while True:
                        if stop.is_set():
                            return
                        if st["rollback"]:
                            wait = st["rolled_at"] + ROLLBACK_EVERY_S - time.monotonic()
                            if wait <= 0.0:
                                rollback()
                                continue
                        else:
                            wait = ahead_s() - lead_s()
                            if wait < 0.0:
                                break
                        cond.wait(min(wait + 0.002, 1.0))
                try:
                    r, data = apply_and_step()
                except SynthError as exc:  # a diverged block: say so, and start a fresh larynx
                    loop.call_soon_threadsafe(outbox.put_nowait, {"type": "error", "message": message(exc) + "; the larynx starts afresh"})
                    synth_.restart()
                    st["snaps"].clear()  # no way back past a fresh larynx
                    continue
                except BaseException as exc:  # a fault of ours: the sender raises it, which ends the connection
                    loop.call_soon_threadsafe(outbox.put_nowait, exc)
                    return
                st["produced"] += r["info"]["n"]
                prune()
                loop.call_soon_threadsafe(outbox.put_nowait, data)

        def wake() -> None:
            with cond:
                cond.notify()

        async def sender():
            while True:
                item = await outbox.get()
                if isinstance(item, bytes):
                    await ws.send_bytes(item)
                elif isinstance(item, dict):
                    await ws.send_json(item)
                else:
                    raise item

        async def receiver():
            while True:
                m = await ws.receive()
                if m["type"] == "websocket.disconnect":
                    raise WebSocketDisconnect(m.get("code", 1000))
                text = m.get("text")
                if text is None:
                    await ws.send_json({"type": "error", "message": "message: expected JSON text, got binary"})
                    continue
                if len(text) > MAX_JSON_BYTES:
                    await ws.send_json({"type": "error", "message": f"message over the limit of {MAX_JSON_BYTES} bytes"})
                    continue
                try:
                    msg = json.loads(text)
                    if not isinstance(msg, dict):
                        raise InputError("message: expected a JSON object")
                    await handle(msg)
                except json.JSONDecodeError as exc:
                    await ws.send_json({"type": "error", "message": f"message: not valid JSON ({exc})"})
                except SynthError as exc:
                    await ws.send_json({"type": "error", "message": message(exc), "seq": msg.get("seq")})

        def want(key: str, value) -> None:
            st["ver"] += 1
            st["want"][key] = (st["ver"], value)

        async def handle(msg):
            kind = msg.get("type")
            if kind == "played":
                n = msg.get("samples")
                if isinstance(n, (int, float)) and n >= st["played"]:
                    st["played"] = int(n)
                    st["played_at"] = time.monotonic()  # (no wake: the producer's wait already counts the playback on)
            elif kind == "set":
                new = {}
                if "levels" in msg:
                    lv = msg["levels"]
                    if not isinstance(lv, dict):
                        raise InputError("activation: expected a table of muscles")
                    w, t = st["want"]["levels"], st["want"]["table"]
                    base = w[1] if w is not None and (t is None or w[0] > t[0]) else synth_.levels
                    merged = {**base, **{str(k).upper(): v for k, v in lv.items()}}
                    live.check_inputs(levels=merged)
                    new["levels"] = merged
                if "p_lung_Pa" in msg:
                    live.check_inputs(p_lung_Pa=msg["p_lung_Pa"])
                    new["p_lung_Pa"] = msg["p_lung_Pa"]
                if "vowel" in msg:
                    refuse_paths({"vowel": msg["vowel"]})
                    live.check_inputs(vowel=msg["vowel"])
                    new["vowel"] = msg["vowel"]
                for key, value in new.items():  # all validated: a bad message changes nothing
                    want(key, value)
                if isinstance(msg.get("seq"), int):
                    st["seq"] = msg["seq"]
                if new:
                    st["rollback"] = True
                    wake()
            elif kind == "save":
                await ws.send_json({"type": "toml", "what": "save", "text": live.settings_toml(synth_.settings())})
            elif kind == "record":
                # the recording runs from and to what the page plays (as an input would take effect),
                # not from and to the head of the speculative queue
                heard_s = min(synth_.samples, played_now() + MARGIN_S * sr) / sr
                if msg.get("on"):
                    st["recorder"] = live.Recorder(synth_.settings(), heard_s)
                    await ws.send_json({"type": "recording", "on": True})
                else:
                    rec, st["recorder"] = st["recorder"], None
                    if rec is None:
                        raise InputError("record: not recording")
                    rec.close(heard_s)
                    await ws.send_json({"type": "toml", "what": "record", "text": rec.toml(sr)})
            elif kind == "play_emg":
                with studio.lock:
                    act = studio.tables.get(msg.get("token"))
                if act is None:
                    raise InputError("play_emg: unknown token (upload the file again)")
                want("table", act)
                st["rollback"] = True
                wake()
            else:
                raise InputError(f"message type {kind!r}: expected set, played, save, record or play_emg")

        thread = threading.Thread(target=producer, name="studio-synthesis", daemon=True)
        thread.start()
        tasks = [asyncio.create_task(sender()), asyncio.create_task(receiver())]
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)  # a disconnect ends both
        finally:
            stop.set()
            wake()
            await anyio.to_thread.run_sync(thread.join, 10.0)
            for t in tasks:
                t.cancel()
            for t in tasks:  # a closed connection ends a task with an error: that is the end, not a fault
                if t.done() and not t.cancelled():
                    t.exception()
    except WebSocketDisconnect:
        pass
    finally:
        with studio.lock:
            studio.clients -= 1


def serve(host: str = "127.0.0.1", port: int = 8765, *, open_browser: bool = True, allow_hosts=(),
          log_level: str = "warning") -> None:
    """Run the studio until Ctrl-C."""
    import uvicorn

    import socket

    if not (isinstance(port, int) and 0 < port < 65536):
        raise InputError(f"--port {port!r}: expected a TCP port, 1..65535")
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise InputError(f"--host {host} --port {port}: cannot listen there ({exc.strerror or exc})") from None
    app = make_app(host=host, port=port, allow_hosts=allow_hosts)
    shown = "127.0.0.1" if host in ("0.0.0.0", "::") else (f"[{host}]" if ":" in host else host)
    url = f"http://{shown}:{port}/"
    config = uvicorn.Config(app, log_level=log_level, ws_max_size=MAX_JSON_BYTES, ws_per_message_deflate=False)
    server = uvicorn.Server(config)
    if open_browser:
        import webbrowser

        threading.Timer(1.0, lambda: webbrowser.open(url)).start()
    print(f"synth studio on {url} (Ctrl-C stops it)", flush=True)
    try:
        server.run(sockets=[sock])
    finally:
        sock.close()
