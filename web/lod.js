// A display mesh for drawing a large mesh while it is dragged: its vertices
// clustered into square cells of the rest shape, each cluster drawn at one
// of its own vertices (so wherever a pose puts that vertex, the display mesh
// has it exactly), the triangles between clusters kept. A software renderer
// (SwiftShader, ~0.4 µs a triangle on this project's test machines) cannot
// draw 200,000 triangles 30 times a second; at cells of about a pixel of the
// picture the clustered mesh draws the same picture from a fraction of them.
// No DOM.

/// The cell size (rest units) that leaves about `target` clusters on a mesh
/// of rest area `area`.
export const cellFor = (area, target) => Math.sqrt(area / target);

/// The area of the rest mesh (#V×2 positions, #F×3 triangles). O(#F).
export function meshArea(rest, triangles) {
  let area = 0;
  for (const [a, b, c] of triangles) {
    area += Math.abs((rest[b][0] - rest[a][0]) * (rest[c][1] - rest[a][1]) -
                     (rest[c][0] - rest[a][0]) * (rest[b][1] - rest[a][1])) / 2;
  }
  return area;
}

/// Clusters the vertices of `rest` (#V×2) by square cells of `cell` units:
/// {reps: Int32Array, the vertex drawn for each cluster (the one nearest
/// its cell's centre); of: Int32Array(#V), each vertex's cluster}. O(#V).
export function clusterVertices(rest, cell) {
  const clusters = new Map(); // cell key → cluster index
  const reps = [];
  const best = [];            // squared distance of each cluster's vertex to its cell's centre
  const of = new Int32Array(rest.length);
  rest.forEach(([x, y], v) => {
    const i = Math.floor(x / cell);
    const j = Math.floor(y / cell);
    const key = i * 1048576 + j; // cells of a picture of up to 8,192 pixels at cells down to 1/128 px
    const d = (x - (i + 0.5) * cell) ** 2 + (y - (j + 0.5) * cell) ** 2;
    let k = clusters.get(key);
    if (k === undefined) {
      k = reps.length;
      clusters.set(key, k);
      reps.push(v);
      best.push(d);
    } else if (d < best[k]) {
      reps[k] = v;
      best[k] = d;
    }
    of[v] = k;
  });
  return { reps: Int32Array.from(reps), of };
}

/// The triangles of the clustered mesh as corner indices into the clusters,
/// in `order` (triangle indices; null for the triangles' own order): each
/// triangle whose corners fall in three clusters, the first of those that
/// fall in the same three. O(#F).
export function clusteredCorners(of, triangles, order = null) {
  const n = of.reduce((m, k) => Math.max(m, k + 1), 0);
  const seen = new Set();
  const corners = [];
  const count = order ? order.length : triangles.length;
  for (let i = 0; i < count; ++i) {
    const [a, b, c] = triangles[order ? order[i] : i];
    const p = of[a], q = of[b], r = of[c];
    if (p === q || q === r || p === r) continue;
    // The same three clusters in any order make one key, exact below 2^53
    // (up to 200,000 clusters).
    const lo = Math.min(p, q, r), hi = Math.max(p, q, r);
    const key = (lo * n + (p + q + r - lo - hi)) * n + hi;
    if (seen.has(key)) continue;
    seen.add(key);
    corners.push(p, q, r);
  }
  return Uint32Array.from(corners);
}
