// The session's live WebSocket: steps, interpretations and episode events
// in; commands, qualifiers and transcripts out. It reconnects by itself with
// a backoff that tops out at 8 s, and says how the connection stands.

import { parseJson } from './api.js';

export class LiveSocket {
  /**
   * `url()` gives the address (asked again at each reconnect);
   * `onMessage(message)` gets each parsed message; `onConnection(kind, text)`
   * gets `'', 'connecting'`, `'ok', 'connected'` or
   * `'down', 'disconnected: reconnecting'`.
   */
  constructor({ url, onMessage, onConnection }) {
    this.url = url;
    this.onMessage = onMessage;
    this.onConnection = onConnection;
    this.socket = null;
    this.reconnectDelayMs = 500;
    this.closed = false;
  }

  connect() {
    const socket = new WebSocket(this.url());
    this.socket = socket;
    this.onConnection('', 'connecting');
    socket.addEventListener('open', () => {
      this.reconnectDelayMs = 500;
      this.onConnection('ok', 'connected');
    });
    socket.addEventListener('message', (event) => {
      const parsed = parseJson(event.data);
      // The server sends JSON only; anything else is said, not thrown.
      this.onMessage(parsed.ok ? parsed.value : { type: 'error', message: 'the server sent a message that is not JSON' });
    });
    socket.addEventListener('close', () => {
      if (this.socket !== socket || this.closed) return;
      this.onConnection('down', 'disconnected: reconnecting');
      setTimeout(() => this.connect(), this.reconnectDelayMs);
      this.reconnectDelayMs = Math.min(this.reconnectDelayMs * 2, 8000);
    });
  }

  /** Sends `message` as JSON; false when the socket is not open. */
  send(message) {
    if (this.socket && this.socket.readyState === WebSocket.OPEN) {
      this.socket.send(JSON.stringify(message));
      return true;
    }
    return false;
  }

  close() {
    this.closed = true;
    if (this.socket) this.socket.close();
  }
}

/** `ws:` or `wss:` to the page's own host, with `path`. */
export function socketUrl(path) {
  const scheme = location.protocol === 'https:' ? 'wss' : 'ws';
  return `${scheme}://${location.host}${path}`;
}
