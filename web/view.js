// Draws a triangle mesh and its pins on a 2-D canvas. Mesh coordinates are
// drawn x to the right and y down (the server's pixel convention); the view
// fits a square around the rest shape's bounding box, so dragging does not
// rescale the picture.

const MARGIN = 0.05;          // fraction of the canvas left around the fitted square
export const PIN_RADIUS = 7;  // CSS pixels
const PIN_FADED_ALPHA = 0.3;  // opacity of pins drawn over an interpolated frame

export const COLORS = {
  background: '#f7f7f4',
  fill: '#4f7cac',
  wire: '#1d3557',
  pin: '#d62828',
  pinSelected: '#ffb703',
};

export class View {
  constructor(canvas) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.scale = 1;
    this.offset = [0, 0];
    this.bounds = null;
    this.ratio = 1;
  }

  /// Matches the canvas's pixel size to its CSS size (× devicePixelRatio).
  resize() {
    const rect = this.canvas.getBoundingClientRect();
    this.ratio = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(rect.width * this.ratio));
    const h = Math.max(1, Math.round(rect.height * this.ratio));
    if (this.canvas.width !== w || this.canvas.height !== h) {
      this.canvas.width = w;
      this.canvas.height = h;
    }
    this.fit(this.bounds);
  }

  /// Fits the box {min: [x, y], max: [x, y]} (mesh units) into the canvas.
  fit(bounds) {
    this.bounds = bounds;
    if (!bounds) return;
    const w = this.canvas.width / this.ratio;
    const h = this.canvas.height / this.ratio;
    // Fit a square around the box rather than the box itself, so that a long
    // thin shape keeps room on screen to be bent or turned.
    const side = Math.max(bounds.max[0] - bounds.min[0], bounds.max[1] - bounds.min[1], 1e-12);
    const centre = [(bounds.min[0] + bounds.max[0]) / 2, (bounds.min[1] + bounds.max[1]) / 2];
    this.scale = (Math.min(w, h) * (1 - 2 * MARGIN)) / side;
    this.offset = [w / 2 - centre[0] * this.scale, h / 2 - centre[1] * this.scale];
  }

  /// Mesh coordinates → CSS pixels in the canvas.
  toScreen(p) {
    return [p[0] * this.scale + this.offset[0], p[1] * this.scale + this.offset[1]];
  }

  /// CSS pixels in the canvas → mesh coordinates.
  toWorld(s) {
    return [(s[0] - this.offset[0]) / this.scale, (s[1] - this.offset[1]) / this.scale];
  }

  /// Draws the mesh (vertices #V×2, triangles #F×3) and the pins; with a
  /// `textured` drawer (texture.js) the mesh carries its picture instead of
  /// the flat fill. `fadedPins` draws the pins see-through, for a pose they
  /// do not hold (an interpolated frame).
  draw({ vertices, triangles, pins = [], selected = -1, wireframe = false, textured = null, fadedPins = false }) {
    const { ctx } = this;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = COLORS.background;
    ctx.fillRect(0, 0, this.canvas.width, this.canvas.height);
    if (!vertices || !triangles) return;
    ctx.setTransform(this.ratio, 0, 0, this.ratio, 0, 0);

    // One path for all triangles: a single fill avoids the hairline seams
    // that anti-aliasing leaves between separately filled triangles.
    const path = new Path2D();
    for (const [a, b, c] of triangles) {
      const pa = this.toScreen(vertices[a]);
      const pb = this.toScreen(vertices[b]);
      const pc = this.toScreen(vertices[c]);
      path.moveTo(pa[0], pa[1]);
      path.lineTo(pb[0], pb[1]);
      path.lineTo(pc[0], pc[1]);
      path.closePath();
    }
    if (textured) {
      ctx.setTransform(1, 0, 0, 1, 0, 0);
      const r = this.ratio;
      textured.draw(ctx, vertices, (p) => [(p[0] * this.scale + this.offset[0]) * r,
                                           (p[1] * this.scale + this.offset[1]) * r]);
      ctx.setTransform(r, 0, 0, r, 0, 0);
    } else {
      ctx.fillStyle = COLORS.fill;
      ctx.fill(path);
    }
    if (wireframe) {
      ctx.strokeStyle = COLORS.wire;
      ctx.lineWidth = 0.6;
      ctx.stroke(path);
    }

    ctx.globalAlpha = fadedPins ? PIN_FADED_ALPHA : 1;
    pins.forEach((pin, i) => {
      const [x, y] = this.toScreen(pin.target);
      ctx.beginPath();
      ctx.arc(x, y, PIN_RADIUS, 0, 2 * Math.PI);
      ctx.fillStyle = i === selected ? COLORS.pinSelected : COLORS.pin;
      ctx.fill();
      ctx.lineWidth = 2;
      ctx.strokeStyle = '#ffffff';
      ctx.stroke();
    });
    ctx.globalAlpha = 1;
  }
}

/// The bounding box of a #V×2 list of points.
export function boundsOf(vertices) {
  const min = [Infinity, Infinity];
  const max = [-Infinity, -Infinity];
  for (const [x, y] of vertices) {
    min[0] = Math.min(min[0], x); min[1] = Math.min(min[1], y);
    max[0] = Math.max(max[0], x); max[1] = Math.max(max[1], y);
  }
  return { min, max };
}

/// The triangle of `triangles` containing point p under `vertices`, with p's
/// barycentric coordinates, or null. O(#F) per call.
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
