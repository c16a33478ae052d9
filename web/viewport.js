// The map between mesh coordinates and the canvas's CSS pixels: one uniform
// scale and an offset, x to the right and y down in both (the server's pixel
// convention), and the view edits an editor makes to it: fit, zoom about a
// point, pan. No DOM.

const MARGIN = 0.05; // fraction of the shorter side left around the fitted square
/// How far the view may zoom out and in, as factors of the fitted scale.
export const ZOOM_RANGE = [1 / 20, 50];

export class Viewport {
  constructor() {
    this.scale = 1;       // CSS pixels per mesh unit
    this.offset = [0, 0]; // where the mesh origin is drawn, CSS pixels
    this.fitted = 1;      // the scale of the last fit, which the zoom range is relative to
  }

  /// Fits the box {min: [x, y], max: [x, y]} (mesh units) into an area of
  /// width × height CSS pixels, centred. It fits a square around the box
  /// rather than the box itself, so that a long thin shape keeps room on
  /// screen to be bent or turned; a box of no size is taken as 1e-12 wide.
  fitBox(bounds, width, height) {
    const side = Math.max(bounds.max[0] - bounds.min[0], bounds.max[1] - bounds.min[1], 1e-12);
    const centre = [(bounds.min[0] + bounds.max[0]) / 2, (bounds.min[1] + bounds.max[1]) / 2];
    this.scale = (Math.min(width, height) * (1 - 2 * MARGIN)) / side;
    this.fitted = this.scale;
    this.offset = [width / 2 - centre[0] * this.scale, height / 2 - centre[1] * this.scale];
  }

  /// Mesh coordinates → CSS pixels in the canvas.
  toScreen(p) {
    return [p[0] * this.scale + this.offset[0], p[1] * this.scale + this.offset[1]];
  }

  /// CSS pixels in the canvas → mesh coordinates.
  toWorld(s) {
    return [(s[0] - this.offset[0]) / this.scale, (s[1] - this.offset[1]) / this.scale];
  }

  /// Zooms by `factor` (> 1 in, < 1 out) about the screen point s, which
  /// keeps showing the same mesh point; the scale stays within ZOOM_RANGE
  /// of the fitted one. Returns the factor applied after that clamp.
  zoomAt(s, factor) {
    const world = this.toWorld(s);
    const [lo, hi] = ZOOM_RANGE;
    const scale = Math.min(hi * this.fitted, Math.max(lo * this.fitted, this.scale * factor));
    const applied = scale / this.scale;
    this.scale = scale;
    this.offset = [s[0] - world[0] * scale, s[1] - world[1] * scale];
    return applied;
  }

  /// Moves the picture by d = [dx, dy] CSS pixels.
  panBy(d) {
    this.offset = [this.offset[0] + d[0], this.offset[1] + d[1]];
  }

  /// After the area changed from `before` to `after` ([width, height], CSS
  /// pixels): keeps the mesh point at the centre of the area at its centre.
  keepCentre(before, after) {
    this.panBy([(after[0] - before[0]) / 2, (after[1] - before[1]) / 2]);
  }

  /// How the box {min, max} (mesh units) lies in an area of width × height
  /// CSS pixels: 'inside' (wholly), 'partly', or 'outside' (nothing of it).
  placeOf(bounds, width, height) {
    const a = this.toScreen(bounds.min);
    const b = this.toScreen(bounds.max);
    if (b[0] < 0 || b[1] < 0 || a[0] > width || a[1] > height) return 'outside';
    if (a[0] >= 0 && a[1] >= 0 && b[0] <= width && b[1] <= height) return 'inside';
    return 'partly';
  }
}
