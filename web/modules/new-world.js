// The "new world" view (issue 20): a person picks a floorplan PNG, gives
// its width in metres, sees the walls the server traces from it, places
// the start (a drag turns it) and the goal, sees the laser scan the robot
// would get at the start and whether the goal is reachable, and saves.
// The server does every check (`POST /api/worlds/preview`, then
// `POST /api/worlds`); the page only shows what it answers. The
// arithmetic is in the pure `placing.js`.

import { api } from './api.js';
import { drawFloorplanPlacing } from './canvas.js';
import { LatestOnly } from './latest-only.js';
import {
  canvasPointFromClient,
  describeNewWorld,
  floorplanSizeM,
  headingFromDragDeg,
  metresFromCanvas,
  normalizeDeg,
  nudged,
  previewBody,
} from './placing.js';

const $ = (id) => document.getElementById(id);

/** Canvas width, pixels; its height follows the floorplan's aspect within these. */
const CANVAS_WIDTH = 800;
const CANVAS_MIN_HEIGHT = 240;
const CANVAS_MAX_HEIGHT = 640;

/**
 * Wires the view: `server` from GET /api/server; `onSaved(world)` is
 * called with the stored world once saved (the first view then lists and
 * selects it); `onOpen()` / `onClose()` hide and show the first view.
 */
