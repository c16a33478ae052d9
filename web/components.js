// The parts of a mesh: its edge-connected components (what the server
// counts as `components`), and which of them no handle holds, which a
// deformation leaves where they are. No DOM.

/// Labels each vertex with its component: triangles sharing a vertex are in
/// one component. Returns {labels: Int32Array(#V), count}; a vertex of no
/// triangle gets -1 and counts for none. O(#V + #F) (union-find).
export function componentsOf(vertexCount, triangles) {
  const parent = Int32Array.from({ length: vertexCount }, (_, i) => i);
  const find = (v) => {
    while (parent[v] !== v) {
      parent[v] = parent[parent[v]];
      v = parent[v];
    }
    return v;
  };
  const used = new Uint8Array(vertexCount);
  for (const [a, b, c] of triangles) {
    used[a] = used[b] = used[c] = 1;
    parent[find(b)] = find(a);
    parent[find(c)] = find(a);
  }
  const labels = new Int32Array(vertexCount).fill(-1);
  const ids = new Map();
  for (let v = 0; v < vertexCount; v++) {
    if (!used[v]) continue;
    const root = find(v);
    if (!ids.has(root)) ids.set(root, ids.size);
    labels[v] = ids.get(root);
  }
  return { labels, count: ids.size };
}

/// How many components hold none of the vertices `held` (one vertex per
/// handle, or -1 for a handle on no vertex); 0 when nothing is held at all
/// (then nothing moves, and nothing stays behind). O(#held).
export function unheldCount({ labels, count }, held) {
  const reached = new Set(held.filter((v) => v >= 0 && labels[v] >= 0).map((v) => labels[v]));
  return reached.size ? count - reached.size : 0;
}
