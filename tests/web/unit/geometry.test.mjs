// Plane geometry (web/geometry.js): bounds, point location, distances, and
// points carried between poses of a mesh.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { boundsOf, carryPoint, distance, locate, nearestPoint, pairsOf, segmentDistance, segmentInside }
  from '../../../web/geometry.js';

const CLOSE = 1e-12; // units within which two computed points count as equal

/// Asserts that two points agree to CLOSE.
function assertNear(actual, expected, message) {
  assert.ok(distance(actual, expected) < CLOSE, `${message}: ${JSON.stringify(actual)} ≠ ${JSON.stringify(expected)}`);
}

// The unit square in two triangles, and an L of three squares with the
// corner square [1, 2] × [1, 2] missing.
const SQUARE = { vertices: [[0, 0], [1, 0], [1, 1], [0, 1]], triangles: [[0, 1, 2], [0, 2, 3]] };
const L_SHAPE = {
  vertices: [[0, 0], [1, 0], [2, 0], [0, 1], [1, 1], [2, 1], [0, 2], [1, 2]],
  triangles: [[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4], [3, 4, 7], [3, 7, 6]],
};

test('distance is the Euclidean distance', () => {
  assert.equal(distance([1, 2], [4, 6]), 5);
  assert.equal(distance([3, 3], [3, 3]), 0);
});

test('boundsOf spans the points; an empty list gives an empty box', () => {
  assert.deepEqual(boundsOf([[2, -1], [-3, 4], [0, 0]]), { min: [-3, -1], max: [2, 4] });
  assert.deepEqual(boundsOf([[5, 6]]), { min: [5, 6], max: [5, 6] });
  assert.deepEqual(boundsOf([]), { min: [Infinity, Infinity], max: [-Infinity, -Infinity] });
});

test('locate finds the triangle under a point with barycentric coordinates that rebuild it', () => {
  const p = [0.7, 0.2];
  const hit = locate(p, SQUARE.vertices, SQUARE.triangles);
  assert.equal(hit.triangle, 0);
  const [u, v, w] = hit.bary;
  assert.ok(Math.abs(u + v + w - 1) < CLOSE, 'the coordinates sum to 1');
  const [a, b, c] = SQUARE.triangles[0].map((i) => SQUARE.vertices[i]);
  assertNear([u * a[0] + v * b[0] + w * c[0], u * a[1] + v * b[1] + w * c[1]], p, 'rebuilt point');
  assert.equal(locate([0.2, 0.7], SQUARE.vertices, SQUARE.triangles).triangle, 1);
});

test('locate counts edges and corners as inside, and the first triangle wins on a shared edge', () => {
  assert.equal(locate([0.5, 0.5], SQUARE.vertices, SQUARE.triangles).triangle, 0, 'on the diagonal both hold it');
  assert.ok(locate([1, 1], SQUARE.vertices, SQUARE.triangles), 'a corner');
  assert.ok(locate([0.5, 0], SQUARE.vertices, SQUARE.triangles), 'an outer edge');
  assert.equal(locate([0.5, -1e-6], SQUARE.vertices, SQUARE.triangles), null, 'just outside the edge');
  assert.equal(locate([1.5, 1.5], L_SHAPE.vertices, L_SHAPE.triangles), null, 'in the missing square');
});

test('locate skips degenerate triangles and finds nothing in an empty mesh', () => {
  const vertices = [[0, 0], [1, 0], [2, 0], [0, 1]];
  assert.equal(locate([1, 0], vertices, [[0, 1, 2]]), null, 'a flat triangle holds no point');
  assert.equal(locate([0.2, 0.2], vertices, [[0, 1, 2], [0, 1, 3]]).triangle, 1);
  assert.equal(locate([0, 0], [], []), null);
});

test('segmentDistance measures to the nearest point of the segment, its ends included', () => {
  assert.equal(segmentDistance([5, 3], [0, 0], [10, 0]), 3, 'beside the middle');
  assert.equal(segmentDistance([-3, 4], [0, 0], [10, 0]), 5, 'beyond the first end');
  assert.equal(segmentDistance([13, -4], [0, 0], [10, 0]), 5, 'beyond the second end');
  assert.equal(segmentDistance([3, 4], [0, 0], [0, 0]), 5, 'a segment of no length is a point');
});

test('nearestPoint picks the nearest, the first of equally near ones, and -1 for none', () => {
  const points = [[0, 0], [10, 0], [4, 0], [6, 0]];
  assert.equal(nearestPoint(points, [4.2, 1]), 2);
  assert.equal(nearestPoint(points, [5, 0]), 2, 'a tie between [4, 0] and [6, 0]');
  assert.equal(nearestPoint(points, [100, 100]), 1);
  assert.equal(nearestPoint([], [0, 0]), -1);
});

test('carryPoint takes a point of a deformed mesh back to the same place at rest', () => {
  // The square posed sheared and moved: x' = x + y + 10, y' = 2y.
  const posed = SQUARE.vertices.map(([x, y]) => [x + y + 10, 2 * y]);
  const rest = [0.25, 0.5];
  const drawn = [rest[0] + rest[1] + 10, 2 * rest[1]];
  assertNear(carryPoint(drawn, posed, SQUARE.vertices, SQUARE.triangles), rest, 'the rest point');
  assertNear(carryPoint(posed[2], posed, SQUARE.vertices, SQUARE.triangles), SQUARE.vertices[2], 'a vertex');
  assert.equal(carryPoint([0.25, 0.5], posed, SQUARE.vertices, SQUARE.triangles), null,
               'a point of the rest square that the pose has left');
});

test('segmentInside follows the segment through the mesh, not just its ends', () => {
  const { vertices, triangles } = L_SHAPE;
  assert.equal(segmentInside([0.5, 0.5], [1.9, 0.5], vertices, triangles, 10), true, 'along the bottom arm');
  assert.equal(segmentInside([0.5, 1.9], [1.9, 0.5], vertices, triangles, 10), false,
               'across the missing square, both ends on the mesh');
  assert.equal(segmentInside([0.5, 0.5], [2.5, 0.5], vertices, triangles, 10), false, 'its end off the mesh');
  assert.equal(segmentInside([-0.5, 0.5], [0.5, 0.5], vertices, triangles, 1), false, 'its start off the mesh');
  assert.equal(segmentInside([0.5, 1.9], [1.9, 0.5], vertices, triangles, 0), true,
               'no steps between: the ends alone are tested');
});

test('a block of coordinates becomes a list of points', () => {
  assert.deepEqual(pairsOf(Float32Array.from([1, 2, 3.5, -4])), [[1, 2], [3.5, -4]]);
  assert.deepEqual(pairsOf(new Float32Array(0)), []);
});
