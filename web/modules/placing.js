// The arithmetic of the "new world" view, apart from any page: the size a
// floorplan covers, where a click lands in metres, the heading a drag
// gives, the request a preview sends, and the words the view says about
// an answer. Pure: no page, no DOM, no fetch.
//
// Coordinates are the server's: metres, origin at the image's centre, x
// right and y up (as Player/Stage places a bitmap).

/** Shortest and longest side of an uploaded world, metres (the server's limits). */
export const MIN_SIDE_M = 1;
export const MAX_SIDE_M = 150;

/** A drag shorter than this (metres) places the start without turning it. */
export const MIN_DRAG_M = 0.15;

/** What a world's name may be: a-z, 0-9, '-' and '_', a letter or digit first, at most 40. */
export function isWorldName(name) {
  return typeof name === 'string' && /^[a-z0-9][a-z0-9_-]{0,39}$/.test(name);
}

/**
 * The metres an image of `widthPx` x `heightPx` covers when it is `widthM`
 * wide: the height follows the image's aspect. Null when any is missing.
 */
export function floorplanSizeM(widthM, widthPx, heightPx) {
  if (!(widthM > 0) || !(widthPx > 0) || !(heightPx > 0)) return null;
  return [widthM, (widthM * heightPx) / widthPx];
}

/** The bounds of the image itself, centred on the origin: what the view shows. */
export function floorplanBounds(sizeM) {
  const [halfW, halfH] = [sizeM[0] / 2, sizeM[1] / 2];
  return { bounds_min: [-halfW, -halfH], bounds_max: [halfW, halfH] };
}

/**
 * The canvas pixel under a pointer at (`clientX`, `clientY`), for a canvas
 * of `canvasWidth` x `canvasHeight` drawn into the CSS box `rect` (the
 * page scales it to its column's width).
 */
export function canvasPointFromClient(clientX, clientY, rect, canvasWidth, canvasHeight) {
  return [
    ((clientX - rect.left) * canvasWidth) / rect.width,
    ((clientY - rect.top) * canvasHeight) / rect.height,
  ];
}

/**
 * The point in metres under canvas pixel (`cx`, `cy`) of `view`, the
 * projection `worldProjection` made (its `toX` / `toY`), rounded to
 * centimetres so the numbers shown stay short.
 */
export function metresFromCanvas(view, cx, cy) {
  const round = (v) => Math.round(v * 100) / 100;
  return [round(view.toX(cx)), round(view.toY(cy))];
}

/** An angle in degrees brought into (-180, 180]. */
export function normalizeDeg(degrees) {
  let d = degrees % 360;
  if (d <= -180) d += 360;
  if (d > 180) d -= 360;
  return d;
}

/**
 * The heading (degrees, counter-clockwise from +x, whole) a drag from the
 * start `from` to `to` (both metres) gives; `previous` when the drag is
 * shorter than `minLengthM`, so a plain click keeps the heading it had.
 */
export function headingFromDragDeg(from, to, previous = 0, minLengthM = MIN_DRAG_M) {
  const dx = to[0] - from[0];
  const dy = to[1] - from[1];
  if (Math.hypot(dx, dy) < minLengthM) return previous;
  const degrees = Math.round((Math.atan2(dy, dx) * 180) / Math.PI);
  // -180 and 180 are the same heading; say it one way.
  return normalizeDeg(degrees) || 0;
}

/**
 * The direction of laser beam `beamIdx` of `nBeams` spread evenly over
 * `fovDeg` and centred on `headingRad`: the first on the right, as the
 * server orders its scans (each beam in the middle of its slice).
 */
export function beamAngleRad(headingRad, beamIdx, nBeams, fovDeg) {
  const fov = (fovDeg * Math.PI) / 180;
  return headingRad - fov / 2 + ((beamIdx + 0.5) * fov) / nBeams;
}

/** The length of a route `[[x, y], ...]`, metres. */
export function routeLengthM(route) {
  let length = 0;
  for (let i = 1; i < (route || []).length; i += 1) {
    length += Math.hypot(route[i][0] - route[i - 1][0], route[i][1] - route[i - 1][1]);
  }
  return length;
}

/**
 * The body of `POST /api/worlds/preview` (and, with a name, of
 * `POST /api/worlds`): `start` is `[x, y, headingDeg]` or null, `goal`
 * `[x, y]` or null with its `goalRadiusM`.
 */
export function previewBody({ pngBase64, sizeM, start, goal, goalRadiusM }) {
  const body = { floorplan_png_base64: pngBase64, size_m: [sizeM[0], sizeM[1]] };
  if (start) body.start = { x: start[0], y: start[1], heading_deg: start[2] };
  if (goal) body.goal = { x: goal[0], y: goal[1], radius_m: goalRadiusM };
  return body;
}

/**
 * Moves `point` (metres) by one press of an arrow `key`: 0.1 m, or 1 m
 * with Shift. Other keys leave it; returns null then.
 */
export function nudged(point, key, shift) {
  const step = shift ? 1 : 0.1;
  const moves = { ArrowLeft: [-step, 0], ArrowRight: [step, 0], ArrowUp: [0, step], ArrowDown: [0, -step] };
  const move = moves[key];
  if (!move) return null;
  const round = (v) => Math.round(v * 100) / 100;
  return [round(point[0] + move[0]), round(point[1] + move[1]), ...point.slice(2)];
}

/**
 * What the view says, and whether Save may be pressed, given what is
 * chosen and the latest preview: `state` holds `hasFile`, `sizeM`,
 * `start`, `goal`, `name`, `error` (a refused preview's message), `answer`
 * (the preview's answer to the current inputs, or null while one is on its
 * way) and `saving`.
 */
export function describeNewWorld(state) {
  const { hasFile, sizeM, start, goal, name, error, answer, saving } = state;
  if (!hasFile) return { text: 'Pick a floorplan PNG: its dark pixels are walls.', ready: false, problem: null };
  if (!sizeM) return { text: 'Give the floorplan’s width in metres.', ready: false, problem: null };
  if (error) return { text: error, ready: false, problem: null };
  if (!answer) return { text: 'Tracing the walls…', ready: false, problem: null };
  if (answer.problem) return { text: answer.problem.message, ready: false, problem: answer.problem.code };
  const walls = `${answer.walls.length} wall${answer.walls.length === 1 ? '' : 's'} traced.`;
  if (!start) return { text: `${walls} Click the map to place the start; drag to turn it.`, ready: false, problem: null };
  if (!goal) return { text: 'Start placed. Click the map to place the goal.', ready: false, problem: null };
  if (!answer.route) return { text: 'Checking the route…', ready: false, problem: null };
  // The server's own length when it gives one (its planner's), else the corners'.
  const lengthM = answer.route_length_m ?? routeLengthM(answer.route);
  const reachable = `Goal reachable: route of ${lengthM.toFixed(1)} m.`;
  if (!isWorldName(name)) {
    return { text: `${reachable} Name the world (a-z, 0-9, - and _) to save it.`, ready: false, problem: null };
  }
  if (saving) return { text: `${reachable} Saving…`, ready: false, problem: null };
  return { text: reachable, ready: true, problem: null };
}
