// The teaching controls: command and qualifier buttons in the session's own
// words, the episode buttons, the typed-words form, and the keyboard
// shortcuts. Every control is a real button, reachable with Tab.

import { phraseFor } from './describe.js';

export const ACTIONS = ['forward', 'backward', 'left', 'right', 'stop'];
const ACTION_ARROWS = { forward: '↑', backward: '↓', left: '←', right: '→', stop: '■' };
const QUALIFIERS = ['excellent', 'good', 'bad', 'terrible', 'goal'];

/** Builds the command and qualifier buttons from the vocabulary. */
export function buildWordButtons({ commands, qualifiers, vocabulary, send, sayForget }) {
  commands.replaceChildren();
  for (const action of ACTIONS) {
    const word = phraseFor(vocabulary, action) || action;
    const button = document.createElement('button');
    button.type = 'button';
    button.textContent = `${ACTION_ARROWS[action]} ${word}`;
    button.dataset.action = action;
    button.addEventListener('click', () => send({ type: 'command', action }));
    commands.append(button);
  }
  qualifiers.replaceChildren();
  for (const meaning of QUALIFIERS) {
    const word = phraseFor(vocabulary, meaning);
    if (!word) continue;
    const button = document.createElement('button');
    button.type = 'button';
    button.textContent = word;
    button.dataset.qualifier = meaning;
    button.className = meaning === 'bad' || meaning === 'terrible' ? 'danger' : '';
    button.addEventListener('click', () => send({ type: 'qualifier', word }));
    qualifiers.append(button);
  }
  // "forget that" takes the last word back: sent as the words themselves,
  // as if typed, so it is interpreted like any utterance.
  const forget = phraseFor(vocabulary, 'forget');
  if (forget) {
    const button = document.createElement('button');
    button.type = 'button';
    button.textContent = `↶ ${forget}`;
    button.id = 'forget';
    button.title = 'take back the last command or qualifier (F)';
    button.addEventListener('click', sayForget);
    qualifiers.append(button);
  }
}

/** Whether a key pressed in `target` belongs to the control, not to a shortcut. */
function typedIntoControl(target) {
  return ['INPUT', 'SELECT', 'TEXTAREA'].includes(target.tagName) || target.isContentEditable;
}

/**
 * The keyboard shortcuts of the teaching view: arrows command, S stops, G
 * and B judge, F forgets, the space bar talks while held. `teach` gives
 * {active(), send(message), vocabulary(), sayForget(), mic}.
 */
export function wireShortcuts(teach) {
  document.addEventListener('keydown', (event) => {
    if (!teach.active() || typedIntoControl(event.target) || event.repeat) return;
    if (event.ctrlKey || event.metaKey || event.altKey) return;
    const keys = { ArrowUp: 'forward', ArrowDown: 'backward', ArrowLeft: 'left', ArrowRight: 'right', s: 'stop', S: 'stop' };
    if (keys[event.key]) {
      event.preventDefault();
      teach.send({ type: 'command', action: keys[event.key] });
      return;
    }
    const judged = { g: 'good', G: 'good', b: 'bad', B: 'bad' }[event.key];
    if (judged) {
      const word = phraseFor(teach.vocabulary(), judged);
      if (word) teach.send({ type: 'qualifier', word });
      return;
    }
    if (event.key === 'f' || event.key === 'F') {
      teach.sayForget();
      return;
    }
    // The space bar talks, unless it is pressing the focused button (the
    // mic button's own keys are handled by the microphone).
    if (event.key === ' ' && event.target.tagName !== 'BUTTON' && event.target.tagName !== 'SUMMARY') {
      event.preventDefault();
      teach.mic.press();
    }
  });
  document.addEventListener('keyup', (event) => {
    if (event.key === ' ' && teach.active() && !typedIntoControl(event.target) && event.target.tagName !== 'BUTTON') {
      teach.mic.release();
    }
  });
}
