// The teaching page: create or resume a session, watch the robot live, teach
// it by buttons, typed words or the microphone, and follow learning in charts.
// Talks only to teachbot's own REST API, live WebSocket and /listen.

const $ = (id) => document.getElementById(id);
const ACTIONS = ['forward', 'backward', 'left', 'right', 'stop'];
const ACTION_ARROWS = { forward: '↑', backward: '↓', left: '←', right: '→', stop: '■' };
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
  worlds: new Map(),
  session: null, // {id, token, world, language, voice}
  status: null,
  live: null,
  reconnectDelayMs: 500,
  robot: null, // latest live step
  laser: [],
  trail: [],
  lastTrail: [],
  replay: null,
  episodes: [],
  vocabulary: null,
  batchLeft: 0,
  qValues: null,
};

// ---------- REST ----------

async function api(method, path, body, token, extraHeaders = {}) {
  const headers = { ...extraHeaders };
  if (body !== undefined) headers['content-type'] = 'application/json';
  if (token) headers.authorization = `Bearer ${token}`;
  let response;
  try {
    response = await fetch(path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  } catch (error) {
    setConnection('down', 'server unreachable');
    throw new Error('the server is unreachable');
  }
  const text = await response.text();
  const json = text ? JSON.parse(text) : null;
  if (!response.ok) {
    const message = json && json.error ? json.error.message : `HTTP ${response.status}`;
    throw new Error(message);
  }
  return json;
}

const sessionApi = (method, suffix, body) =>
  api(method, `/api/sessions/${page.session.id}${suffix}`, body, page.session.token);

// ---------- session set-up and resume ----------

function storedToken(id) {
  return localStorage.getItem(`teachbot.token.${id}`);
}

async function loadWorlds() {
  const worlds = await api('GET', '/api/worlds');
  const select = $('world');
  select.innerHTML = '';
  for (const world of worlds) {
    page.worlds.set(world.name, world);
    select.add(new Option(world.name, world.name));
  }
}

async function createSession(event) {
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
      world: $('world').value,
      language: $('language').value,
      params,
    }, undefined, adminKey ? { 'x-admin-key': adminKey } : {});
    localStorage.setItem(`teachbot.token.${created.id}`, created.token);
    location.hash = `session=${created.id}`;
    await openSession(created.id, created.token);
  } catch (error) {
    showSetupError(error.message);
  }
}

function showSetupError(message) {
  $('setup-error').textContent = message;
  $('setup-error').hidden = false;
}

