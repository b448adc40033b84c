// The first view, for a person who has never read the paper: each task
// drawn small with one line on it (and a way to a new one from a
// floorplan, `new-world.js`), which languages have voice on this server,
// how teaching goes in three steps (in the chosen language's own words),
// the sessions this browser made, to resume, and the learner's parameters
// under "advanced".

import { api } from './api.js';
import { drawWorldPreview } from './canvas.js';
import { phraseFor } from './describe.js';

const $ = (id) => document.getElementById(id);

/** The sessions this browser holds a token for: `[{id, token}]`. */
export function storedSessions(storage = localStorage) {
  const sessions = [];
  for (let i = 0; i < storage.length; i += 1) {
    const key = storage.key(i);
    if (key && key.startsWith('teachbot.token.')) {
      sessions.push({ id: key.slice('teachbot.token.'.length), token: storage.getItem(key) });
    }
  }
  return sessions;
}

export function rememberSession(id, token) {
  localStorage.setItem(`teachbot.token.${id}`, token);
}

export function storedToken(id) {
  return localStorage.getItem(`teachbot.token.${id}`);
}

function forgetSession(id) {
  localStorage.removeItem(`teachbot.token.${id}`);
}

/**
 * The language a newcomer starts with: the browser's own if this server
 * hears it, else the first that has voice, else the first.
 */
export function preferredLanguage(languages, browserLanguages) {
  const voiced = languages.filter((l) => l.voice);
  for (const wanted of browserLanguages || []) {
    const code = String(wanted).toLowerCase().split('-')[0];
    const match = voiced.find((l) => l.code === code);
    if (match) return match.code;
  }
  if (voiced.length) return voiced[0].code;
  return languages.length ? languages[0].code : null;
}

/** A `<label class=className>` holding a radio button of group `name`. */
function radioChoice(className, name, value, checked) {
  const label = document.createElement('label');
  label.className = className;
  const input = document.createElement('input');
  input.type = 'radio';
  input.name = name;
  input.value = value;
  input.checked = checked;
  label.append(input);
  return label;
}

/** A `<span>` of `className` saying `text`. */
function span(className, text) {
  const element = document.createElement('span');
  if (className) element.className = className;
  element.textContent = text;
  return element;
}

/**
 * Lists `worlds` to choose from, each drawn small with its line; `chosen`
 * (a name) is selected, else the first.
 */
export function showWorldChoices(worlds, robotShape, chosen = null) {
  const container = $('world-choices');
  container.replaceChildren();
  const chosenIndex = Math.max(0, worlds.findIndex((world) => world.name === chosen));
  worlds.forEach((world, index) => {
    const label = radioChoice('world-choice', 'world', world.name, index === chosenIndex);
    const canvas = document.createElement('canvas');
    canvas.width = 220;
    canvas.height = 130;
    canvas.className = 'world-preview';
    canvas.dataset.world = world.name;
    // Drawn for the eye; the words beside it say the same for everyone.
    canvas.setAttribute('aria-hidden', 'true');
    label.append(
      span('world-name', world.name),
      canvas,
      span('world-line', world.description || 'Reach the green goal from the start.'),
    );
    container.append(label);
    drawWorldPreview(canvas, world, robotShape);
  });
}

function renderLanguageChoices(languages, chosen) {
  const container = $('language-choices');
  container.replaceChildren();
  for (const language of languages) {
    const label = radioChoice('language-choice', 'language', language.code, language.code === chosen);
    const voice = span(
      language.voice ? 'voice-tag has-voice' : 'voice-tag no-voice',
      language.voice ? `voice (${language.voice})` : 'no voice here: type or use buttons',
    );
    voice.dataset.language = language.code;
    label.append(span('', language.name), voice);
    container.append(label);
  }
}

function chosenValue(name) {
  const input = document.querySelector(`input[name="${name}"]:checked`);
  return input ? input.value : null;
}

const vocabularies = new Map();
async function vocabularyOf(language) {
  if (!vocabularies.has(language)) {
    vocabularies.set(language, api('GET', `/api/vocabularies/${language}`).catch(() => null));
  }
  return vocabularies.get(language);
}

