"""One live client's stream, apart from its socket: what the studio synthesizes next, when it
rolls back, and what each message of the page changes (synth.studio.server.stream is the
adapter that carries the blocks and the messages).  Nothing here waits, sends or starts a
thread, so the scheduling is tested with a fake clock and a fake synthesizer
(tests/test_studio_session.py).
"""

from __future__ import annotations

import json
import math
import struct
import time

from ..exceptions import InputError, SynthError
from .messages import json_type, message, refuse_paths, shown

#: blocks (and the synthesis thread's messages) waiting to be sent to one client: a client that
#: does not read stops its synthesis here (32 blocks: 0.64 s of sound, some 0.3 MB)
OUTBOX_BLOCKS = 32
#: a client's ``played`` counts at most this far (s) past the samples sent to it, and the playback
#: runs at most PLAYBACK_RATE_MAX times the audio rate from the hello on, plus PLAYED_SLACK_S
#: (a sound card's clock against the server's): a report past the samples sent gets an error
#: message and is taken as the most that is possible
PLAYED_SLACK_S = 0.25
PLAYBACK_RATE_MAX = 1.01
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
#: the keys of each message type the page sends
MESSAGE_KEYS = {"set": {"type", "seq", "levels", "p_lung_Pa", "vowel"}, "played": {"type", "samples"},
                "save": {"type"}, "record": {"type", "on"}, "play_emg": {"type", "token"}}  # fmt: skip
#: the largest sample count or seq number a message may carry (integers exact in JSON's doubles)
MAX_COUNT = 2**53


def _count(value, what: str) -> int:
    """A whole number 0..MAX_COUNT from a message (an integral float too), or an InputError."""
    ok = not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
    if not (ok and value == int(value) and 0 <= value <= MAX_COUNT):
        if isinstance(value, str):
            text = shown(value, 40)
        elif isinstance(value, (dict, list)):
            text = json_type(value)
        else:
            text = json.dumps(value)[:40]
        raise InputError(f"{what} = {text}: expected a whole number 0..2^53")
    return int(value)


def pack(info: dict, audio) -> bytes:
    """One block for the page: uint32 length of the JSON header, the header, padding to 4 bytes,
    then the float32 samples."""
    head = json.dumps(info, separators=(",", ":")).encode()
    pad = (-(4 + len(head))) % 4
    return struct.pack("<I", len(head)) + head + b" " * pad + audio.astype("<f4").tobytes()


