"""The ``synth studio`` server: the page, its WebSocket stream and a plain API, on Starlette.

Starlette (the ASGI toolkit under FastAPI) with uvicorn: a small, well-kept stack that does HTTP and
WebSocket in one process and one event loop, without FastAPI's schema layer, which we do not need
since every input goes through the configuration's own validation (synth.scenario.config).

Routes (docs/studio.md, "For scripts"): ``GET /`` and ``GET /static/NAME``, the page (with the
start state of :func:`page_state`) and its scripts, packaged files read once at start (nothing
else of the file system is served); ``GET /api/health``; ``POST /api/synthesize`` (a JSON run
configuration -> the audio.wav ``synth run`` writes for it: :func:`api_scenario`,
:func:`render_wav`); ``POST /api/emg?name=FILE.EXT`` (:func:`read_emg_upload`); ``WS /ws``, one
live larynx per connection (:func:`stream`).

Security: the server binds to loopback unless told otherwise (synth.cli warns then); every HTTP
and WebSocket request must carry a Host of this server (against DNS rebinding) and, if it has an
Origin, this server's (against cross-site requests to localhost); it reads no file a client
names.  Every input's cost is bounded before it is paid (the limits below, in the units of the
work: bytes, nesting, audio samples, posture steps, clients, the stream's lead), and every
connection has deadlines (:class:`ConnectionGuard`); docs/studio.md lists each with its test.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import os
import secrets
import tempfile
import threading
import time
from collections import OrderedDict
from importlib import resources
from pathlib import Path

import numpy as np

from ..exceptions import InputError, SynthError
from .messages import json_type, message, refuse_paths
from .messages import shown as _shown
from .session import LEAD_MAX_S, MARGIN_S, StreamSession

# --- the studio's limits (issue 35): each input's cost is bounded before it is paid, and each
# bound is stated in docs/studio.md ("Security") with the test that checks it
# (tests/test_hostile_studio.py).
#: largest JSON body (bytes) of /api/synthesize and of a WebSocket message
MAX_JSON_BYTES = 256 * 1024
#: deepest nesting of a JSON body or message (objects and arrays): a configuration needs 4
MAX_JSON_DEPTH = 32
#: longest integer literal in a JSON body or message (digits): seeds go up to 2^63 - 1 (19 digits)
MAX_JSON_INT_DIGITS = 20
#: largest EMG upload (bytes)
MAX_UPLOAD_BYTES = 32 * 1024 * 1024
#: longest EMG recording an upload may hold (s): refused from the file's header where it gives
#: the length (EDF/BDF, WAV), else once read, before its activation table is built (a 10-min
#: table at 1 kHz is 24 MB; corpora.processing.MAX_ACTIVATION_ROWS bounds synth run's)
MAX_UPLOAD_DURATION_S = 600.0
#: most values (samples x channels) an upload may hold, refused from the header where the format
#: gives its size (EDF/BDF, WAV/FLAC, MAT), before anything is decoded: a small compressed or
#: sparse file can declare many (a 75-kB FLAC of 48 million values took the server to 1.5 GB);
#: reading and processing costs up to about 27 bytes a value, so 8 million cost about 0.25 GB
MAX_UPLOAD_VALUES = 8_000_000
#: longest upload name (characters; it is written, made safe, as a file's name), and the longest
#: other query value
MAX_NAME_CHARS = 255
MAX_QUERY_CHARS = 1024
#: /api/synthesize runs at most this long a configuration (s): longer runs belong to synth run
MAX_API_DURATION_S = 60.0
#: ... of at most this many audio samples (duration_s x sample_rate_Hz): 60 s at 192 kHz (the
#: server's peak resident memory 0.32 GB with the defaults; the densest request these caps accept
#: 0.53 GB: docs/studio.md)
MAX_API_SAMPLES = 11_520_000
#: ... and of at most this many posture steps ((duration_s + 1 s if posture.start = "settled") /
#: posture.dt_s): 60 s at 25 us, ten times finer than the default 0.25 ms
MAX_API_POSTURE_STEPS = 2_400_000
#: ... and at most this many in one posture integration (a 1-s block, or the 1-s settling): the
#: track of a block is held whole (some 0.5 kB a step, with the drive), so posture.dt_s >= 10 us
#: for runs of 1 s or more; a vowel schedule adds the tube's areas at each step
MAX_API_BLOCK_POSTURE_STEPS = 100_000
#: synthesis requests at once (one runs, this many more wait for it; any further one gets 503)
API_WAITING = 4
#: EMG uploads read at once (the body is read only once a slot is free; any further one gets 503)
MAX_EMG_READS = 2
#: live clients at once (each costs a share of a core)
MAX_CLIENTS = 4
#: a live client that reports no playback (``played``) for this long (s) is closed: the page
#: reports every 23 ms while it plays.  ``synth studio --idle-timeout`` lowers it (for tests)
IDLE_TIMEOUT_S = 30.0
MAX_IDLE_TIMEOUT_S = 60.0
#: WebSocket messages a client may send per second (the page sends some 45 playback reports and
#: at most 60 slider moves); past it the server reads the client's messages at this rate
MAX_MESSAGES_PER_S = 250
#: connections at once (each an open file): past it, the oldest connection that is still sending
#: its request (headers or body), or idle between requests, is dropped for the new one; a new one
#: with none such to drop is dropped itself.  Lowered to fit the process's open-file limit.
MAX_CONNECTIONS = 64
#: open files kept for the process itself (numba, temporary files, the event loop)
FD_RESERVE = 64
#: a request's headers must arrive within this long (s) of the connection (or of the end of the
#: previous response); its body within BODY_TIMEOUT_S of its headers (408); a response must
#: drain to the client within SEND_TIMEOUT_S (a client that does not read is dropped)
HEADER_TIMEOUT_S = 10.0
BODY_TIMEOUT_S = 30.0
SEND_TIMEOUT_S = 30.0
#: an idle keep-alive connection is closed after this long (s): uvicorn's timeout_keep_alive
KEEP_ALIVE_S = 5
#: the largest request line and headers (bytes): h11's max_incomplete_event_size (431/400 past it)
MAX_HEADER_BYTES = 16 * 1024
#: how often the connection guard looks at every connection (s)
GUARD_EVERY_S = 0.25
#: uploaded EMG activation tables kept for play_emg (the oldest dropped first)
MAX_TABLES = 8
STATIC = ("index.html", "studio.js", "worklet.js", "studio.css")
MIME = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8", ".css": "text/css; charset=utf-8"}


class TooLarge(Exception):
    pass


class TooSlow(Exception):
    pass


class Gone(Exception):
    """The client went before its request's body had come."""


