// Plane geometry on point lists (#V×2, [x, y] each) and triangle lists (#F×3
// vertex indices), in whatever units the points are in. No DOM.

/// A block of coordinates x0 y0 x1 y1 ... (a typed array) as a #V×2 list of points. O(#V).
export function pairsOf(block) {
  const points = new Array(block.length >> 1);
  for (let i = 0; i < points.length; ++i) points[i] = [block[2 * i], block[2 * i + 1]];
  return points;
}

/// Euclidean distance between the points a and b.
export const distance = (a, b) => Math.hypot(a[0] - b[0], a[1] - b[1]);

/// The bounding box {min: [x, y], max: [x, y]} of a #V×2 list of points;
/// min is +∞ and max −∞ for an empty list.
export function boundsOf(vertices) {
  const min = [Infinity, Infinity];
  const max = [-Infinity, -Infinity];
  for (const [x, y] of vertices) {
    min[0] = Math.min(min[0], x); min[1] = Math.min(min[1], y);
    max[0] = Math.max(max[0], x); max[1] = Math.max(max[1], y);
  }
  return { min, max };
}

/// The first triangle of `triangles` containing point p under `vertices`
/// (edges included, degenerate triangles skipped), with p's barycentric
/// coordinates: {triangle, bary: [u, v, w]}, or null. O(#F) per call.
export function locate(p, vertices, triangles) {
  for (let t = 0; t < triangles.length; ++t) {
    const [a, b, c] = triangles[t];
    const A = vertices[a], B = vertices[b], C = vertices[c];
    const d = (B[1] - C[1]) * (A[0] - C[0]) + (C[0] - B[0]) * (A[1] - C[1]);
    if (d === 0) continue;
    const u = ((B[1] - C[1]) * (p[0] - C[0]) + (C[0] - B[0]) * (p[1] - C[1])) / d;
    const v = ((C[1] - A[1]) * (p[0] - C[0]) + (A[0] - C[0]) * (p[1] - C[1])) / d;
    const w = 1 - u - v;
    const eps = -1e-9;
    if (u >= eps && v >= eps && w >= eps) return { triangle: t, bary: [u, v, w] };
  }
  return null;
}

/// Distance from point p to the segment a–b (a point when a = b).
export function segmentDistance(p, a, b) {
  const d = [b[0] - a[0], b[1] - a[1]];
  const len2 = d[0] * d[0] + d[1] * d[1];
  const t = len2 > 0 ? Math.max(0, Math.min(1, ((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / len2)) : 0;
  return Math.hypot(p[0] - a[0] - t * d[0], p[1] - a[1] - t * d[1]);
}

/// The index of the point of `points` nearest to p (the first of equally
/// near ones), or -1 when there are none. O(#points).
export function nearestPoint(points, p) {
  let nearest = -1;
  let best = Infinity;
  points.forEach((q, i) => {
    const d = (q[0] - p[0]) ** 2 + (q[1] - p[1]) ** 2;
    if (d < best) { best = d; nearest = i; }
  });
  return nearest;
}

/// A point p of the mesh posed at `from`, carried to the same place of the
/// mesh posed at `to` (the same triangles) through its triangle and
/// barycentric coordinates; null when p is on no triangle of `from`. O(#F).
export function carryPoint(p, from, to, triangles) {
  const hit = locate(p, from, triangles);
  if (!hit) return null;
  const tri = triangles[hit.triangle];
  return [0, 1].map((k) => tri.reduce((s, v, i) => s + hit.bary[i] * to[v][k], 0));
}

/// Whether the segment a–b lies on the mesh (vertices, triangles), tested at
/// steps + 1 evenly spaced points from a to b (steps ≥ 1). O(#F) per point.
export function segmentInside(a, b, vertices, triangles, steps) {
  const n = Math.max(1, steps);
  for (let k = 0; k <= n; k++) {
    const t = k / n;
    if (!locate([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])], vertices, triangles)) return false;
  }
  return true;
}
