// The draft of a large shape between the server's answers while a pin is
// dragged: the newest answer carried along by the pins' moves since the
// request it answered, with the rigid moving-least-squares deformation
// [Schaefer, McPhail & Warren 2006]. Each point x goes through the rotation
// and translation that best fit the pins' moves, weighted by 1/|p_i − x|²:
//
//   p* = Σ w_i p_i / Σ w_i,  q* likewise,  R = arg(Σ w_i conj(p_i − p*)(q_i − q*)),
//   f(x) = R (x − p*) + q*
//
// so near the dragged pin the shape follows the pointer, far from it the
// shape stays, and a pin that is still leaves its part where the answer put
// it. The next answer replaces the draft; once the pointer rests, the draft
// is that answer exactly. No DOM.

/// The warp that moves the points `from` (#P×2, the pins' targets of the
/// answered request) to `to` (the same pins now): a function (p, out) that
/// writes where the point p = [x, y] goes into `out` (a 2-array, which may
/// be p itself) and returns it, or null when no pin moved (the answer
/// itself is the draft). A point on a pin goes to that pin's new place;
/// with one pin, everything translates with it. O(#P) per point, and no
/// allocation: it runs for every displayed vertex on every frame.
export function draftWarp(from, to) {
  if (from.length !== to.length || from.length === 0) return null;
  if (from.every((p, i) => p[0] === to[i][0] && p[1] === to[i][1])) return null;
  const n = from.length;
  const px = Float64Array.from(from, (p) => p[0]);
  const py = Float64Array.from(from, (p) => p[1]);
  const qx = Float64Array.from(to, (q) => q[0]);
  const qy = Float64Array.from(to, (q) => q[1]);
  const w = new Float64Array(n);
  return (p, out) => {
    const x = p[0], y = p[1];
    let sum = 0;
    for (let i = 0; i < n; ++i) {
      const d = (px[i] - x) ** 2 + (py[i] - y) ** 2;
      if (d === 0) {
        out[0] = qx[i];
        out[1] = qy[i];
        return out;
      }
      w[i] = 1 / d;
      sum += w[i];
    }
    let pcx = 0, pcy = 0, qcx = 0, qcy = 0;
    for (let i = 0; i < n; ++i) {
      pcx += w[i] * px[i]; pcy += w[i] * py[i];
      qcx += w[i] * qx[i]; qcy += w[i] * qy[i];
    }
    pcx /= sum; pcy /= sum; qcx /= sum; qcy /= sum;
    // μ = Σ w conj(p̂) q̂; its direction is the best rotation.
    let re = 0, im = 0;
    for (let i = 0; i < n; ++i) {
      const ax = px[i] - pcx, ay = py[i] - pcy;
      const bx = qx[i] - qcx, by = qy[i] - qcy;
      re += w[i] * (ax * bx + ay * by);
      im += w[i] * (ax * by - ay * bx);
    }
    const norm = Math.hypot(re, im);
    const c = norm > 0 ? re / norm : 1;
    const s = norm > 0 ? im / norm : 0;
    const dx = x - pcx, dy = y - pcy;
    out[0] = c * dx - s * dy + qcx;
    out[1] = s * dx + c * dy + qcy;
    return out;
  };
}
