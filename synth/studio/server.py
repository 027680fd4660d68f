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
#: how far the server synthesizes ahead of what the page reports played (s): the queue that
#: absorbs the server's jitter, and most of the transport latency
LEAD_S = 0.06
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
    import tract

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


def make_app(*, host: str = "127.0.0.1", port: int = 8765, allow_hosts=(), lead_s: float = LEAD_S):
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
        await stream(websocket, studio, lead_s)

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


async def stream(ws, studio: Studio, lead_s: float = LEAD_S) -> None:
    """One live client.  The page sends JSON messages:

    - {"type": "set", "seq": N, "levels": {...}, "p_lung_Pa": P, "vowel": V} (any of the three):
      held from the next block on; the blocks carry the last seq number they were computed with;
    - {"type": "played", "samples": N}: samples the page's audio output has consumed; the
      server stays lead_s ahead of it (no more; between reports it assumes the playback goes on at
      the audio rate), so the queue, hence the latency, is bounded;
    - {"type": "save"}, {"type": "record", "on": true|false}, {"type": "play_emg", "token": T}.

    The server sends binary blocks (:func:`pack`: a header with the block's F0, SPL, traces, the
    activations in effect, the folds' top view, the seq number) and JSON messages (types hello,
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
        st = {"seq": 0, "played": 0, "played_at": 0.0, "produced": 0, "pending": {}, "recorder": None, "table": None}
        wake = asyncio.Event()
        await ws.send_json({"type": "hello", "sample_rate_Hz": sr, "block_s": synth_.block_s, "lead_s": lead_s,
                            "settings": synth_.settings(), "full_scale_Pa": live.FULL_SCALE_PA,
                            "max_p_lung_Pa": live.MAX_P_LUNG_PA,
                            "vowels": [v for v in tract.available() if "_" not in v],
                            "view": synth_.view()})  # fmt: skip

        def apply_and_step():
            c0 = time.perf_counter()
            seq = st["seq"]  # read before the inputs: a block never claims a newer seq than it used
            p = st["pending"]
            st["pending"] = {}
            if "levels" in p:
                synth_.set_levels(p["levels"])
            if "p_lung_Pa" in p:
                synth_.set_lung_pressure(p["p_lung_Pa"])
            if "vowel" in p:
                synth_.set_vowel(p["vowel"])
            if st["table"] is not None:
                synth_.play_table(st["table"])
                st["table"] = None
            settings = synth_.settings()
            r = synth_.step()
            rec = st["recorder"]
            if rec is not None:
                levels = r["info"]["activation"] if synth_.playing_table or r["info"]["playing_file"] else settings["levels"]
                rec.block(synth_.samples / sr - r["info"]["n"] / sr, levels, settings["p_lung_Pa"], r["info"]["n"] / sr)
            r["info"]["seq"] = seq
            r["info"]["i0"] = st["produced"]
            r["info"]["compute_ms"] = round((time.perf_counter() - c0) * 1e3, 2)
            return r

        def ahead_s() -> float:
            """How far the synthesis is ahead of the page's playback (s): the last report of the
            samples played, carried on at the audio rate since it came (at most EXTRAPOLATE_S), so
            a report that arrives late does not stall the stream."""
            since = min(time.monotonic() - st["played_at"], EXTRAPOLATE_S) if st["played"] else 0.0
            return (st["produced"] - st["played"]) / sr - since

        async def producer():
            while True:
                while (lag := ahead_s() - lead_s) >= 0.0:
                    wake.clear()
                    try:
                        await asyncio.wait_for(wake.wait(), min(lag + 0.002, 1.0))
                    except asyncio.TimeoutError:
                        pass
                try:
                    r = await anyio.to_thread.run_sync(apply_and_step)
                except SynthError as exc:  # a diverged block: say so, and start a fresh larynx
                    await ws.send_json({"type": "error", "message": message(exc) + "; the larynx starts afresh"})
                    await anyio.to_thread.run_sync(synth_.restart)
                    continue
                st["produced"] += r["info"]["n"]
                await ws.send_bytes(pack(r["info"], r["audio"]))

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

        async def handle(msg):
            kind = msg.get("type")
            if kind == "played":
                n = msg.get("samples")
                if isinstance(n, (int, float)) and n >= st["played"]:
                    st["played"] = int(n)
                    st["played_at"] = time.monotonic()
                    wake.set()
            elif kind == "set":
                p = dict(st["pending"])
                if "levels" in msg:
                    lv = msg["levels"]
                    if not isinstance(lv, dict):
                        raise InputError("activation: expected a table of muscles")
                    merged = {**synth_.levels, **p.get("levels", {}), **{str(k).upper(): v for k, v in lv.items()}}
                    live.check_inputs(levels=merged)
                    p["levels"] = merged
                if "p_lung_Pa" in msg:
                    live.check_inputs(p_lung_Pa=msg["p_lung_Pa"])
                    p["p_lung_Pa"] = msg["p_lung_Pa"]
                if "vowel" in msg:
                    refuse_paths({"vowel": msg["vowel"]})
                    live.check_inputs(vowel=msg["vowel"])
                    p["vowel"] = msg["vowel"]
                st["pending"] = p
                if isinstance(msg.get("seq"), int):
                    st["seq"] = msg["seq"]
            elif kind == "save":
                await ws.send_json({"type": "toml", "what": "save", "text": live.settings_toml(synth_.settings())})
            elif kind == "record":
                if msg.get("on"):
                    st["recorder"] = live.Recorder(synth_.settings(), synth_.samples / sr)
                    await ws.send_json({"type": "recording", "on": True})
                else:
                    rec, st["recorder"] = st["recorder"], None
                    if rec is None:
                        raise InputError("record: not recording")
                    await ws.send_json({"type": "toml", "what": "record", "text": rec.toml(sr)})
            elif kind == "play_emg":
                with studio.lock:
                    act = studio.tables.get(msg.get("token"))
                if act is None:
                    raise InputError("play_emg: unknown token (upload the file again)")
                st["table"] = act
            else:
                raise InputError(f"message type {kind!r}: expected set, played, save, record or play_emg")

        tasks = [asyncio.create_task(producer()), asyncio.create_task(receiver())]
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)  # a disconnect ends both
        finally:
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
