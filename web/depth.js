// Which part of a shape is drawn over which where it overlaps itself: each
// pin has a depth, each triangle takes the depth of the pin nearest to its
// rest centroid, and triangles are drawn by increasing depth (larger on top;
// at equal depth the later triangle), the rule of the server's render
// `pin_depth`. No DOM.

/// Each triangle's depth: that of the pin whose rest point is nearest to the
/// triangle's rest centroid (the first of equally near ones); 0 for every
/// triangle when there are no pins.
///   rest       #V×2 rest positions
///   triangles  #F×3 vertex indices
///   points     #P×2 the pins' rest points
///   depths     #P   the pins' depths
/// @return Float64Array(#F). O(#F × #P).
export function triangleDepths(rest, triangles, points, depths) {
  const out = new Float64Array(triangles.length);
  if (!points.length) return out;
  for (let t = 0; t < triangles.length; ++t) {
    const [a, b, c] = triangles[t];
    const cx = (rest[a][0] + rest[b][0] + rest[c][0]) / 3;
    const cy = (rest[a][1] + rest[b][1] + rest[c][1]) / 3;
    let best = Infinity;
    for (let p = 0; p < points.length; ++p) {
      const d = (points[p][0] - cx) ** 2 + (points[p][1] - cy) ** 2;
      if (d < best) {
        best = d;
        out[t] = depths[p];
      }
    }
  }
  return out;
}

/// The order to draw triangles in: their indices by increasing depth, equal
/// depths in index order; null when every depth is the same (the triangles'
/// own order). O(#F log #F).
export function drawOrder(depths) {
  if (depths.every((d) => d === depths[0])) return null;
  const order = Uint32Array.from(depths.keys());
  return order.sort((i, j) => depths[i] - depths[j] || i - j);
}

/// The depth that puts pin `index` of `depths` above (`front`) or below all
/// the others: one past the others' largest or smallest depth, its own
/// when it is there already (so repeating the command changes nothing).
export function restackedDepth(depths, index, front) {
  const others = depths.filter((_, i) => i !== index);
  if (!others.length) return depths[index];
  if (front) {
    const top = Math.max(...others);
    return depths[index] > top ? depths[index] : top + 1;
  }
  const bottom = Math.min(...others);
  return depths[index] < bottom ? depths[index] : bottom - 1;
}
