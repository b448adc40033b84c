// The teaching page: a first view that explains and lets a person start or
// resume a session, or make a new world from a floorplan; then the robot
// live, taught by buttons, typed words or the microphone, and learning
// followed in charts. Talks only to teachbot's own REST API, live
// WebSocket and /listen. Each concern is a module of ./modules/; this file
// joins them.

import { api, whenUnreachable } from './modules/api.js';
import { drawWorldView } from './modules/canvas.js';
import { drawLearningCharts, drawQValues } from './modules/charts.js';
import { buildWordButtons, wireShortcuts } from './modules/controls.js';
import { describeEpisodeEnd, describeInterpretation, phraseFor } from './modules/describe.js';
import { rememberSession, showFirstView, showWorldChoices, storedToken } from './modules/first-view.js';
import { Microphone } from './modules/mic.js';
import { wireNewWorldView } from './modules/new-world.js';
import { LiveSocket, socketUrl } from './modules/socket.js';
import { BoundedTrail } from './modules/trail.js';

const $ = (id) => document.getElementById(id);

// Laser readings sent per step: every 6th of the scan, enough to draw.
const LASER_EVERY = 6;

// A bug in the page must not fail silently: the teacher sees it in a banner
// (and the browser tests read the banner in every browser, Firefox included,
// whose driver has no console log).
function reportPageError(message) {
  const banner = $('page-errors');
  if (!banner) return;
  const line = document.createElement('div');
  line.textContent = `Page error: ${message}. Reload the page; your session is kept on the server.`;
  banner.append(line);
  banner.hidden = false;
}
window.addEventListener('error', (event) => reportPageError(event.message || 'unknown error'));
window.addEventListener('unhandledrejection', (event) => {
  const reason = event.reason;
  reportPageError(reason && reason.message ? reason.message : String(reason));
});

const page = {
  server: null, // GET /api/server
  worlds: new Map(),
  session: null, // {id, token, world, language, voice}
  live: null,
  robot: null, // latest live step
  laser: [],
  trail: new BoundedTrail(),
  lastTrail: [],
  replay: null,
  episodes: [],
  vocabulary: null,
  batchLeft: 0,
};

const sessionApi = (method, suffix, body) =>
  api(method, `/api/sessions/${page.session.id}${suffix}`, { body, token: page.session.token });

function setConnection(kind, text) {
  const badge = $('connection');
  badge.className = `badge ${kind}`;
  badge.textContent = text;
}
whenUnreachable(() => setConnection('down', 'server unreachable'));

function showSetupError(message) {
  $('setup-error').textContent = message;
  $('setup-error').hidden = false;
}

// What was heard and done, newest first; a polite live region, so a screen
// reader says each line without interrupting.
function addHeard(text, className) {
  const item = document.createElement('li');
  item.textContent = text;
  if (className) item.className = className;
  const list = $('heard');
  list.prepend(item);
  while (list.children.length > 40) list.lastChild.remove();
}

// Episode starts and ends, said once to screen readers.
function announce(text) {
  $('announcer').textContent = text;
}

// ---------- session ----------

async function openSession(id, token) {
  page.session = { id, token };
  const status = await sessionApi('GET', '');
  Object.assign(page.session, { world: status.world, language: status.language, voice: status.voice });
  $('setup').hidden = true;
  $('resume').hidden = true;
  $('teach').hidden = false;
  $('session-label').textContent = `session ${id.slice(0, 8)} · ${status.world} · ${status.language}`;
  $('phase').textContent = status.phase;
  try {
    page.vocabulary = await api('GET', `/api/vocabularies/${status.language}`);
  } catch {
    page.vocabulary = null;
  }
  buildWordButtons({
    commands: $('command-buttons'),
    qualifiers: $('qualifier-buttons'),
    vocabulary: page.vocabulary,
    send: sendLive,
    sayForget,
  });
  showVoiceStatus();
  await refreshEpisodes();
  page.live = new LiveSocket({
    url: () => socketUrl(`/api/sessions/${page.session.id}/ws?token=${encodeURIComponent(page.session.token)}&laser_every=${LASER_EVERY}`),
    onMessage: onLiveMessage,
    onConnection: setConnection,
  });
  page.live.connect();
  draw();
}