def allowed_hosts(host: str, port: int, extra=()) -> set:
    """The Host headers this server answers: loopback names with the port, the bound host's, and
    any given with --allow-host."""
    names = {"127.0.0.1", "localhost", "[::1]", *extra}
    if host not in ("0.0.0.0", "::", ""):
        names.add(f"[{host}]" if ":" in host else host)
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
            return f"Host {_shown(host)} is not this server's (DNS rebinding?)"
        origin = headers.get("origin")
        if origin is not None and origin.lower() not in self.origins:
            return f"Origin {_shown(origin)} is not this server's (a cross-site request)"
        return None

    async def __call__(self, scope, receive, send):
        names = [k.lower() for k, _ in scope.get("headers", [])]
        if scope["type"] == "http" and b"transfer-encoding" in names and b"content-length" in names:
            # RFC 9112, 6.1: a request with both may be an attempt at request smuggling; the
            # server must close the connection after answering it, so nothing behind it is read
            return await _refuse(send, 400, "request: both Content-Length and Transfer-Encoding; give one", close=True)
        why = self._refusal(scope) if scope["type"] in ("http", "websocket") else None
        if why is not None and scope["type"] == "websocket":
            return await send({"type": "websocket.close", "code": 1008, "reason": why[:120]})
        if why is not None:
            return await _refuse(send, 403, why)
        await self.app(scope, receive, send)


async def _refuse(send, status: int, why: str, *, close: bool = False) -> None:
    """Answer an HTTP request with ``{"error": why}`` before the app sees it (and, with ``close``,
    close the connection after it)."""
    body = json.dumps({"error": why}).encode()
    headers = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
    if close:
        headers.append((b"connection", b"close"))
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})


async def read_body(request, limit: int, deadline_s: float = BODY_TIMEOUT_S) -> bytes:
    """The request body, or TooLarge past ``limit`` bytes (by Content-Length or as it streams),
    or TooSlow if it has not all come within ``deadline_s``, or Gone if the client went."""
    from starlette.requests import ClientDisconnect

    n = request.headers.get("content-length")
    if n is not None and n.isdigit() and int(n) > limit:
        raise TooLarge
    chunks, size = [], 0
    try:
        async with asyncio.timeout(deadline_s):
            async for chunk in request.stream():
                size += len(chunk)
                if size > limit:
                    raise TooLarge
                chunks.append(chunk)
    except TimeoutError:
        raise TooSlow from None
    except ClientDisconnect:
        raise Gone from None
    return b"".join(chunks)


def parse_json(text: str, what: str):
    """JSON text -> its value, or an InputError naming ``what``: not JSON, nested deeper than
    MAX_JSON_DEPTH, an integer longer than MAX_JSON_INT_DIGITS digits, a number that is not
    finite (NaN, Infinity, 1e400).  Python's parser is recursive, so the depth is also refused
    where it would overflow the stack."""

    def integer(s):
        if len(s.lstrip("-")) > MAX_JSON_INT_DIGITS:
            raise InputError(f"{what}: an integer of {len(s.lstrip('-'))} digits; at most {MAX_JSON_INT_DIGITS} digits")
        return int(s)

    def real(s):
        x = float(s)
        if not math.isfinite(x):
            raise InputError(f"{what}: the number {_shown(s, 40)} is out of range (not finite)")
        return x

    def constant(s):
        raise InputError(f"{what}: {s} is not a number JSON allows")

    try:
        value = json.loads(text, parse_int=integer, parse_float=real, parse_constant=constant)
    except json.JSONDecodeError as exc:
        raise InputError(f"{what}: not valid JSON ({exc})") from None
    except RecursionError:
        raise InputError(f"{what}: nested deeper than {MAX_JSON_DEPTH} levels") from None
    stack = [(value, 1)]
    while stack:  # the depth, without recursion
        v, d = stack.pop()
        if isinstance(v, (dict, list)):
            if d > MAX_JSON_DEPTH:
                raise InputError(f"{what}: nested deeper than {MAX_JSON_DEPTH} levels")
            stack.extend((x, d + 1) for x in (v.values() if isinstance(v, dict) else v))
    return value