export function wireNewWorldView({ server, onSaved, onOpen, onClose }) {
  const view = {
    file: null, // {base64, widthPx, heightPx, image}
    sizeM: null,
    start: null, // [x, y, headingDeg]
    goal: null, // [x, y]
    answer: null, // the preview's answer to the current inputs
    shown: null, // the latest answer drawn (kept while a newer one is on its way)
    error: null,
    saving: false,
    projection: null,
    drag: null,
  };
  const canvas = $('nw-canvas');

  const adminHeaders = () => {
    const key = $('nw-admin-key').value;
    return key ? { 'x-admin-key': key } : {};
  };

  const currentBody = () =>
    view.file && view.sizeM
      ? previewBody({ pngBase64: view.file.base64, sizeM: view.sizeM, start: view.start, goal: view.goal, goalRadiusM: goalRadiusM() })
      : null;

  const previews = new LatestOnly(
    (body) => api('POST', '/api/worlds/preview', { body, headers: adminHeaders() }),
    (body, outcome) => {
      // An answer to inputs that changed since is drawn (it is close) but
      // does not make Save pressable: the answer to the latest will come.
      const current = JSON.stringify(body) === JSON.stringify(currentBody());
      if (outcome.ok) {
        view.shown = outcome.answer;
        view.answer = current && !previews.busy ? outcome.answer : null;
        view.error = null;
      } else if (current) {
        view.error = outcome.error.message;
        view.shown = null;
      }
      render();
    },
  );

  function goalRadiusM() {
    const radius = Number($('nw-goal-radius').value);
    return radius > 0 ? radius : 0.5;
  }

  function placing() {
    const chosen = document.querySelector('input[name=placing]:checked');
    return chosen ? chosen.value : 'start';
  }

  function choosePlacing(value) {
    const input = document.querySelector(`input[name=placing][value=${value}]`);
    if (input) input.checked = true;
  }

  /** Something the preview depends on changed: ask again (the latest only). */
  function changed() {
    view.answer = null;
    showPositions();
    const body = currentBody();
    if (body) previews.request(body);
    render();
  }

  function showPositions() {
    const put = (id, value) => {
      const input = $(id);
      // Not while the person is typing into it.
      if (document.activeElement !== input) input.value = value == null ? '' : String(value);
    };
    put('nw-start-x', view.start && view.start[0]);
    put('nw-start-y', view.start && view.start[1]);
    put('nw-start-heading', view.start ? view.start[2] : 0);
    put('nw-goal-x', view.goal && view.goal[0]);
    put('nw-goal-y', view.goal && view.goal[1]);
  }

  function fitCanvas() {
    const [w, h] = view.sizeM;
    const height = Math.round((CANVAS_WIDTH * (h + 1)) / (w + 1));
    canvas.width = CANVAS_WIDTH;
    canvas.height = Math.min(CANVAS_MAX_HEIGHT, Math.max(CANVAS_MIN_HEIGHT, height));
  }

  function render() {
    const said = describeNewWorld({
      hasFile: view.file !== null,
      sizeM: view.sizeM,
      start: view.start,
      goal: view.goal,
      name: $('nw-name').value,
      error: view.error,
      answer: view.answer,
      saving: view.saving,
    });
    const status = $('nw-status');
    if (status.textContent !== said.text) status.textContent = said.text;
    if (said.problem) status.dataset.problem = said.problem;
    else delete status.dataset.problem;
    status.classList.toggle('error', Boolean(said.problem || view.error));
    $('nw-save').disabled = !said.ready;
    draw();
  }

  function draw() {
    const ctx = canvas.getContext('2d');
    if (!view.sizeM) {
      ctx.clearRect(0, 0, canvas.width, canvas.height);
      view.projection = null;
      return;
    }
    const shown = view.shown || {};
    view.projection = drawFloorplanPlacing(canvas, {
      sizeM: view.sizeM,
      image: view.file && view.file.image,
      walls: shown.walls,
      robotShape: server.robot,
      start: view.start,
      goal: view.goal,
      goalRadiusM: goalRadiusM(),
      laser: view.start ? shown.laser : null,
      route: view.goal ? shown.route : null,
    });
    // Where metres land on the canvas, and what is drawn: for people
    // inspecting the page, and for its browser tests.
    const p = view.projection;
    canvas.dataset.pxPerM = String(p.scale);
    canvas.dataset.originPx = `${p.px(0)},${p.py(0)}`;
    canvas.dataset.walls = String((shown.walls || []).length);
    canvas.dataset.laserRays = String(view.start && shown.laser ? shown.laser.ranges_m.length : 0);
    canvas.dataset.routePoints = String(view.goal && shown.route ? shown.route.length : 0);
  }

  async function readFile(file) {
    view.file = null;
    view.sizeM = null;
    view.shown = null;
    view.answer = null;
    view.error = null;
    view.start = null;
    view.goal = null;
    choosePlacing('start');
    if (!file) {
      changed();
      return;
    }
    try {
      const [base64, image] = await Promise.all([base64Of(file), createImageBitmap(file)]);
      view.file = { base64, widthPx: image.width, heightPx: image.height, image };
    } catch {
      view.file = { base64: '', widthPx: 0, heightPx: 0, image: null };
      view.error = `${file.name} is not an image this browser can read; pick a PNG.`;
    }
    widthChanged();
  }

  function widthChanged() {
    const widthM = Number($('nw-width').value);
    const size = view.file ? floorplanSizeM(widthM, view.file.widthPx, view.file.heightPx) : null;
    view.sizeM = size;
    $('nw-height').textContent = size
      ? `The height follows the image’s ${view.file.widthPx} × ${view.file.heightPx} pixels: ${size[1].toFixed(2)} m.`
      : 'The height follows the image.';
    if (size) fitCanvas();
    if (view.file && !view.file.base64) {
      render();
      return;
    }
    if (size) view.error = null;
    changed();
  }

  // ---------- the map: pointer and keys ----------

  function metresAt(event) {
    if (!view.projection) return null;
    const [cx, cy] = canvasPointFromClient(event.clientX, event.clientY, canvas.getBoundingClientRect(), canvas.width, canvas.height);
    return metresFromCanvas(view.projection, cx, cy);
  }

  canvas.addEventListener('pointerdown', (event) => {
    const point = metresAt(event);
    if (!point || event.button !== 0) return;
    event.preventDefault();
    canvas.focus();
    if (placing() === 'start') {
      view.start = [point[0], point[1], view.start ? view.start[2] : 0];
      view.drag = { pointerId: event.pointerId, from: point };
      canvas.setPointerCapture(event.pointerId);
    } else {
      view.goal = point;
    }
    changed();
  });
  canvas.addEventListener('pointermove', (event) => {
    if (!view.drag || event.pointerId !== view.drag.pointerId) return;
    const point = metresAt(event);
    if (!point) return;
    const heading = headingFromDragDeg(view.drag.from, point, view.start[2]);
    if (heading !== view.start[2]) {
      view.start = [view.start[0], view.start[1], heading];
      changed();
    }
  });
  const endDrag = (event) => {
    if (!view.drag || event.pointerId !== view.drag.pointerId) return;
    view.drag = null;
    // The start is placed: the goal is next, unless it is placed already.
    if (!view.goal) choosePlacing('goal');
  };
  canvas.addEventListener('pointerup', endDrag);
  canvas.addEventListener('pointercancel', endDrag);

  canvas.addEventListener('keydown', (event) => {
    if (!view.sizeM || event.ctrlKey || event.metaKey || event.altKey) return;
    const which = placing();
    if (which === 'start' && (event.key === '[' || event.key === ']')) {
      const start = view.start || [0, 0, 0];
      view.start = [start[0], start[1], normalizeDeg(start[2] + (event.key === '[' ? 15 : -15))];
      event.preventDefault();
      changed();
      return;
    }
    const point = which === 'start' ? view.start || [0, 0, 0] : view.goal || [0, 0];
    const moved = nudged(point, event.key, event.shiftKey);
    if (!moved) return;
    event.preventDefault();
    if (which === 'start') view.start = moved;
    else view.goal = moved;
    changed();
  });

  // ---------- the fields ----------

  $('nw-file').addEventListener('change', () => readFile($('nw-file').files[0] || null));
  $('nw-width').addEventListener('input', widthChanged);
  $('nw-goal-radius').addEventListener('input', changed);
  $('nw-name').addEventListener('input', render);
  const numberOf = (id) => {
    const text = $(id).value;
    return text === '' || !Number.isFinite(Number(text)) ? null : Number(text);
  };
  for (const id of ['nw-start-x', 'nw-start-y', 'nw-start-heading']) {
    $(id).addEventListener('input', () => {
      const [x, y] = [numberOf('nw-start-x'), numberOf('nw-start-y')];
      view.start = x === null || y === null ? null : [x, y, numberOf('nw-start-heading') ?? 0];
      changed();
    });
  }
  for (const id of ['nw-goal-x', 'nw-goal-y']) {
    $(id).addEventListener('input', () => {
      const [x, y] = [numberOf('nw-goal-x'), numberOf('nw-goal-y')];
      view.goal = x === null || y === null ? null : [x, y];
      changed();
    });
  }

  $('new-world-open').addEventListener('click', () => {
    onOpen();
    $('nw-admin-key-label').hidden = !server.admin_key_required;
    if (!$('nw-admin-key').value) $('nw-admin-key').value = $('admin-key').value;
    $('new-world').hidden = false;
    $('nw-error').hidden = true;
    render();
    $('new-world-title').focus();
  });
  $('nw-back').addEventListener('click', () => {
    $('new-world').hidden = true;
    onClose();
  });

  $('new-world-form').addEventListener('submit', async (event) => {
    event.preventDefault();
    if ($('nw-save').disabled) return;
    const body = {
      ...currentBody(),
      name: $('nw-name').value,
    };
    const description = $('nw-description').value.trim();
    if (description) body.description = description;
    $('nw-error').hidden = true;
    view.saving = true;
    render();
    try {
      const world = await api('POST', '/api/worlds', { body, headers: adminHeaders() });
      // The key the person typed here serves "Start teaching" too.
      if ($('nw-admin-key').value) $('admin-key').value = $('nw-admin-key').value;
      await onSaved(world);
      $('new-world').hidden = true;
      onClose();
    } catch (error) {
      $('nw-error').textContent = `The world was not saved: ${error.message}`;
      $('nw-error').hidden = false;
    } finally {
      view.saving = false;
      render();
    }
  });
}

/** The file's bytes as base64 (without the data URL's head). */
function base64Of(file) {
  return new Promise((resolve, reject) => {
    const reader = new FileReader();
    reader.addEventListener('load', () => {
      const url = String(reader.result);
      resolve(url.slice(url.indexOf(',') + 1));
    });
    reader.addEventListener('error', () => reject(reader.error));
    reader.readAsDataURL(file);
  });
}
