// The map between mesh coordinates and the canvas's CSS pixels: one uniform
// scale and an offset, x to the right and y down in both (the server's pixel
// convention). No DOM.

const MARGIN = 0.05; // fraction of the shorter side left around the fitted square

export class Viewport {
  constructor() {
    this.scale = 1;       // CSS pixels per mesh unit
    this.offset = [0, 0]; // where the mesh origin is drawn, CSS pixels
  }

  /// Fits the box {min: [x, y], max: [x, y]} (mesh units) into an area of
  /// width × height CSS pixels, centred. It fits a square around the box
  /// rather than the box itself, so that a long thin shape keeps room on
  /// screen to be bent or turned; a box of no size is taken as 1e-12 wide.
  fitBox(bounds, width, height) {
    const side = Math.max(bounds.max[0] - bounds.min[0], bounds.max[1] - bounds.min[1], 1e-12);
    const centre = [(bounds.min[0] + bounds.max[0]) / 2, (bounds.min[1] + bounds.max[1]) / 2];
    this.scale = (Math.min(width, height) * (1 - 2 * MARGIN)) / side;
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
}
