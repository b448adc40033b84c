// Unit tests of the "new world" view's arithmetic (`placing.js`), of the
// one-request-in-flight queue its previews go through (`latest-only.js`),
// and of the projection's way back from pixels to metres (`canvas.js`).

import { test } from 'node:test';
import assert from 'node:assert/strict';

import { worldProjection } from '../modules/canvas.js';
import { LatestOnly } from '../modules/latest-only.js';
import {
  beamAngleRad,
  canvasPointFromClient,
  describeNewWorld,
  floorplanBounds,
  floorplanSizeM,
  headingFromDragDeg,
  isWorldName,
  metresFromCanvas,
  normalizeDeg,
  nudged,
  previewBody,
  routeLengthM,
} from '../modules/placing.js';

test('the height of a floorplan follows its image', () => {
  assert.deepEqual(floorplanSizeM(20, 400, 200), [20, 10]);
  assert.deepEqual(floorplanSizeM(9, 300, 400), [9, 12]);
  assert.equal(floorplanSizeM(0, 400, 200), null);
  assert.equal(floorplanSizeM(Number.NaN, 400, 200), null);
  assert.equal(floorplanSizeM(20, 0, 200), null);
  assert.deepEqual(floorplanBounds([20, 10]), { bounds_min: [-10, -5], bounds_max: [10, 5] });
});

test('a pixel goes to metres and back, y up, origin at the centre', () => {
  // 20 x 10 m on 800 x 420 with 0.5 m margins: the width decides, 38 px
  // a metre, and the height is centred.
  const view = worldProjection(floorplanBounds([20, 10]), 800, 420, 0.5);
  assert.equal(view.scale, 800 / 21);
  assert.equal(view.px(0), 400);
  assert.equal(view.py(0), 210);
  assert.ok(view.py(1) < view.py(0), 'y up is up the canvas');
  for (const [x, y] of [[0, 0], [-10, 5], [3.25, -4.5]]) {
    assert.ok(Math.abs(view.toX(view.px(x)) - x) < 1e-9, `x ${x}`);
    assert.ok(Math.abs(view.toY(view.py(y)) - y) < 1e-9, `y ${y}`);
  }
  assert.deepEqual(metresFromCanvas(view, view.px(3.254), view.py(-1.001)), [3.25, -1]);
  // A tall image on a wide canvas: centred sideways.
  const tall = worldProjection(floorplanBounds([4, 10]), 800, 400, 0);
  assert.equal(tall.px(0), 400);
  assert.equal(tall.toX(400), 0);
});

test('a click on a canvas scaled by CSS lands on its own pixels', () => {
  // An 800 x 400 canvas shown 1200 x 600 CSS pixels wide, 100 px from the left.
  const rect = { left: 100, top: 50, width: 1200, height: 600 };
  assert.deepEqual(canvasPointFromClient(100, 50, rect, 800, 400), [0, 0]);
  assert.deepEqual(canvasPointFromClient(700, 350, rect, 800, 400), [400, 200]);
  assert.deepEqual(canvasPointFromClient(1300, 650, rect, 800, 400), [800, 400]);
});

test('a drag from the start gives its heading, counter-clockwise from +x', () => {
  assert.equal(headingFromDragDeg([0, 0], [1, 0]), 0);
  assert.equal(headingFromDragDeg([0, 0], [0, 2]), 90);
  assert.equal(headingFromDragDeg([1, 1], [0, 0]), -135);
  assert.equal(headingFromDragDeg([0, 0], [-1, 0]), 180);
  assert.equal(headingFromDragDeg([0, 0], [-1, -1e-9]), 180, '-180 is said as 180');
  assert.equal(headingFromDragDeg([0, 0], [0.05, 0.05], 30), 30, 'a click keeps the heading');
  assert.equal(headingFromDragDeg([0, 0], [1, 1.0001]), 45, 'whole degrees');
  assert.equal(normalizeDeg(190), -170);
  assert.equal(normalizeDeg(-540), 180);
});

test('laser beams spread over the field of view, the first on the right', () => {
  const close = (a, b) => Math.abs(a - b) < 1e-12;
  assert.ok(close(beamAngleRad(0, 0, 180, 180), -Math.PI / 2 + Math.PI / 360));
  assert.ok(close(beamAngleRad(0, 179, 180, 180), Math.PI / 2 - Math.PI / 360));
  assert.ok(close(beamAngleRad(1, 0, 2, 90) + beamAngleRad(1, 1, 2, 90), 2), 'centred on the heading');
});

test('a route is as long as its legs', () => {
  assert.equal(routeLengthM([[0, 0], [3, 4], [3, 10]]), 11);
  assert.equal(routeLengthM([[1, 1]]), 0);
  assert.equal(routeLengthM(null), 0);
});