def check_api_cost(cfg: dict) -> None:
    """A resolved configuration's cost, refused (InputError) past the studio's limits before any
    of it is paid: its length, its audio samples, its posture steps in all and in one block."""
    from ..engine.engine import BLOCK_S

    dur, sr, dt = cfg["duration_s"], cfg["sample_rate_Hz"], cfg["posture"]["dt_s"]
    if dur > MAX_API_DURATION_S:
        raise InputError(f"duration_s = {dur:g} s is over the studio's limit of {MAX_API_DURATION_S:g} s "
                         f"(use synth run for longer runs)")  # fmt: skip
    samples = int(round(dur * sr))
    if samples > MAX_API_SAMPLES:
        raise InputError(f"duration_s x sample_rate_Hz = {dur:g} s x {sr} Hz = {samples} samples is over the studio's "
                         f"limit of {MAX_API_SAMPLES} samples (60 s at 192 kHz; use synth run for more)")  # fmt: skip
    settle = 1.0 if cfg["posture"]["start"] == "settled" else 0.0  # the settling is one integration of 1 s
    steps = int(math.ceil((dur + settle) / dt))
    if steps > MAX_API_POSTURE_STEPS:
        raise InputError(f"posture.dt_s = {dt:g} s: {steps} posture steps over {dur + settle:g} s is over the studio's "
                         f"limit of {MAX_API_POSTURE_STEPS} steps (posture.dt_s >= {(dur + settle) / MAX_API_POSTURE_STEPS:.3g} s "
                         f"for this run; use synth run for more)")  # fmt: skip
    block = int(math.ceil(max(min(dur, BLOCK_S), settle) / dt))
    if block > MAX_API_BLOCK_POSTURE_STEPS:
        span = max(min(dur, BLOCK_S), settle)
        raise InputError(f"posture.dt_s = {dt:g} s: {block} posture steps in one {span:g}-s block is over the studio's "
                         f"limit of {MAX_API_BLOCK_POSTURE_STEPS} (posture.dt_s >= {span / MAX_API_BLOCK_POSTURE_STEPS:.3g} s "
                         f"for this run; use synth run for more)")  # fmt: skip


def api_scenario(raw):
    """The Scenario of a /api/synthesize body: a JSON object only (a string would be taken as the
    path of a TOML file on the server), validated by the configuration's own rules, its cost
    within the studio's limits; nothing is built yet."""
    from ..scenario.core import Scenario

    if not isinstance(raw, dict):
        raise InputError(f"request body: expected a JSON object (a run configuration: the keys of the TOML), got "
                         f"{json_type(raw)}")  # fmt: skip
    refuse_paths(raw)
    sc = Scenario.from_config(raw)
    check_api_cost(sc.config)
    return sc


def render_wav(sc, cancel=None) -> bytes:
    """A Scenario's run -> the bytes of the audio.wav that ``synth run`` writes for it.  Only the
    radiated pressure is kept; ``cancel`` (a threading.Event) stops the run between blocks
    (synth.engine.pipeline.RunCancelled)."""
    from ..engine import pipeline
    from ..products.audio import write_wav
    from ..results.sink import SIGNAL_DTYPE

    model = sc.model
    sink = pipeline.MemorySink(model.n_samples, ["p_out_Pa"], available=pipeline.signal_keys(model))
    pipeline.run(model, sink, cancel=cancel)
    p = sink.arrays.pop("p_out_Pa")
    peak = max(float(np.max(p)), -float(np.min(p)))  # as results.taps.PeakTap: the peak of the float64 signal
    sr = model.sr_Hz
    # as signals.npz holds it (float32), whence audio.wav; a second at a time, not a copy of the run
    chunks = (p[i : i + sr].astype(SIGNAL_DTYPE).astype(np.float64) for i in range(0, p.size, sr))
    with tempfile.TemporaryDirectory(prefix="synth-studio-", ignore_cleanup_errors=True) as d:
        path = Path(d) / "audio.wav"
        write_wav(path, chunks, peak, sr)
        del p, sink
        return path.read_bytes()


#: the longest safe file name (UTF-8 bytes) an upload is written under (file systems allow 255)
_NAME_BYTES = 200


def _safe_name(name: str) -> str:
    base = os.path.basename(name.replace("\\", "/")).strip()
    keep = "".join(c if (c.isalnum() or c in "._-") else "_" for c in base).lstrip(".") or "upload"
    if len(keep.encode("utf-8")) > _NAME_BYTES:  # the stem shortened, the extension (the reader) kept
        stem, dot, ext = keep.rpartition(".")
        if not dot or len(ext.encode("utf-8")) > 16:
            stem, dot, ext = keep, "", ""
        stem = stem.encode("utf-8")[: _NAME_BYTES - len((dot + ext).encode("utf-8"))].decode("utf-8", "ignore")
        keep = (stem or "upload") + dot + ext
    return keep


