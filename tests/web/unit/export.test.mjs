// The mesh downloads (web/export.js): OBJ and the API's mesh JSON.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { meshToJson, meshToObj } from '../../../web/export.js';

const VERTICES = [[0, 0], [1.5, -2], [3, 4.25]];
const TRIANGLES = [[0, 1, 2], [2, 1, 0]];

test('the OBJ has one v line per vertex at z = 0 and 1-based faces', () => {
  assert.equal(meshToObj(VERTICES, TRIANGLES),
               '# deformed mesh\nv 0 0 0\nv 1.5 -2 0\nv 3 4.25 0\nf 1 2 3\nf 3 2 1\n');
});

test('an empty mesh is a header line alone', () => {
  assert.equal(meshToObj([], []), '# deformed mesh\n');
});

test('the OBJ keeps every digit of the vertices', () => {
  const x = 0.1 + 0.2; // 0.30000000000000004
  const v = meshToObj([[x, 1 / 3]], []).split('\n')[1].split(' ').slice(1).map(Number);
  assert.deepEqual(v, [x, 1 / 3, 0]);
});

test('the JSON is the API\'s mesh, one line', () => {
  const text = meshToJson(VERTICES, TRIANGLES);
  assert.ok(text.endsWith('}\n') && !text.slice(0, -1).includes('\n'));
  assert.deepEqual(JSON.parse(text), { vertices: VERTICES, triangles: TRIANGLES });
});
