// One request in flight at a time, and only the latest of those asked for
// while it was: a drag asks for a preview at every pointer move, and the
// server should trace the floorplan for the last of them, not for each.
// Pure: the sending is the caller's.

export class LatestOnly {
  /**
   * `send(value)` returns a promise of the answer; `onAnswer(value,
   * outcome)` gets `{ok: true, answer}` or `{ok: false, error}` for each
   * request that was sent, in order.
   */
  constructor(send, onAnswer) {
    this.send = send;
    this.onAnswer = onAnswer;
    this.inFlight = false;
    this.hasPending = false;
    this.pending = undefined;
  }

  /** Sends `value` now if nothing is in flight, else keeps it (replacing an older one) for later. */
  request(value) {
    if (this.inFlight) {
      this.pending = value;
      this.hasPending = true;
      return;
    }
    this.run(value);
  }

  /** Whether an answer is still to come for what was last asked. */
  get busy() {
    return this.inFlight || this.hasPending;
  }

  async run(value) {
    this.inFlight = true;
    let outcome;
    try {
      outcome = { ok: true, answer: await this.send(value) };
    } catch (error) {
      outcome = { ok: false, error };
    }
    this.inFlight = false;
    // The next one goes before this answer is shown, so `busy` tells the
    // listener that a newer answer is coming.
    if (this.hasPending) {
      const next = this.pending;
      this.hasPending = false;
      this.pending = undefined;
      this.run(next);
    }
    this.onAnswer(value, outcome);
  }
}