async function resumeFromHash() {
  const match = location.hash.match(/session=([\w-]+)/);
  if (!match) return false;
  const id = match[1];
  // A link may carry the token once (from a program that made the session):
  // keep it in this browser and take it out of the address bar.
  const given = location.hash.match(/token=([\w-]+)/);
  if (given) {
    rememberSession(id, given[1]);
    history.replaceState(null, '', `#session=${id}`);
  }
  const token = storedToken(id);
  if (!token) {
    showSetupError('This browser has no token for that session; create a new one.');
    return false;
  }
  try {
    await openSession(id, token);
    return true;
  } catch (error) {
    showSetupError(`Cannot resume the session: ${error.message}`);
    return false;
  }
}

function sayForget() {
  const forget = phraseFor(page.vocabulary, 'forget');
  if (forget) sendLive({ type: 'transcript', text: forget });
}

function showVoiceStatus() {
  const voice = page.session.voice;
  $('mic').disabled = !voice;
  $('mic-toggle').disabled = !voice;
  $('voice-status').textContent = voice
    ? `Voice: ${voice} hears ${page.session.language}. Hold the button or the space bar while you speak.`
    : `No recognizer serves "${page.session.language}" on this server: type what you would say, or use the buttons.`;
}

function sendLive(message) {
  if (!page.live || !page.live.send(message)) addHeard('not connected: nothing sent', 'unknown');
}

function onLiveMessage(message) {
  switch (message.type) {
    case 'hello':
      $('phase').textContent = message.session.phase;
      break;
    case 'step':
      page.robot = message;
      if (message.laser && message.laser.length) page.laser = message.laser;
      page.trail.push([message.x_m, message.y_m]);
      $('robot-info').textContent =
        `episode ${message.episode} · step ${message.step_idx} · state ${message.state_id ?? '–'}${message.state_is_new ? ' (new)' : ''} · ` +
        message.components.map((c) => `${c.action} ${c.weight.toFixed(2)}`).join(' + ');
      scheduleDraw();
      scheduleQValues();
      break;
    case 'interpretation':
      addHeard(describeInterpretation(message), ['unknown', 'uncertain', 'forget'].includes(message.kind) ? message.kind : '');
      break;
    case 'episode_started':
      page.lastTrail = page.trail.points;
      page.trail = new BoundedTrail();
      page.replay = null;
      $('phase').textContent = message.mode;
      announce(`Episode ${message.number ?? ''} started: ${message.mode}.`);
      break;
    case 'episode_ended':
      $('phase').textContent = 'idle';
      upsertEpisode(message);
      announce(describeEpisodeEnd(message));
      continueBatch();
      break;
    case 'error':
      addHeard(`error: ${message.message}`, 'unknown');
      break;
    default:
      break;
  }
}

// ---------- episodes ----------

async function startEpisode(mode, speed) {
  try {
    // No max_steps: the server's default for the mode (a trace, at a
    // person's pace, gets the most).
    await sessionApi('POST', '/episodes', { mode, speed });
  } catch (error) {
    addHeard(`cannot start: ${error.message}`, 'unknown');
    page.batchLeft = 0;
  }
}

function continueBatch() {
  if (page.batchLeft > 0) {
    page.batchLeft -= 1;
    startEpisode('learn', Number($('speed').value));
  }
}

async function refreshEpisodes() {
  page.episodes = await sessionApi('GET', '/episodes');
  renderEpisodes();
  drawCharts();
}

function upsertEpisode(summary) {
  const index = page.episodes.findIndex((e) => e.number === summary.number);
  if (index >= 0) page.episodes[index] = summary;
  else page.episodes.push(summary);
  renderEpisodes();
  drawCharts();
}

function renderEpisodes() {
  const body = $('episode-table').tBodies[0];
  body.replaceChildren();
  for (const episode of [...page.episodes].reverse()) {
    const row = body.insertRow();
    // The number is a button, so the keyboard reaches the replay too.
    const show = document.createElement('button');
    show.type = 'button';
    show.className = 'replay';
    show.textContent = String(episode.number);
    show.setAttribute('aria-label', `replay episode ${episode.number}`);
    row.insertCell().append(show);
    for (const value of [episode.mode, episode.steps, (episode.sim_seconds / 60).toFixed(1), episode.total_reward.toFixed(0), episode.end_reason || episode.status]) {
      row.insertCell().textContent = value;
    }
    row.addEventListener('click', () => replayEpisode(episode.number, row));
  }
}

async function replayEpisode(number, row) {
  for (const other of row.parentElement.children) other.classList.remove('chosen');
  row.classList.add('chosen');
  try {
    const steps = await sessionApi('GET', `/episodes/${number}/steps`);
    page.replay = steps.map((s) => [s.x_m, s.y_m]);
  } catch (error) {
    addHeard(`cannot replay episode ${number}: ${error.message}`, 'unknown');
    return;
  }
  draw();
  // Says which episode the canvas replays (for people inspecting it, and tests).
  $('world-canvas').dataset.replay = String(number);
}

