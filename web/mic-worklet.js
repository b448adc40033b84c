// AudioWorklet: the microphone's float samples at the context's rate, mixed to
// mono, low-passed and decimated to 16 kHz, as 16-bit integers in blocks of
// 0.1 s (what /listen expects), plus the level for the meter.
const TARGET_RATE = 16000;
const BLOCK_SAMPLES = 1600;

class MicDownsampler extends AudioWorkletProcessor {
  constructor() {
    super();
    this.ratio = sampleRate / TARGET_RATE;
    this.position = 0; // input samples since the last output sample
    this.accumulated = 0;
    this.count = 0;
    this.block = new Int16Array(BLOCK_SAMPLES);
    this.filled = 0;
    this.peak = 0;
  }

  process(inputs) {
    const input = inputs[0];
    if (!input || input.length === 0) return true;
    const channels = input.length;
    const frames = input[0].length;
    for (let i = 0; i < frames; i++) {
      let sample = 0;
      for (let c = 0; c < channels; c++) sample += input[c][i];
      sample /= channels;
      // Box-car average over each output period: a cheap anti-alias filter.
      this.accumulated += sample;
      this.count += 1;
      this.position += 1;
      if (this.position >= this.ratio) {
        this.position -= this.ratio;
        const value = Math.max(-1, Math.min(1, this.accumulated / this.count));
        this.accumulated = 0;
        this.count = 0;
        this.peak = Math.max(this.peak, Math.abs(value));
        this.block[this.filled++] = Math.round(value * 32767);
        if (this.filled === BLOCK_SAMPLES) {
          this.port.postMessage({ pcm: this.block.buffer, level: this.peak }, [this.block.buffer]);
          this.block = new Int16Array(BLOCK_SAMPLES);
          this.filled = 0;
          this.peak = 0;
        }
      }
    }
    return true;
  }
}

registerProcessor('mic-downsampler', MicDownsampler);
