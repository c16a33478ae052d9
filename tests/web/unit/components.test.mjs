// Mesh parts (web/components.js): components and the ones no handle holds.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { componentsOf, unheldCount } from '../../../web/components.js';

// Two squares apart (vertices 0-3 and 4-7) and vertex 8 of no triangle.
const TWO_SQUARES = [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]];

test('triangles sharing vertices make one component; a vertex of no triangle is in none', () => {
  const { labels, count } = componentsOf(9, TWO_SQUARES);
  assert.equal(count, 2);
  assert.deepEqual([...labels], [0, 0, 0, 0, 1, 1, 1, 1, -1]);
});

test('a strip joined only through shared vertices is one component', () => {
  const { count } = componentsOf(5, [[0, 1, 2], [2, 3, 4]]);
  assert.equal(count, 1);
});

test('the unheld parts are those without a held vertex, and none while nothing is held', () => {
  const parts = componentsOf(9, TWO_SQUARES);
  assert.equal(unheldCount(parts, []), 0, 'nothing held: nothing moves, nothing stays behind');
  assert.equal(unheldCount(parts, [1]), 1, 'the second square stays behind');
  assert.equal(unheldCount(parts, [1, 2]), 1, 'two pins on one square still leave the other');
  assert.equal(unheldCount(parts, [1, 6]), 0);
  assert.equal(unheldCount(parts, [8, -1]), 0, 'handles on no triangle hold no part');
});