def read_emg_upload(data: bytes, name: str, *, channels=None, kind=None, rate=None) -> dict:
    """An uploaded EMG file through the CLI's readers (synth.Scenario.from_files, as ``synth run
    EMG_FILE``): written to a private temporary folder (mode 0700) under its own name, read, and
    removed.  A bad file gets the CLI's message, naming the file as it was uploaded."""
    from ..scenario.core import Scenario

    fname = _safe_name(name)
    # a folder of mode 0700 (private to this user), removed with all in it
    with tempfile.TemporaryDirectory(prefix="synth-studio-emg-", ignore_cleanup_errors=True) as d:
        path = Path(d) / fname
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        try:
            sc = Scenario.from_files(emg=str(path), channels=channels, emg_kind=kind, emg_rate=rate,
                                     max_duration_s=MAX_UPLOAD_DURATION_S, max_values=MAX_UPLOAD_VALUES)  # fmt: skip
        except SynthError as exc:
            raise type(exc)(str(exc).replace(str(path), fname).replace(d + os.sep, "").replace(d, "")) from None
    act = sc.activation
    log = [line.replace(str(path), fname) for line in (sc.emg_activation.log if sc.emg_activation else [])]
    return {"activation": act, "log": log, "name": fname}


def _trace_table(act, max_points: int = 2000) -> dict:
    import posture

    step = max(1, int(np.ceil(act.t_s.size / max_points)))
    t = act.t_s[::step]
    return {"t_s": np.round(t, 5).tolist(),
            **{m: np.round(act.values[::step, j], 4).tolist() for j, m in enumerate(posture.MUSCLES)}}  # fmt: skip


class Studio:
    """The server's state: the live clients, the uploaded activation tables, the slots of the
    synthesis API and of the EMG reader."""

    def __init__(self, idle_timeout_s: float = IDLE_TIMEOUT_S):
        # the live clients, the synthesis requests running or waiting for the slot, the EMG reads
        self.clients = self.api_requests = self.emg_reads = 0
        self.tables: OrderedDict = OrderedDict()
        self.lock = threading.Lock()
        self.api_slots = asyncio.Semaphore(1)
        self.idle_timeout_s = idle_timeout_s

    def keep_table(self, act) -> str:
        token = secrets.token_urlsafe(12)
        with self.lock:
            self.tables[token] = act
            while len(self.tables) > MAX_TABLES:
                self.tables.popitem(last=False)
        return token


