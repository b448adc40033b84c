// Unit tests of the page's pure modules, run by Node's own test runner
// (`node --test web/tests/`, which tests/tests/e2e/page_modules.rs runs).

import { test } from 'node:test';
import assert from 'node:assert/strict';

import { errorMessage, parseJson } from '../modules/api.js';
import { worldProjection } from '../modules/canvas.js';
import { describeEpisodeEnd, describeInterpretation, phraseFor } from '../modules/describe.js';
import { preferredLanguage, storedSessions } from '../modules/first-view.js';
import { BoundedTrail, TRAIL_MAX_POINTS } from '../modules/trail.js';

test('a JSON error body gives the server its own message and code', () => {
  const body = JSON.stringify({ error: { code: 'unknown_world', message: 'unknown world "t9"' } });
  assert.deepEqual(errorMessage(400, 'Bad Request', body), { message: 'unknown world "t9"', code: 'unknown_world' });
});

test('an HTML error page becomes words, not an exception', () => {
  const html = '<html><head><title>502 Bad Gateway</title></head><body><center><h1>502 Bad Gateway</h1></center><hr><center>nginx</center></body></html>';
  const { message, code } = errorMessage(502, 'Bad Gateway', html);
  assert.equal(code, null);
  assert.match(message, /^the server answered 502 Bad Gateway: /);
  assert.match(message, /nginx/);
  assert.doesNotMatch(message, /</);
});

test('an empty or cut-off body still says the status', () => {
  assert.equal(errorMessage(503, 'Service Unavailable', '').message, 'the server answered 503 Service Unavailable');
  assert.match(errorMessage(500, '', '{"error": {"mess').message, /^the server answered 500: \{"error"/);
});

test('parseJson never throws', () => {
  assert.deepEqual(parseJson('{"a": 1}'), { ok: true, value: { a: 1 } });
  assert.deepEqual(parseJson('<html>'), { ok: false, value: null });
  assert.deepEqual(parseJson(''), { ok: true, value: null });
});

test('the trail stays bounded and keeps its first and latest points', () => {
  const trail = new BoundedTrail(100);
  for (let i = 0; i < 100_000; i += 1) trail.push([i, 0]);
  assert.ok(trail.length <= 100, `${trail.length} points kept`);
  assert.ok(trail.length >= 50, `${trail.length} points kept`);
  assert.deepEqual(trail.points[0], [0, 0]);
  assert.deepEqual(trail.points[trail.length - 1], [99_999, 0]);
  const xs = trail.points.map(([x]) => x);
  assert.deepEqual(xs, [...xs].sort((a, b) => a - b), 'in order');
  assert.ok(new BoundedTrail().maxPoints === TRAIL_MAX_POINTS);
});

test('a newcomer starts in the browser language if it has voice, else in one that has', () => {
  const languages = [
    { code: 'en', name: 'English', voice: 'pocketsphinx' },
    { code: 'es', name: 'Español', voice: null },
    { code: 'ko', name: '한국어', voice: 'vosk' },
  ];
  assert.equal(preferredLanguage(languages, ['ko-KR', 'en']), 'ko');
  assert.equal(preferredLanguage(languages, ['es-ES']), 'en', 'Spanish has no voice here');
  assert.equal(preferredLanguage(languages.map((l) => ({ ...l, voice: null })), ['ko']), 'en', 'no voice anywhere: the first');
  assert.equal(preferredLanguage([], ['en']), null);
});

test('the sessions of this browser are the stored tokens', () => {
  const entries = new Map([['teachbot.token.abc', 't1'], ['other', 'x'], ['teachbot.token.def', 't2']]);
  const storage = { length: entries.size, key: (i) => [...entries.keys()][i], getItem: (k) => entries.get(k) };
  assert.deepEqual(storedSessions(storage), [{ id: 'abc', token: 't1' }, { id: 'def', token: 't2' }]);
});

test('a world of any aspect is drawn whole and centred', () => {
  const world = { bounds_min: [-10, -1], bounds_max: [30, 1] };
  const view = worldProjection(world, 200, 100, 0);
  assert.equal(view.scale, 5);
  assert.equal(view.px(-10), 0);
  assert.equal(view.px(30), 200);
  assert.equal(view.py(-1) - view.py(1), 10);
  assert.equal((view.py(-1) + view.py(1)) / 2, 50, 'centred vertically');
});

test('the heard list says what was done, and what was not', () => {
  assert.equal(describeInterpretation({ kind: 'command', text: 'turn left', action: 'left', applied: true }), '“turn left” → left');
  assert.equal(describeInterpretation({ kind: 'qualifier', text: 'good', qualifier: 'good', reward: 10, applied: false }), '“good” → good +10 (not applied)');
  assert.equal(describeInterpretation({ kind: 'uncertain', text: '', words: [], guess: { action: 'right' } }), 'heard “right”? not applied, say it again');
  assert.equal(describeInterpretation({ kind: 'forget', text: 'forget that', applied: false }), '“forget that” → forget the last word (nothing to forget)');
  assert.equal(describeEpisodeEnd({ number: 3, mode: 'learn', end_reason: 'reached_goal', steps: 120 }), 'Episode 3 (learn) reached the goal after 120 steps.');
  const vocabulary = { entries: [{ meaning: 'goal', phrases: ['fin', 'meta'] }] };
  assert.equal(phraseFor(vocabulary, 'goal'), 'fin');
  assert.equal(phraseFor(vocabulary, 'left'), null);
  assert.equal(phraseFor(null, 'goal'), null);
});