/** Says, for the chosen language, whether it has voice, and its words in the steps. */
async function showLanguage(languages) {
  const code = chosenValue('language');
  const language = languages.find((l) => l.code === code);
  if (!language) return;
  $('language-voice').textContent = language.voice
    ? `${language.name}: speak to the robot; ${language.voice} hears you. Hold the microphone button (or the space bar) while you talk.`
    : `${language.name} has no speech recognizer on this server: you teach by typing the words or pressing the buttons. Pick a language marked "voice" to speak.`;
  const vocabulary = await vocabularyOf(code);
  if (chosenValue('language') !== code) return;
  const word = (meaning, fallback) => phraseFor(vocabulary, meaning) || fallback;
  $('how-commands').textContent = ['forward', 'left', 'right'].map((m) => word(m, m)).join('”, “');
  $('how-goal').textContent = word('goal', 'goal');
  $('how-good').textContent = word('good', 'good');
  $('how-bad').textContent = word('bad', 'bad');
}

function timeOf(rfc3339) {
  const date = new Date(rfc3339);
  return Number.isNaN(date.getTime()) ? rfc3339 : date.toLocaleString();
}

/** The sessions this browser made, newest first, each a link that resumes it. */
async function renderResumeList(languages) {
  const known = storedSessions();
  const section = $('resume');
  const list = $('resume-list');
  if (!known.length) {
    section.hidden = true;
    return;
  }
  const looked = await Promise.all(known.map(async (session) => {
    try {
      return { ...session, status: await api('GET', `/api/sessions/${session.id}`, { token: session.token }) };
    } catch (error) {
      return { ...session, error };
    }
  }));
  looked.sort((a, b) => String(b.status ? b.status.created_at : '').localeCompare(String(a.status ? a.status.created_at : '')));
  list.replaceChildren();
  for (const session of looked.slice(0, 12)) {
    const item = document.createElement('li');
    item.dataset.session = session.id;
    if (session.status) {
      const status = session.status;
      const languageName = (languages.find((l) => l.code === status.language) || { name: status.language }).name;
      const link = document.createElement('a');
      link.href = `#session=${session.id}`;
      link.className = 'resume-link';
      link.textContent = `${status.world} · ${languageName} · ${status.episodes} episode${status.episodes === 1 ? '' : 's'}, ${status.states} states`;
      const when = document.createElement('span');
      when.className = 'note';
      when.textContent = ` made ${timeOf(status.created_at)}`;
      item.append(link, when);
    } else {
      const gone = session.error && (session.error.status === 404 || session.error.status === 401);
      const text = document.createElement('span');
      text.textContent = gone
        ? `session ${session.id.slice(0, 8)} is no longer on this server`
        : `session ${session.id.slice(0, 8)}: ${session.error ? session.error.message : 'unknown'}`;
      item.append(text);
      if (gone) {
        const remove = document.createElement('button');
        remove.type = 'button';
        remove.textContent = 'remove';
        remove.setAttribute('aria-label', `remove session ${session.id.slice(0, 8)} from this list`);
        remove.addEventListener('click', () => {
          forgetSession(session.id);
          item.remove();
          if (!list.children.length) section.hidden = true;
        });
        item.append(' ', remove);
      }
    }
    list.append(item);
  }
  section.hidden = false;
}

/**
 * Shows the first view from what the server offers (`server` from
 * /api/server, `worlds` from /api/worlds); `onCreated(id, token)` opens a
 * session the form made.
 */
export async function showFirstView({ server, worlds, onCreated, showError }) {
  showWorldChoices(worlds, server.robot);
  const chosen = preferredLanguage(server.languages, navigator.languages || [navigator.language]);
  renderLanguageChoices(server.languages, chosen);
  $('language-choices').addEventListener('change', () => showLanguage(server.languages));
  $('admin-key-label').hidden = !server.admin_key_required;
  $('create-form').addEventListener('submit', async (event) => {
    event.preventDefault();
    $('setup-error').hidden = true;
    const params = { actions: $('actions').value };
    for (const key of ['alpha', 'epsilon']) {
      if ($(key).value !== '') params[key] = Number($(key).value);
    }
    // A server reachable beyond localhost may ask for its admin key.
    const adminKey = $('admin-key').value;
    try {
      const created = await api('POST', '/api/sessions', {
        body: { world: chosenValue('world'), language: chosenValue('language'), params },
        headers: adminKey ? { 'x-admin-key': adminKey } : {},
      });
      rememberSession(created.id, created.token);
      history.replaceState(null, '', `#session=${created.id}`);
      await onCreated(created.id, created.token);
    } catch (error) {
      showError(error.message);
    }
  });
  await showLanguage(server.languages);
  await renderResumeList(server.languages);
}
