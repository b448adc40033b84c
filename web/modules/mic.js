// The microphone: push-to-talk (hold the button, or the space bar, or the
// focused button's Space or Enter key) or "keep listening", audio
// downsampled to 16 kHz by an AudioWorklet and streamed to /listen.

import { parseJson } from './api.js';
import { socketUrl } from './socket.js';

export class Microphone {
  /**
   * `elements`: {button, label, level, partial, toggle}; `report(text)`
   * puts a line in the heard list; `session()` gives {id, token, voice}.
   */
  constructor({ elements, report, session }) {
    this.elements = elements;
    this.report = report;
    this.session = session;
    this.context = null;
    this.stream = null;
    this.node = null;
    this.socket = null;
    this.talking = false;
    this.wantsToTalk = false;
  }

  async ensureOpen() {
    if (this.context) return;
    this.stream = await navigator.mediaDevices.getUserMedia({ audio: { channelCount: 1, echoCancellation: true, noiseSuppression: true } });
    this.context = new AudioContext();
    await this.context.audioWorklet.addModule('/mic-worklet.js');
    const source = this.context.createMediaStreamSource(this.stream);
    this.node = new AudioWorkletNode(this.context, 'mic-downsampler');
    this.node.port.onmessage = (event) => {
      this.elements.level.value = event.data.level;
      if (this.talking && this.socket && this.socket.readyState === WebSocket.OPEN) this.socket.send(event.data.pcm);
    };
    source.connect(this.node);
  }

  // With "keep listening" the person may be talking to someone else, so the
  // server asks for more confidence than with the button held.
  listenMode() {
    return this.elements.toggle.checked ? 'continuous' : 'push_to_talk';
  }

  keepsListening() {
    return this.elements.toggle.checked;
  }

  openListen() {
    const { id, token } = this.session();
    return new Promise((resolve, reject) => {
      const socket = new WebSocket(socketUrl(`/api/sessions/${id}/listen?token=${encodeURIComponent(token)}`));
      socket.binaryType = 'arraybuffer';
      socket.addEventListener('open', () => {
        socket.send(JSON.stringify({ config: { sample_rate: 16000, listen_mode: this.listenMode() } }));
        resolve(socket);
      });
      socket.addEventListener('error', () => reject(new Error('cannot open the audio stream')));
      socket.addEventListener('message', (event) => this.onListenMessage(event.data));
      socket.addEventListener('close', () => {
        delete this.elements.button.dataset.finishing;
        if (this.socket === socket) this.socket = null;
      });
    });
  }

  onListenMessage(data) {
    const parsed = parseJson(data);
    if (!parsed.ok || !parsed.value) {
      this.report('audio: the server sent a message that is not JSON');
      return;
    }
    const message = parsed.value;
    if (message.partial !== undefined) {
      this.elements.partial.textContent = message.partial;
    } else if (message.text !== undefined) {
      this.elements.partial.textContent = '';
      // The answer to the release's reset is the utterance's last result.
      delete this.elements.button.dataset.finishing;
    } else if (message.error) {
      this.report(`audio: ${message.error.message}`);
    }
  }

  /** The open stream learns a new listening mode at once. */
  modeChanged() {
    if (this.socket && this.socket.readyState === WebSocket.OPEN) {
      this.socket.send(JSON.stringify({ config: { sample_rate: 16000, listen_mode: this.listenMode() } }));
    }
  }

  async startTalking() {
    const session = this.session();
    if (this.talking || !session || !session.voice) return;
    // A quick press can be released before the microphone is open: remember
    // the wish, so the release still counts once the awaits are over.
    this.wantsToTalk = true;
    try {
      await this.ensureOpen();
      if (this.context.state === 'suspended') await this.context.resume();
      if (!this.socket) this.socket = await this.openListen();
    } catch (error) {
      this.wantsToTalk = false;
      this.report(`microphone: ${error.message}`);
      return;
    }
    if (!this.wantsToTalk) return;
    this.talking = true;
    this.elements.button.classList.add('on');
    this.elements.button.setAttribute('aria-pressed', 'true');
    this.elements.label.textContent = 'listening…';
  }

  stopTalking() {
    this.wantsToTalk = false;
    if (!this.talking) return;
    this.talking = false;
    this.elements.button.classList.remove('on');
    this.elements.button.setAttribute('aria-pressed', 'false');
    this.elements.label.textContent = 'hold to talk';
    // Push-to-talk released: end the utterance, keep the stream for the next.
    // Until its last result is back, words of it may still act on the robot.
    if (this.socket && this.socket.readyState === WebSocket.OPEN) {
      this.elements.button.dataset.finishing = 'true';
      this.socket.send(JSON.stringify({ reset: 1 }));
    }
  }

  /** A press: held talk, or with "keep listening" on, a switch. */
  press() {
    if (this.keepsListening()) {
      if (this.talking) this.stopTalking(); else this.startTalking();
    } else {
      this.startTalking();
    }
  }

  /** A release: ends held talk (a switch stays as it is). */
  release() {
    if (!this.keepsListening()) this.stopTalking();
  }

  /** Wires the button to the pointer and to its own keys. */
  wire() {
    const button = this.elements.button;
    button.addEventListener('pointerdown', (event) => {
      // Captured, so a finger that drifts off the button while talking still
      // releases on this button.
      if (button.setPointerCapture) button.setPointerCapture(event.pointerId);
      this.press();
    });
    button.addEventListener('pointerup', () => this.release());
    button.addEventListener('pointerleave', () => this.release());
    button.addEventListener('contextmenu', (event) => event.preventDefault());
    // From the keyboard: Space or Enter held on the focused button talks
    // while held, as the mouse does.
    button.addEventListener('keydown', (event) => {
      if (event.key !== ' ' && event.key !== 'Enter') return;
      event.preventDefault();
      event.stopPropagation();
      if (!event.repeat) this.press();
    });
    button.addEventListener('keyup', (event) => {
      if (event.key !== ' ' && event.key !== 'Enter') return;
      event.preventDefault();
      event.stopPropagation();
      this.release();
    });
    // Space and Enter are handled above; a click the keyboard still makes
    // must not count twice.
    button.addEventListener('click', (event) => event.preventDefault());
    this.elements.toggle.addEventListener('change', () => this.modeChanged());
  }
}