test('the arrow keys nudge a point, Shift by a metre, and keep its heading', () => {
  assert.deepEqual(nudged([1, 1, 45], 'ArrowRight', false), [1.1, 1, 45]);
  assert.deepEqual(nudged([1, 1], 'ArrowDown', true), [1, 0]);
  assert.deepEqual(nudged([0.2, 0.1], 'ArrowUp', false), [0.2, 0.2]);
  assert.equal(nudged([1, 1], 'a', false), null);
});

test('a preview asks with what is placed so far', () => {
  assert.deepEqual(previewBody({ pngBase64: 'iVBO', sizeM: [20, 10], start: null, goal: null, goalRadiusM: 0.5 }), {
    floorplan_png_base64: 'iVBO',
    size_m: [20, 10],
  });
  assert.deepEqual(previewBody({ pngBase64: 'iVBO', sizeM: [20, 10], start: [-5, -2, 30], goal: [5, 2], goalRadiusM: 0.7 }), {
    floorplan_png_base64: 'iVBO',
    size_m: [20, 10],
    start: { x: -5, y: -2, heading_deg: 30 },
    goal: { x: 5, y: 2, radius_m: 0.7 },
  });
});

test('world names are those the server takes', () => {
  for (const good of ['two-rooms', 'a', '9th_floor', 'x'.repeat(40)]) assert.ok(isWorldName(good), good);
  for (const bad of ['', 'Two', '-lead', '_lead', 'a b', 'x'.repeat(41), 'é', null]) assert.ok(!isWorldName(bad), String(bad));
});

test('the view says what to do next, the problem in the server’s words, or the route', () => {
  const base = { hasFile: true, sizeM: [20, 10], start: [-5, -2, 0], goal: [5, 2], name: 'two-rooms', error: null, saving: false };
  const answer = { walls: [[0, 0, 1, 0], [1, 0, 1, 1]], problem: null, laser: null, route: [[-5, -2], [0, 0], [5, 2]] };
  const said = (change) => describeNewWorld({ ...base, answer, ...change });
  assert.equal(said({ hasFile: false }).text, 'Pick a floorplan PNG: its dark pixels are walls.');
  assert.match(said({ sizeM: null }).text, /width in metres/);
  assert.equal(said({ error: 'the floorplan is not a PNG that decodes' }).text, 'the floorplan is not a PNG that decodes');
  assert.equal(said({ answer: null }).text, 'Tracing the walls…');
  assert.equal(said({ start: null, goal: null }).text, '2 walls traced. Click the map to place the start; drag to turn it.');
  assert.equal(said({ goal: null }).text, 'Start placed. Click the map to place the goal.');
  const problem = { code: 'start_in_wall', message: 'the robot does not fit at the start (0, -3.5)' };
  assert.deepEqual(said({ answer: { ...answer, problem, route: null } }), {
    text: problem.message,
    ready: false,
    problem: 'start_in_wall',
  });
  const reachable = 'Goal reachable: route of 10.8 m.';
  assert.deepEqual(said({}), { text: reachable, ready: true, problem: null });
  assert.equal(said({ name: '' }).ready, false);
  assert.match(said({ name: 'Bad Name' }).text, /^Goal reachable: route of 10\.8 m\. Name the world/);
  assert.equal(said({ saving: true }).ready, false, 'not twice');
  assert.equal(said({ answer: { ...answer, route_length_m: 11.04 } }).text, 'Goal reachable: route of 11.0 m.', 'the server’s length first');
});

/** A send whose answers the test releases by hand, in order. */
function manualSend() {
  const sent = [];
  const release = [];
  const send = (value) => new Promise((resolve, reject) => {
    sent.push(value);
    release.push({ resolve, reject });
  });
  return { sent, release, send };
}

const settle = () => new Promise((resolve) => setImmediate(resolve));

test('previews go one at a time, and only the latest of those asked meanwhile', async () => {
  const { sent, release, send } = manualSend();
  const answered = [];
  const queue = new LatestOnly(send, (value, outcome) => answered.push([value, outcome.ok ? outcome.answer : 'error', queue.busy]));
  queue.request(1);
  queue.request(2);
  queue.request(3);
  queue.request(4);
  assert.deepEqual(sent, [1], 'one in flight');
  assert.equal(queue.busy, true);
  release[0].resolve('a1');
  await settle();
  assert.deepEqual(sent, [1, 4], 'then the latest only');
  assert.deepEqual(answered, [[1, 'a1', true]], 'busy: a newer answer is coming');
  release[1].reject(new Error('400'));
  await settle();
  assert.deepEqual(answered, [[1, 'a1', true], [4, 'error', false]]);
  assert.equal(queue.busy, false);
  queue.request(5);
  assert.deepEqual(sent, [1, 4, 5], 'idle: sent at once');
  release[2].resolve('a5');
  await settle();
  assert.deepEqual(answered.at(-1), [5, 'a5', false]);
});
