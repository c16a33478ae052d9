// Viewport (web/viewport.js): the fitted map between mesh units and CSS pixels.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { Viewport, ZOOM_RANGE } from '../../../web/viewport.js';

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

test('zooming about a point keeps that point under it', () => {
  const view = new Viewport();
  view.fitBox({ min: [0, 0], max: [100, 100] }, 400, 400);
  const s = [123, 321];
  const under = view.toWorld(s);
  const scale = view.scale;
  assert.ok(Math.abs(view.zoomAt(s, 1.5) - 1.5) < CLOSE, 'the whole factor is applied inside the range');
  assert.ok(Math.abs(view.scale - 1.5 * scale) < CLOSE, 'the scale grows by the factor');
  assertNear(view.toScreen(under), s, 'the mesh point under the pointer');
  view.zoomAt([10, 390], 0.5);
  assertNear(view.toScreen(view.toWorld([10, 390])), [10, 390], 'the second zoom point');
});

test('the zoom stays within its range of the fitted scale', () => {
  const view = new Viewport();
  view.fitBox({ min: [0, 0], max: [10, 10] }, 200, 200);
  const fitted = view.scale;
  for (let k = 0; k < 100; k++) view.zoomAt([50, 50], 2);
  assert.ok(Math.abs(view.scale - ZOOM_RANGE[1] * fitted) < CLOSE * fitted, 'as far in as the range allows');
  assert.equal(view.zoomAt([50, 50], 2), 1, 'and no further');
  for (let k = 0; k < 100; k++) view.zoomAt([50, 50], 0.5);
  assert.ok(Math.abs(view.scale - ZOOM_RANGE[0] * fitted) < CLOSE * fitted, 'as far out as the range allows');
});

test('panning moves every point by the same screen offset; a new fit undoes it', () => {
  const view = new Viewport();
  const box = { min: [0, 0], max: [10, 20] };
  view.fitBox(box, 300, 200);
  const before = view.toScreen([3, 4]);
  view.panBy([25, -7]);
  assertNear(view.toScreen([3, 4]), [before[0] + 25, before[1] - 7], 'the panned point');
  view.zoomAt([0, 0], 3);
  view.fitBox(box, 300, 200);
  assertNear(view.toScreen([3, 4]), before, 'fitted again');
});

test('a resized area keeps the mesh point at its centre', () => {
  const view = new Viewport();
  view.fitBox({ min: [0, 0], max: [10, 10] }, 400, 300);
  view.zoomAt([100, 100], 2);
  const centre = view.toWorld([200, 150]);
  view.keepCentre([400, 300], [600, 500]);
  assertNear(view.toScreen(centre), [300, 250], 'the old centre at the new centre');
});

test('a box lies inside, partly inside or outside the area', () => {
  const view = new Viewport();
  view.fitBox({ min: [0, 0], max: [10, 10] }, 100, 100);
  const box = { min: [2, 2], max: [8, 8] };
  assert.equal(view.placeOf(box, 100, 100), 'inside');
  view.panBy([60, 0]);
  assert.equal(view.placeOf(box, 100, 100), 'partly');
  view.panBy([100, 0]);
  assert.equal(view.placeOf(box, 100, 100), 'outside');
  view.panBy([-160, -200]);
  assert.equal(view.placeOf(box, 100, 100), 'outside', 'above the area');
});
