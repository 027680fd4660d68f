// synth studio: the AudioWorklet that plays the stream the server sends.
// The stream is a ring of samples addressed by their index in the stream: a block ({samples, seq,
// i0}) is written at samples i0 .. i0 + n - 1, over whatever was there. The server runs ahead of
// the playback and, on a new input, computes the blocks from just past the playback again
// (synth/studio/server.py), so a block may overwrite samples already queued; when the playback
// has already passed i0, the block's samples from the playback on are the ones that count
// ("late": they follow the same state, a few ms further on, so the seam is small). Playback starts
// once `prebuffer` samples are queued; a render quantum that reaches the end of the stream is an
// underrun (counted once per starvation). A sample played from an older input than one already
// played ("stale": a replacement that has not caught up with the playback) is counted too.
// It reports the stream's sample it plays next (the server keeps its queue against it) and, when
// it plays the first sample computed with a newer input (`seq`), the moment it did so, for the
// page's latency measurement.
const RING = 1 << 17;  // samples (2.97 s at 44.1 kHz): more than the server's deepest lead

class StudioPlayer extends AudioWorkletProcessor {
  constructor(options) {
    super();
    this.ring = new Float32Array(RING);
    this.pos = 0;        // the stream's sample played next
    this.end = 0;        // one past the last sample received
    this.marks = [];     // [i0, seq] of the blocks from the playback on, in stream order
    this.prebuffer = (options.processorOptions && options.processorOptions.prebuffer) || 1764;
    this.started = false;
    this.starving = false;
    this.underruns = 0;
    this.starvedFrames = 0;
    this.replaced = 0;   // samples of the queue written over
    this.late = 0;       // blocks that came after the playback had passed their start
    this.stale = 0;      // blocks of an older input played after a newer one
    this.lastSeq = 0;
    this.calls = 0;
    this.port.onmessage = (e) => { if (e.data.type === "block") this.place(e.data); };
  }

  place(b) {
    let samples = b.samples, i0 = b.i0;
    if (i0 < this.pos) {  // late: the playback has passed the block's start
      this.late += 1;
      if (i0 + samples.length <= this.pos) return;
      samples = samples.subarray(this.pos - i0); i0 = this.pos;
    }
    if (i0 > this.end) {  // a gap (the server never leaves one): play on from the block
      if (this.pos === this.end) this.pos = i0;
      this.end = i0;
    }
    const n = samples.length, i1 = i0 + n;
    this.replaced += Math.max(0, Math.min(i1, this.end) - i0);
    const at = i0 % RING, first = Math.min(n, RING - at);
    this.ring.set(samples.subarray(0, first), at);
    if (first < n) this.ring.set(samples.subarray(first), 0);
    if (i1 > this.end) this.end = i1;
    // the marks: those inside the block are written over; the one before it may now run into it
    const m = this.marks;
    let k = 0;
    while (k < m.length && m[k][0] < i0) k++;
    let j = k;
    while (j < m.length && m[j][0] < i1) j++;
    const after = j > k ? m[j - 1][1] : (k > 0 ? m[k - 1][1] : null);  // the seq that was at i1
    const repl = [[i0, b.seq]];
    if (i1 < this.end && (j >= m.length || m[j][0] > i1) && after !== null) repl.push([i1, after]);
    m.splice(k, j - k, ...repl);
  }

  process(inputs, outputs) {
    const out = outputs[0][0];
    const n = out.length;
    let i = 0;
    if (!this.started && this.end - this.pos >= this.prebuffer) this.started = true;
    if (this.started) {
      while (i < n) {
        if (this.pos >= this.end) {
          if (!this.starving) { this.underruns += 1; this.starving = true; }
          this.starvedFrames += n - i;
          break;
        }
        this.starving = false;
        const m = this.marks;
        while (m.length > 1 && m[1][0] <= this.pos) m.shift();
        if (m.length && m[0][0] <= this.pos && !m[0].played) {
          m[0].played = true;
          if (m[0][1] > this.lastSeq) {
            this.lastSeq = m[0][1];
            this.port.postMessage({type: "playing", seq: this.lastSeq, frame: currentFrame + i, time: currentTime});
          } else if (m[0][1] < this.lastSeq) {
            this.stale += 1;
          }
        }
        let stop = Math.min(this.end, this.pos + (n - i));
        if (m.length > 1) stop = Math.min(stop, m[1][0]);
        const c = stop - this.pos, at = this.pos % RING, first = Math.min(c, RING - at);
        out.set(this.ring.subarray(at, at + first), i);
        if (first < c) out.set(this.ring.subarray(0, c - first), i + first);
        i += c; this.pos += c;
      }
    }
    for (; i < n; i++) out[i] = 0;
    this.calls += 1;
    if (this.calls % 8 === 0) {  // every 23 ms: the server counts the playback on between reports
      this.port.postMessage({type: "played", played: this.pos, queued: this.end - this.pos, underruns: this.underruns,
                             starved: this.starvedFrames, replaced: this.replaced, late: this.late,
                             stale: this.stale, started: this.started});
    }
    return true;
  }
}
registerProcessor("studio-player", StudioPlayer);
