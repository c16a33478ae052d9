// The clustered display mesh of large shapes (web/lod.js).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { cellFor, clusterVertices, clusteredCorners, meshArea } from '../../../web/lod.js';

/// An n×n grid of unit squares, two triangles each.
function grid(n) {
  const rest = [];
  for (let j = 0; j <= n; ++j) for (let i = 0; i <= n; ++i) rest.push([i, j]);
  const triangles = [];
  for (let j = 0; j < n; ++j) {
    for (let i = 0; i < n; ++i) {
      const a = j * (n + 1) + i;
      triangles.push([a, a + 1, a + n + 2], [a, a + n + 2, a + n + 1]);
    }
  }
  return { rest, triangles };
}

test('the area of a mesh and the cell that leaves a number of clusters', () => {
  const { rest, triangles } = grid(4);
  assert.equal(meshArea(rest, triangles), 16);
  assert.equal(cellFor(16, 4), 2);
});

test('vertices cluster by cell, each cluster drawn at its vertex nearest the cell centre', () => {
  const { rest } = grid(4);
  const { reps, of } = clusterVertices(rest, 2.5);
  assert.equal(reps.length, 4, 'cells [0, 2.5) and [2.5, 5) in x and y');
  for (let v = 0; v < rest.length; ++v) {
    const r = rest[reps[of[v]]];
    assert.equal(Math.floor(r[0] / 2.5), Math.floor(rest[v][0] / 2.5), `vertex ${v} and its cluster's vertex share a cell`);
    assert.equal(Math.floor(r[1] / 2.5), Math.floor(rest[v][1] / 2.5));
  }
  assert.deepEqual(rest[reps[of[0]]], [1, 1], 'nearest to the centre (1.25, 1.25)');
});

test('clustered triangles drop those within fewer than three clusters and repeats, in the order given', () => {
  const { rest, triangles } = grid(4);
  const { of } = clusterVertices(rest, 2.5);
  const corners = clusteredCorners(of, triangles);
  assert.equal(corners.length % 3, 0);
  const keys = [];
  for (let i = 0; i < corners.length; i += 3) {
    const t = [...corners.subarray(i, i + 3)];
    assert.equal(new Set(t).size, 3, 'three clusters');
    keys.push(t.slice().sort().join());
  }
  assert.equal(new Set(keys).size, keys.length, 'no triangle twice');
  assert.ok(keys.length >= 2, 'the four clusters still make a surface');
  // In reverse order the first of each repeated set wins from the other end.
  const reversed = clusteredCorners(of, triangles, triangles.map((_, t) => triangles.length - 1 - t));
  assert.equal(reversed.length, corners.length);
  assert.equal(clusteredCorners(clusterVertices(rest, 0.5).of, triangles).length, triangles.length * 3,
               'cells smaller than the mesh keep every triangle');
});
