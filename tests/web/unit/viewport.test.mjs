// Viewport (web/viewport.js): the fitted map between mesh units and CSS pixels.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { Viewport } from '../../../web/viewport.js';

const CLOSE = 1e-9; // CSS pixels or mesh units within which two points count as equal
const MARGIN = 0.05; // the fraction of the shorter side that the fit leaves on each side

function assertNear(actual, expected, message) {
  assert.ok(Math.hypot(actual[0] - expected[0], actual[1] - expected[1]) < CLOSE,
            `${message}: ${JSON.stringify(actual)} ≠ ${JSON.stringify(expected)}`);
}

test('a new viewport is the identity', () => {
  const view = new Viewport();
  assert.deepEqual(view.toScreen([3, -4]), [3, -4]);
  assert.deepEqual(view.toWorld([3, -4]), [3, -4]);
});

test('a fitted square box fills the shorter side but for the margin, centred', () => {
  const view = new Viewport();
  view.fitBox({ min: [100, 200], max: [300, 400] }, 800, 600);
  assert.ok(Math.abs(view.scale - (600 * (1 - 2 * MARGIN)) / 200) < CLOSE);
  assertNear(view.toScreen([200, 300]), [400, 300], 'the centre of the box');
  assertNear(view.toScreen([100, 200]), [400 - 270, 30], 'its top left corner');
  assertNear(view.toScreen([300, 400]), [400 + 270, 570], 'its bottom right corner');
});

test('a long box is fitted by a square around it, whichever way it lies', () => {
  const wide = new Viewport();
  wide.fitBox({ min: [0, 0], max: [400, 10] }, 500, 500);
  const tall = new Viewport();
  tall.fitBox({ min: [0, 0], max: [10, 400] }, 500, 500);
  assert.ok(Math.abs(wide.scale - (500 * 0.9) / 400) < CLOSE, 'the longer side sets the scale');
  assert.equal(wide.scale, tall.scale);
  assertNear(wide.toScreen([200, 5]), [250, 250], 'centred');
  assertNear(tall.toScreen([5, 200]), [250, 250], 'centred');
});

test('y points down on screen as in the mesh', () => {
  const view = new Viewport();
  view.fitBox({ min: [0, 0], max: [10, 10] }, 100, 100);
  assert.ok(view.toScreen([0, 10])[1] > view.toScreen([0, 0])[1]);
});

test('toWorld undoes toScreen', () => {
  const view = new Viewport();
  view.fitBox({ min: [-3, 7], max: [12, 9] }, 640, 480);
  for (const p of [[0, 0], [-3, 7], [12.5, -40], [1e4, 3]]) assertNear(view.toWorld(view.toScreen(p)), p, 'round trip');
});

test('a box of no size gets a finite scale and is centred', () => {
  const view = new Viewport();
  view.fitBox({ min: [5, 5], max: [5, 5] }, 200, 100);
  assert.ok(Number.isFinite(view.scale) && view.scale > 0, `scale ${view.scale}`);
  assert.deepEqual(view.toScreen([5, 5]), [100, 50]);
});
