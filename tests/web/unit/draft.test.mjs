// The draft between two answers of a drag (web/draft.js): the rigid
// moving-least-squares warp of the answer by the pins' moves.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { draftWarp } from '../../../web/draft.js';

const close = (a, b, tolerance, what) =>
  assert.ok(Math.hypot(a[0] - b[0], a[1] - b[1]) <= tolerance, `${what}: [${a}] against [${b}]`);

/// Points on a grid over [-2, 12]², between and beyond the pins.
const probes = () => {
  const points = [];
  for (let i = 0; i <= 14; ++i) for (let j = 0; j <= 14; ++j) points.push([i - 2 + 0.37, j - 2 + 0.61]);
  return points;
};

test('no pin moved: no warp, the answer is drawn as it is', () => {
  assert.equal(draftWarp([[0, 0], [5, 5]], [[0, 0], [5, 5]]), null);
  assert.equal(draftWarp([], []), null);
  assert.equal(draftWarp([[0, 0]], [[0, 0], [1, 1]]), null, 'pins added or taken off since the request');
});

test('pins moved by one rigid motion carry every point by it', () => {
  const from = [[0, 0], [10, 0], [3, 8], [7, 4]];
  const a = 0.7, t = [4, -3];
  const rigid = ([x, y]) => [Math.cos(a) * x - Math.sin(a) * y + t[0], Math.sin(a) * x + Math.cos(a) * y + t[1]];
  const warp = draftWarp(from, from.map(rigid));
  for (const p of probes()) close(warp(p, [0, 0]), rigid(p), 1e-9, `point ${p}`);
});

test('each pin goes to its new place, and one pin translates everything', () => {
  const from = [[0, 0], [10, 0], [5, 9]];
  const to = [[0, 0], [12, 3], [5, 9]];
  const warp = draftWarp(from, to);
  from.forEach((p, i) => assert.deepEqual(warp(p, [0, 0]), to[i], `pin ${i}`));
  const one = draftWarp([[2, 2]], [[5, -1]]);
  for (const p of probes()) close(one(p, [0, 0]), [p[0] + 3, p[1] - 3], 1e-12, `point ${p}`);
});

test('near the dragged pin the shape follows it, near a still one it only turns about it', () => {
  const warp = draftWarp([[0, 0], [10, 0]], [[0, 0], [10, 4]]);
  const nearStill = warp([0.2, 0.1], [0, 0]);
  const nearMoved = warp([9.8, 0.1], [0, 0]);
  close(nearStill, [0.2, 0.1], Math.hypot(0.2, 0.1) / 2, 'beside the still pin (a quarter turn would move it 1.4× as far)');
  assert.ok(Math.abs(Math.hypot(...nearStill) - Math.hypot(0.2, 0.1)) < 1e-3, 'at its distance from the still pin');
  close(nearMoved, [9.8, 4.1], 0.1, 'beside the dragged pin');
  const middle = warp([5, 0], [0, 0]);
  assert.ok(middle[1] > 1 && middle[1] < 3, `half way it moves part of the way (${middle[1]})`);
});

test('the warp writes into the array it is given and allocates nothing per point', () => {
  const warp = draftWarp([[0, 0], [10, 0]], [[1, 0], [11, 0]]);
  const out = [0, 0];
  assert.equal(warp([3, 4], out), out);
  close(out, [4, 4], 1e-12, 'a translation by the pins');
  const p = [3, 4];
  assert.equal(warp(p, p), p, 'in place');
  close(p, [4, 4], 1e-12, 'in place');
});
