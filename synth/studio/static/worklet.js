// synth studio: the AudioWorklet that plays the blocks the server streams.
// A queue of blocks ({samples: Float32Array, seq}); playback starts once `prebuffer` samples are
// queued; a render quantum that finds the queue empty after that is an underrun (counted once per
// starvation). It reports the samples it has played (the server stays a fixed lead ahead of them)
// and, when it starts the first sample of a block computed with a newer input (`seq`), the moment
// it did so, for the page's latency measurement.
class StudioPlayer extends AudioWorkletProcessor {
  constructor(options) {
    super();
    this.queue = [];
    this.offset = 0;
    this.queued = 0;
    this.prebuffer = (options.processorOptions && options.processorOptions.prebuffer) || 1764;
    this.started = false;
    this.starving = false;
    this.underruns = 0;
    this.starvedFrames = 0;
    this.played = 0;
    this.lastSeq = 0;
    this.calls = 0;
    this.port.onmessage = (e) => {
      const d = e.data;
      if (d.type === "block") {
        this.queue.push(d);
        this.queued += d.samples.length;
      } else if (d.type === "reset") {
        this.queue = []; this.queued = 0; this.offset = 0; this.started = false; this.starving = false;
      }
    };
  }

  process(inputs, outputs) {
    const out = outputs[0][0];
    const n = out.length;
    let i = 0;
    if (!this.started && this.queued >= this.prebuffer) this.started = true;
    if (this.started) {
      while (i < n) {
        if (this.queue.length === 0) {
          if (!this.starving) { this.underruns += 1; this.starving = true; }
          this.starvedFrames += n - i;
          break;
        }
        this.starving = false;
        const b = this.queue[0];
        if (this.offset === 0 && b.seq > this.lastSeq) {
          this.lastSeq = b.seq;
          this.port.postMessage({type: "playing", seq: b.seq, frame: currentFrame + i, time: currentTime});
        }
        const m = Math.min(n - i, b.samples.length - this.offset);
        out.set(b.samples.subarray(this.offset, this.offset + m), i);
        i += m; this.offset += m; this.queued -= m; this.played += m;
        if (this.offset >= b.samples.length) { this.queue.shift(); this.offset = 0; }
      }
    }
    for (; i < n; i++) out[i] = 0;
    this.calls += 1;
    if (this.calls % 4 === 0) {
      this.port.postMessage({type: "played", played: this.played, queued: this.queued,
                             underruns: this.underruns, starved: this.starvedFrames, started: this.started});
    }
    return true;
  }
}
registerProcessor("studio-player", StudioPlayer);