def connection_limits(nofile: int | None = None) -> tuple:
    """(connections, accept backlog) for a process that may open ``nofile`` files (default: its
    soft RLIMIT_NOFILE): MAX_CONNECTIONS, fewer where the limit is low, so that the connections,
    a burst of accepts not yet seen by the guard, and FD_RESERVE fit (an accept() past the
    limit would stop the server listening for a second)."""
    if nofile is None:
        import resource

        nofile = resource.getrlimit(resource.RLIMIT_NOFILE)[0]
        if nofile == resource.RLIM_INFINITY:
            nofile = 1 << 20
    room = max(0, nofile - FD_RESERVE)
    backlog = max(8, min(128, room // 4))
    return max(4, min(MAX_CONNECTIONS, room - 3 * backlog)), backlog


class ConnectionGuard:
    """The deadlines and the cap of the server's connections, kept at the transport (uvicorn has
    no deadline for a request's headers, and a connection that never finishes them holds a file):

    - a connection that is waiting for a request's headers (a new one, or a kept-alive one after
      its response) is closed HEADER_TIMEOUT_S after it started waiting, however slowly the
      bytes trickle in; one whose body is still coming BODY_TIMEOUT_S + 5 s after its headers
      is closed (the app answers 408 at BODY_TIMEOUT_S where it reads the body);
    - a connection whose output has not drained for SEND_TIMEOUT_S (a client that does not read)
      is dropped (aborted: closing would wait for the output);
    - past ``limit`` connections, a new one drops the oldest that is still sending its request
      or waiting between requests; where there is none, the new one is dropped.

    The connections are uvicorn's h11 protocol objects (:func:`guarded_protocol`); a WebSocket
    (upgraded) keeps its entry until its socket is closed."""

    def __init__(self, limit: int):
        self.limit = limit
        self.entries: dict = {}  # protocol -> _Entry, oldest first
        self.handle = None

    class _Entry:
        __slots__ = ("transport", "waiting_since", "headers_at", "cycle", "stalled_since", "upgraded")

        def __init__(self, transport, now):
            self.transport = transport
            self.waiting_since = now  # waiting for a request's headers since
            self.headers_at = None  # the current request's headers came at
            self.cycle = None
            self.stalled_since = None  # output not drained since
            self.upgraded = False

    def _state(self, proto, e, now) -> str:
        """'waiting' (for headers, or for the end of a body the response did not wait for),
        'body' (a request's body still coming), 'busy' (a request being answered, a WebSocket)."""
        import h11

        if e.upgraded:
            return "busy"
        if proto.cycle is not e.cycle:  # a new request's headers have come
            e.cycle, e.headers_at, e.waiting_since = proto.cycle, now, None
        theirs, ours = proto.conn.their_state, proto.conn.our_state
        if theirs is h11.IDLE or (theirs is h11.SEND_BODY and ours in (h11.DONE, h11.MUST_CLOSE)):
            if e.waiting_since is None:
                e.waiting_since = now
            return "waiting"
        e.waiting_since = None
        return "body" if theirs is h11.SEND_BODY else "busy"

    def opened(self, proto, transport) -> None:
        now = time.monotonic()
        self.entries[proto] = self._Entry(transport, now)
        if self.handle is None:
            self.handle = asyncio.get_running_loop().call_later(GUARD_EVERY_S, self.sweep)
        live = [(p, e) for p, e in list(self.entries.items()) if not self._prune(p, e)]
        if len(live) <= self.limit:
            return
        for p, e in live[:-1]:  # the oldest first, never the new one
            if self._state(p, e, now) in ("waiting", "body"):
                self._drop(p, e)
                return
        self._drop(proto, self.entries[proto])

    def upgraded(self, proto) -> None:
        if proto in self.entries:
            self.entries[proto].upgraded = True

    def closed(self, proto) -> None:
        if proto in self.entries and not self.entries[proto].upgraded:  # (an upgraded one's socket is the WebSocket's)
            del self.entries[proto]

    def _prune(self, proto, e) -> bool:
        """Forget a connection whose socket is closed (True)."""
        sock = e.transport.get_extra_info("socket")
        if sock is None or sock.fileno() < 0:
            self.entries.pop(proto, None)
            return True
        return False

    def _drop(self, proto, e) -> None:
        e.transport.abort()
        if not e.upgraded:
            self.entries.pop(proto, None)

    def sweep(self) -> None:
        now = time.monotonic()
        try:
            for p, e in list(self.entries.items()):
                if self._prune(p, e):
                    continue
                if e.transport.get_write_buffer_size() > 0:
                    if e.stalled_since is None:
                        e.stalled_since = now
                    elif now - e.stalled_since > SEND_TIMEOUT_S:
                        self._drop(p, e)
                        continue
                else:
                    e.stalled_since = None
                state = self._state(p, e, now)
                if state == "waiting" and now - e.waiting_since > HEADER_TIMEOUT_S:
                    self._drop(p, e)
                elif state == "body" and now - e.headers_at > BODY_TIMEOUT_S + 5.0:
                    self._drop(p, e)
        finally:
            self.handle = asyncio.get_running_loop().call_later(GUARD_EVERY_S, self.sweep) if self.entries else None


def guarded_protocol(guard: ConnectionGuard):
    """uvicorn's h11 protocol with ``guard`` told of each connection."""
    from uvicorn.protocols.http.h11_impl import H11Protocol

    class GuardedH11Protocol(H11Protocol):
        def connection_made(self, transport):
            super().connection_made(transport)
            guard.opened(self, transport)

        def handle_websocket_upgrade(self, event):
            guard.upgraded(self)
            super().handle_websocket_upgrade(event)

        def connection_lost(self, exc):
            guard.closed(self)
            super().connection_lost(exc)

    return GuardedH11Protocol


def _static_files() -> dict:
    root = resources.files("synth.studio") / "static"
    return {n: (root / n).read_bytes() for n in STATIC}


#: the element of index.html that :func:`render_index` fills with :func:`page_state`
START_STATE_TAG = b'<script id="start-state" type="application/json">null</script>'


def page_state() -> dict:
    """What the page shows before it connects: the settings every client's larynx starts with
    (live.start_settings: a modal voice on /i/), the vowel menu and the figure's muscle colours
    (the hello message carries the same)."""
    from . import live

    return {"settings": live.start_settings(), "vowels": live.vowels(), "muscle_colours": live.muscle_colours(),
            "max_p_lung_Pa": live.MAX_P_LUNG_PA}  # fmt: skip


def render_index(html: bytes) -> bytes:
    """index.html with :func:`page_state` in its start-state element (JSON that cannot end the
    script element: ``<``, ``>`` and ``&`` escaped)."""
    text = json.dumps(page_state(), separators=(",", ":"))
    text = text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
    return html.replace(START_STATE_TAG, START_STATE_TAG.replace(b">null<", b">" + text.encode() + b"<"), 1)


def make_app(*, host: str = "127.0.0.1", port: int = 8765, allow_hosts=(), idle_timeout_s: float = IDLE_TIMEOUT_S):
    from starlette.applications import Starlette
    from starlette.responses import JSONResponse, Response
    from starlette.routing import Route, WebSocketRoute

    from ..results.provenance import package_version

    files = _static_files()
    if START_STATE_TAG not in files["index.html"]:
        raise RuntimeError("synth/studio/static/index.html has no start-state element")
    page = {}  # "task": index.html with the start state, made in a thread as the server starts (it imports matplotlib)
    studio = Studio(idle_timeout_s)

    CLOSE = {"Connection": "close"}  # (a body not read to its end: the connection cannot carry another request)

    def error(status: int, message: str, headers=None):
        return JSONResponse({"error": message}, status_code=status, headers=headers)

    def index_html():
        """The task that makes the page (once, in a thread: some 0.5-2 s, mostly matplotlib's import)."""
        if "task" not in page:
            import anyio

            page["task"] = asyncio.ensure_future(anyio.to_thread.run_sync(render_index, files["index.html"]))
        return page["task"]

    @contextlib.asynccontextmanager
    async def lifespan(app):
        index_html()  # made while the browser opens, so that the first page comes at once
        yield

    async def index(request):
        html = await asyncio.shield(index_html())  # (a request that goes does not cancel it)
        return Response(html, media_type=MIME[".html"], headers={"Cache-Control": "no-store"})

    async def static(request):
        name = request.path_params["name"]
        if name not in files:
            return error(404, f"no such file: {_shown(name)}")
        return Response(files[name], media_type=MIME[Path(name).suffix], headers={"Cache-Control": "no-store"})

    async def health(request):
        return JSONResponse({"status": "ok", "version": package_version(), "clients": studio.clients})

    async def watch_disconnect(request, cancel: threading.Event):
        """Sets ``cancel`` when the client goes (its body read, the next receive waits for that)."""
        while True:
            m = await request.receive()
            if m["type"] == "http.disconnect":
                cancel.set()
                return

    async def synthesize(request):
        import anyio

        from ..engine.pipeline import RunCancelled

        try:
            body = await read_body(request, MAX_JSON_BYTES)
        except TooLarge:
            return error(413, f"request body: over the limit of {MAX_JSON_BYTES} bytes", CLOSE)
        except TooSlow:
            return error(408, f"request body: not received within {BODY_TIMEOUT_S:g} s", CLOSE)
        except Gone:
            return Response(status_code=499)
        try:
            raw = parse_json(body.decode("utf-8"), "request body")
        except UnicodeDecodeError:
            return error(400, "request body: not UTF-8 text")
        except SynthError as exc:
            return error(400, message(exc))
        if studio.api_requests >= 1 + API_WAITING:
            return error(503, f"the studio is synthesizing already, with {API_WAITING} requests waiting; try later",
                         {"Retry-After": "10"})  # fmt: skip
        studio.api_requests += 1  # (from here: the validation too is paid for by one of the few)
        cancel = threading.Event()
        watcher = asyncio.create_task(watch_disconnect(request, cancel))
        try:
            sc = await anyio.to_thread.run_sync(api_scenario, raw)  # validated and costed: nothing paid yet
            slot = asyncio.create_task(studio.api_slots.acquire())
            await asyncio.wait([slot, watcher], return_when=asyncio.FIRST_COMPLETED)
            if not slot.done():  # the client left while waiting (a cancelled acquire takes no slot)
                slot.cancel()
                return Response(status_code=499)
            try:
                wav = await anyio.to_thread.run_sync(render_wav, sc, cancel)
            finally:
                studio.api_slots.release()
        except RunCancelled:
            return Response(status_code=499)  # (nobody is there to read it)
        except SynthError as exc:
            return error(400, message(exc))
        finally:
            studio.api_requests -= 1
            watcher.cancel()
        return Response(wav, media_type="audio/wav")

    async def emg(request):
        q = request.query_params
        unknown = sorted(set(q) - {"name", "channels", "kind", "rate"})
        if unknown:
            return error(400, f"unknown parameter {_shown(unknown[0])}; allowed: channels, kind, name, rate")
        name = q.get("name", "")
        if not name:
            return error(400, "name: give the EMG file's name (its extension chooses the reader)")
        for key in ("name", "channels", "kind", "rate"):
            limit = MAX_NAME_CHARS if key == "name" else MAX_QUERY_CHARS
            if len(q.get(key, "")) > limit:
                return error(400, f"{key}: {len(q[key])} characters, over the limit of {limit}")
        kind = q.get("kind") or None
        if kind is not None and kind not in ("auto", "raw", "rectified", "envelope"):
            return error(400, f"kind = {_shown(kind)}: choose auto, raw, rectified or envelope")
        rate = None
        if q.get("rate"):
            try:
                rate = float(q["rate"])
            except ValueError:
                rate = math.nan
            if not (math.isfinite(rate) and rate > 0):
                return error(400, f"rate = {_shown(q['rate'])}: expected a sampling rate (Hz), a number above 0")
        if studio.emg_reads >= MAX_EMG_READS:  # before the body: a waiting upload holds no memory
            return error(503, f"the studio is reading {MAX_EMG_READS} uploads already; try again in a moment",
                         {"Retry-After": "5"})  # fmt: skip
        import anyio

        studio.emg_reads += 1
        try:
            try:
                data = await read_body(request, MAX_UPLOAD_BYTES)
            except TooLarge:
                return error(413, f"{_safe_name(name)}: over the upload limit of {MAX_UPLOAD_BYTES // (1024 * 1024)} MB",
                             CLOSE)  # fmt: skip
            except TooSlow:
                return error(408, f"{_safe_name(name)}: the upload did not arrive within {BODY_TIMEOUT_S:g} s", CLOSE)
            except Gone:
                return Response(status_code=499)
            try:
                res = await anyio.to_thread.run_sync(
                    lambda: read_emg_upload(data, name, channels=q.get("channels") or None, kind=kind, rate=rate)
                )
            except SynthError as exc:
                return error(400, message(exc))
        finally:
            studio.emg_reads -= 1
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
    app = Starlette(routes=routes, lifespan=lifespan)
    return GuardMiddleware(app, allowed_hosts(host, port, allow_hosts))


async def stream(ws, studio: Studio) -> None:
    """One live client.  The page sends JSON messages:

    - {"type": "set", "seq": N, "levels": {...}, "p_lung_Pa": P, "vowel": V} (any of the three):
      held from the first block that starts MARGIN_S past the playback (the queued blocks from
      there are computed again); the blocks carry the last seq number they were computed with;
    - {"type": "played", "samples": N}: the stream's sample the page's audio output plays next;
      the server stays up to LEAD_MAX_S ahead of it (between reports it assumes the playback goes
      on at the audio rate), so the queue is bounded.  A report past what was sent (by more than
      PLAYED_SLACK_S) gets an error message and counts as what was sent, and the playback is
      never taken to run faster than PLAYBACK_RATE_MAX times the audio rate; a client that
      reports nothing for the idle timeout (IDLE_TIMEOUT_S) is closed (code 1008);
    - {"type": "save"}, {"type": "record", "on": true|false}, {"type": "play_emg", "token": T}.

    The server sends binary blocks (synth.studio.session.pack: a header with the block's first sample i0 in
    the stream, F0, SPL, traces, the activations in effect, the folds' top view, the seq number;
    a block whose i0 is before the end of what was sent is written over the stream from i0) and
    JSON messages (types hello, toml and error).  A bad message of any kind (bad JSON, another
    type, an unknown key, a value out of its range) gets an error message with the
    configuration's one-line message and changes nothing; the connection stays.  At most
    OUTBOX_BLOCKS blocks wait to be sent (a client that does not read stops its synthesis), and
    messages are read at most MAX_MESSAGES_PER_S a second.
    """
    import logging

    import anyio
    from starlette.websockets import WebSocketDisconnect

    from . import live

    with studio.lock:
        full = studio.clients >= MAX_CLIENTS
        if not full:
            studio.clients += 1
    if full:
        await ws.accept()
        await ws.send_json({"type": "error", "message": f"the studio has {MAX_CLIENTS} clients already; try later"})
        await ws.close(code=1013)
        return
    try:
        await ws.accept()
        synth_, colours = await anyio.to_thread.run_sync(lambda: (live.LiveSynth(), live.muscle_colours()))
        loop = asyncio.get_running_loop()
        cond, stop = threading.Condition(), threading.Event()
        outbox = asyncio.Queue()  # blocks and the synthesis thread's messages: at most OUTBOX_BLOCKS (outstanding)
        idle_s = studio.idle_timeout_s
        await ws.send_json({"type": "hello", "sample_rate_Hz": synth_.sr, "block_s": synth_.block_s,
                            "margin_s": MARGIN_S, "lead_max_s": LEAD_MAX_S, "settings": synth_.settings(),
                            "full_scale_Pa": live.FULL_SCALE_PA, "max_p_lung_Pa": live.MAX_P_LUNG_PA,
                            "idle_timeout_s": idle_s, "vowels": live.vowels(), "muscle_colours": colours,
                            "view": synth_.view()})  # fmt: skip

        def table(token):
            with studio.lock:
                return studio.tables.get(token)

        session = StreamSession(synth_, tables=table)

        def producer() -> None:
            """The client's synthesis thread: what the session says (a block, a rollback, a wait),
            each block handed to the event loop's sender (the kernel and the posture integration
            release the GIL, so the event loop answers meanwhile).  It ends when ``stop`` is set."""
            while True:
                with cond:
                    while True:
                        if stop.is_set():
                            return
                        what, wait = session.next_action()
                        if what == "rollback":
                            session.rollback()
                        elif what == "step":
                            break
                        else:
                            cond.wait(min(wait + 0.002, 1.0))
                try:
                    item = session.step()
                except BaseException as exc:  # noqa: BLE001 -- a fault of ours: the sender raises it, which ends the connection
                    loop.call_soon_threadsafe(outbox.put_nowait, exc)
                    return
                with cond:  # an item for the sender, counted in session.outstanding
                    session.outstanding += 1
                loop.call_soon_threadsafe(outbox.put_nowait, item)

        def wake() -> None:
            with cond:
                cond.notify()

        async def sender():
            while True:
                item = await outbox.get()
                if isinstance(item, tuple):
                    await ws.send_bytes(item[0])
                    session.sent = max(session.sent, item[1])
                elif isinstance(item, dict):
                    await ws.send_json(item)
                else:
                    raise item
                with cond:
                    session.outstanding -= 1
                    cond.notify()

        async def watchdog():
            """Closes the connection when the client has reported no playback for idle_s."""
            while True:
                left = session.reported_at + idle_s - time.monotonic()
                if left > 0:
                    await asyncio.sleep(min(left + 0.01, 1.0))
                    continue
                why = f"no playback reported for {idle_s:g} s: the studio closes this stream (reload the page to play again)"
                with contextlib.suppress(Exception):
                    await asyncio.wait_for(ws.send_json({"type": "error", "message": why}), 2.0)
                with contextlib.suppress(Exception):
                    await asyncio.wait_for(ws.close(code=1008, reason=f"no playback reported for {idle_s:g} s"), 2.0)
                return

        async def receiver():
            tokens, last = float(MAX_MESSAGES_PER_S), time.monotonic()
            while True:
                m = await ws.receive()
                if m["type"] == "websocket.disconnect":
                    raise WebSocketDisconnect(m.get("code", 1000))
                now = time.monotonic()  # at most MAX_MESSAGES_PER_S a second: past it, read more slowly
                tokens = min(float(MAX_MESSAGES_PER_S), tokens + (now - last) * MAX_MESSAGES_PER_S)
                last = now
                if tokens < 1.0:
                    await asyncio.sleep((1.0 - tokens) / MAX_MESSAGES_PER_S)
                    tokens, last = 1.0, time.monotonic()
                tokens -= 1.0
                text = m.get("text")
                if text is None:
                    await ws.send_json({"type": "error", "message": "message: expected JSON text, got binary"})
                    continue
                if len(text) > MAX_JSON_BYTES:
                    await ws.send_json(
                        {"type": "error", "message": f"message over the limit of {MAX_JSON_BYTES} bytes"}
                    )
                    continue
                msg = None
                try:
                    msg = parse_json(text, "message")
                    if not isinstance(msg, dict):
                        raise InputError(f"message: expected a JSON object, got {json_type(msg)}")
                    replies, wake_up = session.on_message(msg)
                    for reply in replies:
                        await ws.send_json(reply)
                    if wake_up:
                        wake()
                except SynthError as exc:
                    seq = msg.get("seq") if isinstance(msg, dict) else None
                    await ws.send_json({"type": "error", "message": message(exc),
                                        "seq": seq if isinstance(seq, int) and not isinstance(seq, bool) else None})  # fmt: skip
                except Exception as exc:  # noqa: BLE001 -- a fault of ours: logged, said, and the connection kept
                    logging.getLogger("synth.studio").exception("a WebSocket message could not be handled")
                    await ws.send_json({"type": "error", "message": f"message: not handled (an error of the studio: "
                                                                    f"{type(exc).__name__}); nothing changed"})  # fmt: skip

        thread = threading.Thread(target=producer, name="studio-synthesis", daemon=True)
        thread.start()
        tasks = [asyncio.create_task(sender()), asyncio.create_task(receiver()), asyncio.create_task(watchdog())]
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)  # a disconnect (or the watchdog) ends all
        finally:
            stop.set()
            wake()
            await anyio.to_thread.run_sync(thread.join, 10.0)
            for t in tasks:  # a closed connection ends a task with an error: that is the end, not a fault
                t.cancel()
                if t.done() and not t.cancelled():
                    t.exception()
    except WebSocketDisconnect:
        pass
    finally:
        with studio.lock:
            studio.clients -= 1


def serve(
    host: str = "127.0.0.1",
    port: int = 8765,
    *,
    open_browser: bool = True,
    allow_hosts=(),
    log_level: str = "warning",
    idle_timeout_s: float = IDLE_TIMEOUT_S,
) -> None:
    """Run the studio until Ctrl-C.  ``idle_timeout_s``: a live client that reports no playback
    for this long is closed (IDLE_TIMEOUT_S; at most MAX_IDLE_TIMEOUT_S; lower for tests)."""
    import uvicorn

    import socket

    if not (isinstance(port, int) and 0 < port < 65536):
        raise InputError(f"--port {port!r}: expected a TCP port, 1..65535")
    ok = isinstance(idle_timeout_s, (int, float)) and not isinstance(idle_timeout_s, bool)
    if not (ok and 0.5 <= idle_timeout_s <= MAX_IDLE_TIMEOUT_S):
        raise InputError(
            f"--idle-timeout {idle_timeout_s!r} s is outside the allowed range [0.5, {MAX_IDLE_TIMEOUT_S:g}] s"
        )
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise InputError(f"--host {host} --port {port}: cannot listen there ({exc.strerror or exc})") from None
    app = make_app(host=host, port=port, allow_hosts=allow_hosts, idle_timeout_s=float(idle_timeout_s))
    shown = "127.0.0.1" if host in ("0.0.0.0", "::") else (f"[{host}]" if ":" in host else host)
    url = f"http://{shown}:{port}/"
    connections, backlog = connection_limits()
    config = uvicorn.Config(app, log_level=log_level, ws_max_size=MAX_JSON_BYTES, ws_per_message_deflate=False,
                            http=guarded_protocol(ConnectionGuard(connections)), backlog=backlog,
                            limit_concurrency=2 * connections,  # a second wall behind the guard: 503 past it
                            timeout_keep_alive=KEEP_ALIVE_S, h11_max_incomplete_event_size=MAX_HEADER_BYTES)  # fmt: skip
    if open_browser:
        import webbrowser

        threading.Timer(1.0, lambda: webbrowser.open(url)).start()
    print(f"synth studio on {url} (Ctrl-C stops it)", flush=True)
    try:
        uvicorn.Server(config).run(sockets=[sock])
    finally:
        sock.close()