// ---------- Q-values of the current state ----------

// At most once a second, the Q-row of the state the robot is in: one
// state's answer, not the whole policy.
let qTimer = null;
function scheduleQValues() {
  if (qTimer || !page.robot || page.robot.state_id == null) return;
  qTimer = setTimeout(async () => {
    qTimer = null;
    const stateId = page.robot && page.robot.state_id;
    if (stateId == null) return;
    try {
      const state = await sessionApi('GET', `/states/${stateId}`);
      drawQValues($('chart-q'), state.q);
    } catch {
      // The next step asks again.
    }
  }, 1000);
}

// ---------- drawing ----------

let drawPending = false;
function scheduleDraw() {
  if (drawPending) return;
  drawPending = true;
  requestAnimationFrame(() => {
    drawPending = false;
    draw();
  });
}

function draw() {
  const world = page.session && page.worlds.get(page.session.world);
  if (!world) return;
  const canvas = $('world-canvas');
  drawWorldView(canvas, {
    world,
    robotShape: page.server.robot,
    robot: page.robot,
    laser: page.laser,
    laserEvery: LASER_EVERY,
    trail: page.trail.points,
    lastTrail: page.lastTrail,
    replay: page.replay,
  });
  canvas.dataset.trailPoints = String(page.trail.length);
}

function drawCharts() {
  drawLearningCharts({
    steps: $('chart-steps'),
    duration: $('chart-duration'),
    reward: $('chart-reward'),
    states: $('chart-states'),
  }, page.episodes);
}

// ---------- wiring ----------

const microphone = new Microphone({
  elements: { button: $('mic'), label: $('mic-label'), level: $('level'), partial: $('partial'), toggle: $('mic-toggle') },
  report: (text) => addHeard(text, 'unknown'),
  session: () => page.session,
});

function wire() {
  $('start-trace').addEventListener('click', () => startEpisode('trace', 1));
  $('start-learn').addEventListener('click', () => startEpisode('learn', Number($('speed').value)));
  $('start-batch').addEventListener('click', () => {
    page.batchLeft = Math.max(0, Number($('batch').value) - 1);
    startEpisode('learn', Number($('speed').value));
  });
  $('start-evaluate').addEventListener('click', () => startEpisode('evaluate', Number($('speed').value) || 1));
  $('stop').addEventListener('click', async () => {
    page.batchLeft = 0;
    try {
      await sessionApi('POST', '/episodes/current/stop');
    } catch (error) {
      addHeard(error.message, 'unknown');
    }
  });
  $('say-form').addEventListener('submit', (event) => {
    event.preventDefault();
    const text = $('say-text').value.trim();
    if (!text) return;
    sendLive({ type: 'transcript', text });
    $('say-text').value = '';
  });
  microphone.wire();
  wireShortcuts({
    active: () => page.session !== null,
    send: sendLive,
    vocabulary: () => page.vocabulary,
    sayForget,
    mic: microphone,
  });
  // A resume link of the first view changes only the hash: load anew.
  window.addEventListener('hashchange', () => location.reload());
}

async function main() {
  wire();
  let worlds;
  try {
    [page.server, worlds] = await Promise.all([api('GET', '/api/server'), api('GET', '/api/worlds')]);
  } catch (error) {
    setConnection('down', error.status ? 'server error' : 'server unreachable');
    showSetupError(`The page cannot start: ${error.message}`);
    return;
  }
  for (const world of worlds) page.worlds.set(world.name, world);
  setConnection('ok', 'server ready');
  if (await resumeFromHash()) return;
  await showFirstView({ server: page.server, worlds, onCreated: openSession, showError: showSetupError });
  wireNewWorld();
}

// The "new world" view takes the first view's place while it is open; a
// saved world is listed there and chosen, for "Start teaching".
function wireNewWorld() {
  let resumeWasHidden = true;
  wireNewWorldView({
    server: page.server,
    onOpen: () => {
      resumeWasHidden = $('resume').hidden;
      $('setup').hidden = true;
      $('resume').hidden = true;
    },
    onClose: () => {
      $('setup').hidden = false;
      $('resume').hidden = resumeWasHidden;
      $('new-world-open').focus();
    },
    onSaved: async (world) => {
      const worlds = await api('GET', '/api/worlds');
      page.worlds.clear();
      for (const each of worlds) page.worlds.set(each.name, each);
      showWorldChoices(worlds, page.server.robot, world.name);
    },
  });
}

main();
