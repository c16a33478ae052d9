// Draw order by pin depth (web/depth.js).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { drawOrder, restackedDepth, triangleDepths } from '../../../web/depth.js';

// A strip of three unit squares along x, two triangles each (0-1, 2-3, 4-5).
const REST = [[0, 0], [1, 0], [2, 0], [3, 0], [0, 1], [1, 1], [2, 1], [3, 1]];
const STRIP = [[0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6]];

test('each triangle takes the depth of the pin nearest its rest centroid', () => {
  const depths = triangleDepths(REST, STRIP, [[0, 0.5], [3, 0.5]], [-1, 2.5]);
  // Centroids at x 2/3, 1/3, 5/3, 4/3, 8/3 and 7/3: those left of 1.5 are nearer the left pin.
  assert.deepEqual([...depths], [-1, -1, 2.5, -1, 2.5, 2.5]);
});

test('without pins every triangle is at depth 0, and equally near pins give the first one\'s depth', () => {
  assert.deepEqual([...triangleDepths(REST, STRIP, [], [])], [0, 0, 0, 0, 0, 0]);
  const depths = triangleDepths([[0, 0], [2, 0], [1, 1]], [[0, 1, 2]], [[1, 0], [1, 2 / 3 * 2]], [5, 7]);
  assert.deepEqual([...depths], [5], 'both pins are 1/3 from the centroid (1, 1/3): the first wins');
});

test('the draw order goes by increasing depth, equal depths in triangle order', () => {
  assert.equal(drawOrder(Float64Array.from([1, 1, 1])), null, 'one depth: the triangles\' own order');
  assert.deepEqual([...drawOrder(Float64Array.from([2, 0, 2, -1, 0]))], [3, 1, 4, 0, 2]);
});

test('bringing a pin to the front puts it one above the others, and again leaves it there', () => {
  assert.equal(restackedDepth([0, 0, 0], 1, true), 1);
  assert.equal(restackedDepth([0, 3, 0], 1, true), 3, 'already on top');
  assert.equal(restackedDepth([0, 5, 2], 0, true), 6);
  assert.equal(restackedDepth([0, 5, 2], 1, false), -1);
  assert.equal(restackedDepth([-4, 5, 2], 0, false), -4, 'already at the back');
  assert.equal(restackedDepth([7], 0, true), 7, 'a single pin has nothing to go over');
});