class StreamSession:
    """The stream of one live larynx (``synth``: a synth.studio.live.LiveSynth), by the times of
    ``clock``; ``tables(token)`` gives an uploaded activation table (None for an unknown token).

    The producer asks :meth:`next_action` what to do: "step" (:meth:`step` the next block),
    "rollback" (:meth:`rollback`) or "wait" so long; the page's messages go to
    :meth:`on_message`.  :attr:`outstanding` counts the items handed to the sender and not yet
    sent (at most OUTBOX_BLOCKS), :attr:`sent` the samples sent."""

    def __init__(self, synth, *, clock=time.monotonic, tables=lambda token: None):
        self.synth, self.sr, self.clock, self.tables = synth, synth.sr, clock, tables
        self.t_hello = self.reported_at = self.rolled_at = clock()
        self.seq = self.played = self.produced = self.sent = self.outstanding = self.ver = 0
        self.played_at = 0.0
        self.recorder = None
        self.want = {"levels": None, "p_lung_Pa": None, "vowel": None, "table": None}  # key: (version, value)
        self.snaps = []  # (i0, the larynx's state at i0) of every block not yet played
        self.rollback_due = False

    # --- the schedule ---------------------------------------------------------------------------
    def played_now(self) -> float:
        """The stream's sample the page plays now (estimated): its last report, carried on at
        the audio rate since it came (for at most EXTRAPOLATE_S, so a page that stops playing
        stops the stream soon after)."""
        since = min(self.clock() - self.played_at, EXTRAPOLATE_S) if self.played else 0.0
        return self.played + since * self.sr

    def ahead_s(self) -> float:
        """How far the synthesis is ahead of the page's playback (s)."""
        return (self.produced - self.played_now()) / self.sr

    def lead_s(self) -> float:
        """How far ahead to synthesize now: from LEAD_MIN_S after a rollback up to LEAD_MAX_S."""
        return min(LEAD_MAX_S, LEAD_MIN_S + LEAD_GROWTH * (self.clock() - self.rolled_at))

    def next_action(self) -> tuple[str, float]:
        """("step", 0), ("rollback", 0), or ("wait", seconds): a due rollback at most every
        ROLLBACK_EVERY_S, no block while OUTBOX_BLOCKS wait to be sent, else a block whenever
        the stream is less than :meth:`lead_s` ahead of the playback."""
        if self.rollback_due:
            wait = self.rolled_at + ROLLBACK_EVERY_S - self.clock()
            return ("rollback", 0.0) if wait <= 0.0 else ("wait", wait)
        if self.outstanding >= OUTBOX_BLOCKS:
            return "wait", 1.0  # (the sender wakes it)
        wait = self.ahead_s() - self.lead_s()
        return ("step", 0.0) if wait < 0.0 else ("wait", wait)

    def rollback(self) -> None:
        """Back to the first kept block start MARGIN_S or more past the playback, if the
        stream has gone past it (else the new input simply comes with the next block)."""
        self.rollback_due = False
        self.rolled_at = self.clock()
        target = self.played_now() + MARGIN_S * self.sr
        snaps = self.snaps
        k = next((k for k, (i0, _) in enumerate(snaps) if i0 >= target), None)
        if k is None or snaps[k][0] >= self.produced:
            return
        i0, snap = snaps[k]
        self.synth.restore(snap)
        del snaps[k:]
        self.produced = i0
        if self.recorder is not None:
            self.recorder.truncate(self.synth.samples / self.sr)

    def prune(self) -> None:
        """Forget the states of blocks that have been played."""
        snaps, now = self.snaps, self.played_now()
        k = 0
        while k + 1 < len(snaps) and snaps[k + 1][0] <= now:
            k += 1
        del snaps[:k]

    # --- the blocks -----------------------------------------------------------------------------
    def apply_wanted(self) -> None:
        """The inputs the page wants that the larynx does not hold yet (each input has a
        version; a rolled-back larynx holds older ones, and gets them again)."""
        synth, done = self.synth, self.synth.applied
        for key, setter in (("levels", synth.set_levels), ("p_lung_Pa", synth.set_lung_pressure),
                            ("vowel", synth.set_vowel), ("table", synth.play_table)):  # fmt: skip
            w = self.want[key]
            if w is not None and w[0] > done[key]:
                setter(w[1])
                done[key] = w[0]

    def step(self):
        """The next block: (its bytes for the page, the sample after it), its starting state
        kept; or, for a block that diverged, an error message (a dict), the larynx started
        afresh and every kept state dropped (no way back past a fresh larynx)."""
        synth = self.synth
        c0 = time.perf_counter()
        seq = self.seq  # read before the inputs: a block never claims a newer seq than it used
        i0 = self.produced
        self.snaps.append((i0, synth.snapshot()))  # the state this block starts from
        try:
            self.apply_wanted()
            settings = synth.settings()
            r = synth.step()
        except SynthError as exc:
            synth.restart()
            self.snaps.clear()
            return {"type": "error", "message": message(exc) + "; the larynx starts afresh"}
        info = r["info"]
        if self.recorder is not None:
            levels = info["activation"] if synth.playing_table or info["playing_file"] else settings["levels"]
            self.recorder.block(synth.samples / self.sr - info["n"] / self.sr, levels, settings["p_lung_Pa"],
                                info["n"] / self.sr)  # fmt: skip
        info.update(seq=seq, i0=i0, compute_ms=round((time.perf_counter() - c0) * 1e3, 2))
        self.produced += info["n"]
        self.prune()
        return pack(info, r["audio"]), i0 + info["n"]

    # --- the page's messages --------------------------------------------------------------------
    def _want(self, key: str, value) -> None:
        self.ver += 1
        self.want[key] = (self.ver, value)

    def on_message(self, msg: dict) -> tuple[list, bool]:
        """(the replies, whether the producer is to be woken) of one message of the page (a
        parsed JSON object); a bad message raises InputError and changes nothing."""
        kind = msg.get("type")
        if not isinstance(kind, str) or kind not in MESSAGE_KEYS:
            what = shown(kind) if isinstance(kind, str) else json_type(kind)
            raise InputError(f"message type {what}: expected set, played, save, record or play_emg")
        extra = sorted(set(msg) - MESSAGE_KEYS[kind])
        if extra:
            allowed = ", ".join(sorted(MESSAGE_KEYS[kind] - {"type"})) or "none"
            raise InputError(f"{kind}: unknown key {shown(extra[0])}; allowed: {allowed}")
        return getattr(self, f"_on_{kind}")(msg)

    def _on_played(self, msg) -> tuple[list, bool]:
        n = _count(msg.get("samples"), "played: samples")
        self.reported_at = now = self.clock()
        replies = []
        if n > self.sent + PLAYED_SLACK_S * self.sr:  # no player plays what it was not sent
            replies.append({"type": "error", "message": f"played: samples = {n} is past the {self.sent} samples "
                                                        f"sent; taken as {self.sent}"})  # fmt: skip
            n = self.sent
        # nor faster than its clock
        n = min(n, int(((now - self.t_hello) * PLAYBACK_RATE_MAX + PLAYED_SLACK_S) * self.sr))
        if n >= self.played:
            self.played = n
            self.played_at = now  # (no wake: the producer's wait already counts the playback on)
        return replies, False

    def _on_set(self, msg) -> tuple[list, bool]:
        from . import live

        new = {}
        seq = _count(msg["seq"], "set: seq") if "seq" in msg else self.seq
        if "levels" in msg:
            lv = msg["levels"]
            if not isinstance(lv, dict):
                raise InputError(f"activation: expected a table of muscles, got {json_type(lv)}")
            w, t = self.want["levels"], self.want["table"]
            base = w[1] if w is not None and (t is None or w[0] > t[0]) else self.synth.levels
            merged = {**base, **{str(k).upper(): v for k, v in lv.items()}}
            live.check_inputs(levels=merged)
            new["levels"] = merged
        for key in ("p_lung_Pa", "vowel"):
            if key in msg:
                refuse_paths({key: msg[key]})  # (a vowel must name a preset, not a file)
                live.check_inputs(**{key: msg[key]})
                new[key] = msg[key]
        for key, value in new.items():  # all validated: a bad message changes nothing
            self._want(key, value)
        self.seq = seq
        if new:
            self.rollback_due = True
        return [], bool(new)

    def _on_save(self, msg) -> tuple[list, bool]:
        from . import live

        return [{"type": "toml", "what": "save", "text": live.settings_toml(self.synth.settings())}], False

    def _on_record(self, msg) -> tuple[list, bool]:
        from . import live

        on = msg.get("on")
        if not isinstance(on, bool):
            raise InputError(f"record: on = {shown(json.dumps(on), 40)}: expected true or false")
        # the recording runs from and to what the page plays (as an input would take effect),
        # not from and to the head of the speculative queue
        heard_s = min(self.synth.samples, self.played_now() + MARGIN_S * self.sr) / self.sr
        if on:
            if self.recorder is not None:
                raise InputError("record: already recording (on = false ends it)")
            self.recorder = live.Recorder(self.synth.settings(), heard_s)
            return [{"type": "recording", "on": True}], False
        rec, self.recorder = self.recorder, None
        if rec is None:
            raise InputError("record: not recording")
        rec.close(heard_s)
        return [{"type": "toml", "what": "record", "text": rec.toml(self.sr)}], False

    def _on_play_emg(self, msg) -> tuple[list, bool]:
        token = msg.get("token")
        if not isinstance(token, str):
            raise InputError(f"play_emg: token: expected the token of an upload, got {json_type(token)}")
        act = self.tables(token)
        if act is None:
            raise InputError("play_emg: unknown token (upload the file again)")
        self._want("table", act)
        self.rollback_due = True
        return [], True