async function openSession(id, token) {
  page.session = { id, token };
  const status = await sessionApi('GET', '');
  page.session.world = status.world;
  page.session.language = status.language;
  page.session.voice = status.voice;
  page.status = status;
  $('setup').hidden = true;
  $('teach').hidden = false;
  $('session-label').textContent = `session ${id.slice(0, 8)} · ${status.world} · ${status.language}`;
  await loadVocabulary(status.language);
  showVoiceStatus();
  await refreshEpisodes();
  connectLive();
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
    localStorage.setItem(`teachbot.token.${id}`, given[1]);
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

// ---------- vocabulary and buttons ----------

async function loadVocabulary(language) {
  try {
    page.vocabulary = await api('GET', `/api/vocabularies/${language}`);
  } catch {
    page.vocabulary = null;
  }
  const commands = $('command-buttons');
  commands.innerHTML = '';
  for (const action of ACTIONS) {
    const word = phraseFor(action) || action;
    const button = document.createElement('button');
    button.textContent = `${ACTION_ARROWS[action]} ${word}`;
    button.dataset.action = action;
    button.addEventListener('click', () => sendLive({ type: 'command', action }));
    commands.append(button);
  }
  const qualifiers = $('qualifier-buttons');
  qualifiers.innerHTML = '';
  for (const meaning of ['excellent', 'good', 'bad', 'terrible', 'goal']) {
    const word = phraseFor(meaning);
    if (!word) continue;
    const button = document.createElement('button');
    button.textContent = word;
    button.dataset.qualifier = meaning;
    button.className = meaning === 'bad' || meaning === 'terrible' ? 'danger' : '';
    button.addEventListener('click', () => sendLive({ type: 'qualifier', word }));
    qualifiers.append(button);
  }
  // "forget that" takes the last word back: sent as the words themselves,
  // as if typed, so it is interpreted like any utterance.
  const forget = phraseFor('forget');
  if (forget) {
    const button = document.createElement('button');
    button.textContent = `↶ ${forget}`;
    button.id = 'forget';
    button.title = 'take back the last command or qualifier (F)';
    button.addEventListener('click', sayForget);
    qualifiers.append(button);
  }
}

function sayForget() {
  const forget = phraseFor('forget');
  if (forget) sendLive({ type: 'transcript', text: forget });
}

function phraseFor(meaning) {
  if (!page.vocabulary) return null;
  const entry = page.vocabulary.entries.find((e) => e.meaning === meaning);
  return entry ? entry.phrases[0] : null;
}

function showVoiceStatus() {
  const voice = page.session.voice;
  $('mic').disabled = !voice;
  $('mic-toggle').disabled = !voice;
  $('voice-status').textContent = voice
    ? `Voice: ${voice} hears ${page.session.language}. Hold the button or the space bar while you speak.`
    : `No recognizer serves "${page.session.language}" on this server: type what you would say, or use the buttons.`;
}

// ---------- live socket ----------

function setConnection(kind, text) {
  const badge = $('connection');
  badge.className = `badge ${kind}`;
  badge.textContent = text;
}

function connectLive() {
  const scheme = location.protocol === 'https:' ? 'wss' : 'ws';
  const url = `${scheme}://${location.host}/api/sessions/${page.session.id}/ws?token=${encodeURIComponent(page.session.token)}&laser_every=${LASER_EVERY}`;
  const socket = new WebSocket(url);
  page.live = socket;
  setConnection('', 'connecting');
  socket.addEventListener('open', () => {
    page.reconnectDelayMs = 500;
    setConnection('ok', 'connected');
  });
  socket.addEventListener('message', (event) => onLiveMessage(JSON.parse(event.data)));
  socket.addEventListener('close', () => {
    if (page.live !== socket) return;
    setConnection('down', 'disconnected: reconnecting');
    setTimeout(connectLive, page.reconnectDelayMs);
    page.reconnectDelayMs = Math.min(page.reconnectDelayMs * 2, 8000);
  });
}

function sendLive(message) {
  if (page.live && page.live.readyState === WebSocket.OPEN) {
    page.live.send(JSON.stringify(message));
  } else {
    addHeard('not connected: nothing sent', 'unknown');
  }
}

function onLiveMessage(message) {
  switch (message.type) {
    case 'hello':
      page.status = message.session;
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
      scheduleQValues(message.state_id);
      break;
    case 'interpretation':
      addHeard(describeInterpretation(message), ['unknown', 'uncertain', 'forget'].includes(message.kind) ? message.kind : '');
      break;
    case 'episode_started':
      page.lastTrail = page.trail;
      page.trail = [];
      page.replay = null;
      $('phase').textContent = message.mode;
      break;
    case 'episode_ended':
      $('phase').textContent = 'idle';
      upsertEpisode(message);
      continueBatch();
      break;
    case 'error':
      addHeard(`error: ${message.message}`, 'unknown');
      break;
    default:
      break;
  }
}

function describeInterpretation(i) {
  // Words of interest heard too faintly are not applied: say what was
  // guessed and ask again, rather than act on a mishearing.
  if (i.kind === 'uncertain') {
    const guess = i.guess || {};
    const meant = guess.action || guess.qualifier || (guess.kind === 'forget' ? 'forget' : i.words.join(' '));
    return `heard “${meant}”? not applied, say it again`;
  }
  // "forget that" undoes the last word; with nothing to undo (and no
  // command after it) nothing happens, and the list says so.
  if (i.kind === 'forget') {
    const did = i.action ? `forget, then ${i.action}` : 'forget the last word';
    const nothing = i.action ? ' (not applied)' : ' (nothing to forget)';
    return `“${i.text}” → ${did}${i.applied ? '' : nothing}`;
  }
  const what = [];
  if (i.qualifier) what.push(`${i.qualifier}${i.reward != null ? ` ${i.reward > 0 ? '+' : ''}${i.reward}` : ''}`);
  if (i.action) what.push(i.action);
  const did = what.length ? what.join(', ') : 'not understood';
  return `“${i.text}” → ${did}${i.applied ? '' : ' (not applied)'}`;
}

function addHeard(text, className) {
  const item = document.createElement('li');
  item.textContent = text;
  if (className) item.className = className;
  const list = $('heard');
  list.prepend(item);
  while (list.children.length > 40) list.lastChild.remove();
}

// ---------- episodes ----------

async function startEpisode(mode, speed) {
  try {
    await sessionApi('POST', '/episodes', { mode, speed, max_steps: mode === 'trace' ? 4000 : 2400 });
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
  body.innerHTML = '';
  for (const episode of [...page.episodes].reverse()) {
    const row = body.insertRow();
    for (const value of [episode.number, episode.mode, episode.steps, (episode.sim_seconds / 60).toFixed(1), episode.total_reward.toFixed(0), episode.end_reason || episode.status]) {
      row.insertCell().textContent = value;
    }
    row.addEventListener('click', () => replayEpisode(episode.number, row));
  }
}

async function replayEpisode(number, row) {
  for (const other of row.parentElement.children) other.classList.remove('chosen');
  row.classList.add('chosen');
  const steps = await sessionApi('GET', `/episodes/${number}/steps`);
  page.replay = steps.map((s) => [s.x_m, s.y_m]);
  draw();
  // Says which episode the canvas replays (for people inspecting it, and tests).
  $('world-canvas').dataset.replay = String(number);
}

// ---------- Q-values of the current state ----------

let qTimer = null;
function scheduleQValues(stateId) {
  if (stateId == null || qTimer) return;
  qTimer = setTimeout(async () => {
    qTimer = null;
    try {
      const policy = await sessionApi('GET', '/policy');
      const state = policy.states.find((s) => s.id === (page.robot && page.robot.state_id));
      page.qValues = state ? state.q : null;
      drawQValues();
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

function worldBounds(world) {
  let [minX, minY, maxX, maxY] = [Infinity, Infinity, -Infinity, -Infinity];
  for (const [x1, y1, x2, y2] of world.walls) {
    minX = Math.min(minX, x1, x2); maxX = Math.max(maxX, x1, x2);
    minY = Math.min(minY, y1, y2); maxY = Math.max(maxY, y1, y2);
  }
  return { minX: minX - 0.5, minY: minY - 0.5, maxX: maxX + 0.5, maxY: maxY + 0.5 };
}

function draw() {
  const canvas = $('world-canvas');
  const world = page.session && page.worlds.get(page.session.world);
  if (!world) return;
  const ctx = canvas.getContext('2d');
  const b = worldBounds(world);
  const scale = Math.min(canvas.width / (b.maxX - b.minX), canvas.height / (b.maxY - b.minY));
  const px = (x) => (x - b.minX) * scale;
  const py = (y) => canvas.height - (y - b.minY) * scale;
  ctx.clearRect(0, 0, canvas.width, canvas.height);

  ctx.fillStyle = 'rgba(46,125,50,0.18)';
  ctx.beginPath();
  ctx.arc(px(world.goal_center[0]), py(world.goal_center[1]), world.goal_radius_m * scale, 0, 2 * Math.PI);
  ctx.fill();

  ctx.strokeStyle = '#222';
  ctx.lineWidth = 3;
  ctx.beginPath();
  for (const [x1, y1, x2, y2] of world.walls) {
    ctx.moveTo(px(x1), py(y1));
    ctx.lineTo(px(x2), py(y2));
  }
  ctx.stroke();

  const path = (points, style) => {
    if (!points || points.length < 2) return;
    ctx.strokeStyle = style;
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.moveTo(px(points[0][0]), py(points[0][1]));
    for (const [x, y] of points) ctx.lineTo(px(x), py(y));
    ctx.stroke();
  };
  path(page.lastTrail, 'rgba(120,120,160,0.45)');
  path(page.trail, 'rgba(21,101,192,0.8)');
  path(page.replay, 'rgba(230,81,0,0.9)');

  const robot = page.robot;
  const pose = robot ? [robot.x_m, robot.y_m, robot.heading_rad] : [world.start[0], world.start[1], (world.start[2] * Math.PI) / 180];
  const [x, y, heading] = pose;
  if (robot && page.laser.length) {
    ctx.strokeStyle = 'rgba(229,57,53,0.25)';
    ctx.lineWidth = 1;
    ctx.beginPath();
    const n = 180;
    page.laser.forEach((range, i) => {
      const beam = i * LASER_EVERY;
      const angle = heading - Math.PI / 2 + ((beam + 0.5) * Math.PI) / n;
      ctx.moveTo(px(x), py(y));
      ctx.lineTo(px(x + range * Math.cos(angle)), py(y + range * Math.sin(angle)));
    });
    ctx.stroke();
  }

  ctx.save();
  ctx.translate(px(x), py(y));
  ctx.rotate(-heading);
  ctx.fillStyle = '#1565c0';
  ctx.fillRect(-0.22 * scale, -0.19 * scale, 0.44 * scale, 0.38 * scale);
  ctx.fillStyle = '#fff';
  ctx.beginPath();
  ctx.moveTo(0.2 * scale, 0);
  ctx.lineTo(0.05 * scale, -0.1 * scale);
  ctx.lineTo(0.05 * scale, 0.1 * scale);
  ctx.fill();
  if (robot) {
    const arrowAngle = { forward: 0, backward: Math.PI, left: Math.PI / 2, right: -Math.PI / 2 };
    for (const component of robot.components) {
      const a = arrowAngle[component.action];
      const length = (0.3 + 0.6 * component.weight) * scale;
      ctx.strokeStyle = '#ef6c00';
      ctx.lineWidth = 2 + 3 * component.weight;
      ctx.beginPath();
      ctx.moveTo(0, 0);
      ctx.lineTo(length * Math.cos(a), -length * Math.sin(a));
      ctx.stroke();
    }
  }
  ctx.restore();
  if (robot && robot.state_id != null) {
    ctx.fillStyle = '#333';
    ctx.font = '13px system-ui';
    ctx.fillText(`state ${robot.state_id}`, px(x) + 12, py(y) - 12);
  }
}

function drawSeries(canvasId, title, values, color, digits = 0) {
  const canvas = $(canvasId);
  const ctx = canvas.getContext('2d');
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  ctx.fillStyle = '#333';
  ctx.font = '12px system-ui';
  ctx.fillText(title, 6, 14);
  if (!values.length) return;
  const min = Math.min(0, ...values);
  const max = Math.max(1, ...values);
  const left = 36, top = 22, width = canvas.width - left - 8, height = canvas.height - top - 18;
  ctx.fillStyle = '#889';
  ctx.fillText(max.toFixed(digits), 2, top + 8);
  ctx.fillText(min.toFixed(digits), 2, top + height);
  ctx.strokeStyle = color;
  ctx.lineWidth = 2;
  ctx.beginPath();
  values.forEach((v, i) => {
    const cx = left + (values.length === 1 ? width / 2 : (i * width) / (values.length - 1));
    const cy = top + height - ((v - min) / (max - min)) * height;
    if (i === 0) ctx.moveTo(cx, cy); else ctx.lineTo(cx, cy);
  });
  ctx.stroke();
  ctx.fillStyle = '#889';
  ctx.fillText(`episode 1 … ${values.length}`, left, canvas.height - 3);
}

function drawCharts() {
  const ended = page.episodes.filter((e) => e.status !== 'running');
  drawSeries('chart-steps', 'steps per episode', ended.map((e) => e.steps), '#1565c0');
  // The paper's Figure 3 plots each episode's duration in minutes.
  drawSeries('chart-duration', 'duration per episode, simulated minutes (Figure 3)', ended.map((e) => e.sim_seconds / 60), '#00838f', 1);
  drawSeries('chart-reward', 'total reward', ended.map((e) => e.total_reward), '#2e7d32');
  let states = 0;
  drawSeries('chart-states', 'states created (cumulative)', ended.map((e) => (states += e.states_created)), '#6a1b9a');
}

function drawQValues() {
  const canvas = $('chart-q');
  const ctx = canvas.getContext('2d');
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  if (!page.qValues) return;
  const entries = ['forward', 'backward', 'left', 'right'].map((a) => [a, page.qValues[a]]);
  const extent = Math.max(1, ...entries.map(([, q]) => Math.abs(q)));
  const zero = canvas.width / 2;
  entries.forEach(([action, q], i) => {
    const y = 8 + i * 27;
    const w = (q / extent) * (canvas.width / 2 - 70);
    ctx.fillStyle = q >= 0 ? '#66bb6a' : '#ef5350';
    ctx.fillRect(w >= 0 ? zero : zero + w, y, Math.abs(w), 18);
    ctx.fillStyle = '#333';
    ctx.font = '12px system-ui';
    ctx.fillText(`${action} ${q.toFixed(1)}`, 4, y + 13);
  });
}

// ---------- microphone ----------

const mic = { context: null, stream: null, node: null, socket: null, talking: false, wantsToTalk: false };

async function ensureMic() {
  if (mic.context) return;
  mic.stream = await navigator.mediaDevices.getUserMedia({ audio: { channelCount: 1, echoCancellation: true, noiseSuppression: true } });
  mic.context = new AudioContext();
  await mic.context.audioWorklet.addModule('/mic-worklet.js');
  const source = mic.context.createMediaStreamSource(mic.stream);
  mic.node = new AudioWorkletNode(mic.context, 'mic-downsampler');
  mic.node.port.onmessage = (event) => {
    $('level').value = event.data.level;
    if (mic.talking && mic.socket && mic.socket.readyState === WebSocket.OPEN) mic.socket.send(event.data.pcm);
  };
  source.connect(mic.node);
}

// With "keep listening" the person may be talking to someone else, so the
// server asks for more confidence than with the button held.
function listenMode() {
  return $('mic-toggle').checked ? 'continuous' : 'push_to_talk';
}

function openListen() {
  return new Promise((resolve, reject) => {
    const scheme = location.protocol === 'https:' ? 'wss' : 'ws';
    const socket = new WebSocket(`${scheme}://${location.host}/api/sessions/${page.session.id}/listen?token=${encodeURIComponent(page.session.token)}`);
    socket.binaryType = 'arraybuffer';
    socket.addEventListener('open', () => {
      socket.send(JSON.stringify({ config: { sample_rate: 16000, listen_mode: listenMode() } }));
      resolve(socket);
    });
    socket.addEventListener('error', () => reject(new Error('cannot open the audio stream')));
    socket.addEventListener('message', (event) => onListenMessage(JSON.parse(event.data)));
    socket.addEventListener('close', () => {
      delete $('mic').dataset.finishing;
      if (mic.socket === socket) mic.socket = null;
    });
  });
}

function onListenMessage(message) {
  if (message.partial !== undefined) {
    $('partial').textContent = message.partial;
  } else if (message.text !== undefined) {
    $('partial').textContent = '';
    // The answer to the release's reset is the utterance's last result.
    delete $('mic').dataset.finishing;
  } else if (message.error) {
    addHeard(`audio: ${message.error.message}`, 'unknown');
  }
}

async function startTalking() {
  if (mic.talking || !page.session || !page.session.voice) return;
  // A quick press can be released before the microphone is open: remember
  // the wish, so the release still counts once the awaits are over.
  mic.wantsToTalk = true;
  try {
    await ensureMic();
    if (mic.context.state === 'suspended') await mic.context.resume();
    if (!mic.socket) mic.socket = await openListen();
  } catch (error) {
    mic.wantsToTalk = false;
    addHeard(`microphone: ${error.message}`, 'unknown');
    return;
  }
  if (!mic.wantsToTalk) return;
  mic.talking = true;
  $('mic').classList.add('on');
  $('mic-label').textContent = 'listening…';
}

function stopTalking() {
  mic.wantsToTalk = false;
  if (!mic.talking) return;
  mic.talking = false;
  $('mic').classList.remove('on');
  $('mic-label').textContent = 'hold to talk';
  // Push-to-talk released: end the utterance, keep the stream for the next.
  // Until its last result is back, words of it may still act on the robot.
  if (mic.socket && mic.socket.readyState === WebSocket.OPEN) {
    $('mic').dataset.finishing = 'true';
    mic.socket.send(JSON.stringify({ reset: 1 }));
  }
}

// ---------- wiring ----------

function wire() {
  $('create-form').addEventListener('submit', createSession);
  $('start-trace').addEventListener('click', () => startEpisode('trace', 1));
  $('start-learn').addEventListener('click', () => startEpisode('learn', Number($('speed').value)));
  $('start-batch').addEventListener('click', () => {
    page.batchLeft = Math.max(0, Number($('batch').value) - 1);
    startEpisode('learn', Number($('speed').value));
  });
  $('start-evaluate').addEventListener('click', () => startEpisode('evaluate', Number($('speed').value) || 1));
  $('stop').addEventListener('click', async () => {
    page.batchLeft = 0;
    try { await sessionApi('POST', '/episodes/current/stop'); } catch (error) { addHeard(error.message, 'unknown'); }
  });
  $('say-form').addEventListener('submit', (event) => {
    event.preventDefault();
    const text = $('say-text').value.trim();
    if (!text) return;
    sendLive({ type: 'transcript', text });
    $('say-text').value = '';
  });
  const micButton = $('mic');
  micButton.addEventListener('pointerdown', (event) => {
    // Captured, so a finger that drifts off the button while talking still
    // releases on this button.
    if (micButton.setPointerCapture) micButton.setPointerCapture(event.pointerId);
    if ($('mic-toggle').checked) { mic.talking ? stopTalking() : startTalking(); } else startTalking();
  });
  micButton.addEventListener('contextmenu', (event) => event.preventDefault());
  // The open stream learns the new mode at once (a config keeps the stream).
  $('mic-toggle').addEventListener('change', () => {
    if (mic.socket && mic.socket.readyState === WebSocket.OPEN) {
      mic.socket.send(JSON.stringify({ config: { sample_rate: 16000, listen_mode: listenMode() } }));
    }
  });
  micButton.addEventListener('pointerup', () => { if (!$('mic-toggle').checked) stopTalking(); });
  micButton.addEventListener('pointerleave', () => { if (!$('mic-toggle').checked) stopTalking(); });
  document.addEventListener('keydown', (event) => {
    if (!page.session || event.target.tagName === 'INPUT' || event.repeat) return;
    const keys = { ArrowUp: 'forward', ArrowDown: 'backward', ArrowLeft: 'left', ArrowRight: 'right', s: 'stop' };
    if (keys[event.key]) { event.preventDefault(); sendLive({ type: 'command', action: keys[event.key] }); }
    if (event.key === 'g' && phraseFor('good')) sendLive({ type: 'qualifier', word: phraseFor('good') });
    if (event.key === 'b' && phraseFor('bad')) sendLive({ type: 'qualifier', word: phraseFor('bad') });
    if (event.key === 'f' || event.key === 'F') sayForget();
    if (event.key === ' ') { event.preventDefault(); startTalking(); }
  });
  document.addEventListener('keyup', (event) => {
    if (event.key === ' ' && !$('mic-toggle').checked) stopTalking();
  });
}

async function main() {
  wire();
  try {
    await loadWorlds();
    const health = await api('GET', '/healthz');
    $('admin-key-label').hidden = !health.admin_key_required;
    setConnection('ok', 'server ready');
  } catch (error) {
    showSetupError(`The server is unreachable: ${error.message}`);
    return;
  }
  await resumeFromHash();
}

main();
