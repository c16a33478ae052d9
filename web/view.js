// Draws a triangle mesh and its handles (pins and bones) on a 2-D canvas. Mesh coordinates are
// drawn x to the right and y down (the server's pixel convention). The view
// is fitted to a shape when it opens and on F; after that it stays where the
// user zoomed and panned it (a drag never moves it), and a resize keeps its
// centre. Until the user moves it, a resize fits it again.
import { Viewport } from './viewport.js';

export const PIN_RADIUS = 7;  // CSS pixels
export const BONE_WIDTH = 7;  // CSS pixels, the thick segment of a bone
export const BONE_END_RADIUS = 6; // CSS pixels
export const RING_RADIUS = 24; // CSS pixels, the turning ring round the selected pin
const PIN_FADED_ALPHA = 0.3;  // opacity of pins drawn over an interpolated frame

export const COLORS = {
  background: '#f7f7f4',
  fill: '#4f7cac',
  wire: '#1d3557',
  pin: '#d62828',
  pinSelected: '#ffb703',
  bone: '#2a9d8f',
  outline: '#ffffff',
  tick: '#1b1b1b',
  ring: '#1b1b1b',
};

const BACKGROUND_RGB = [1, 3, 5].map((i) => parseInt(COLORS.background.slice(i, i + 2), 16));

/// A Viewport (toScreen, toWorld, scale) that draws on its canvas.
export class View extends Viewport {
  constructor(canvas) {
    super();
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.bounds = null;
    this.ratio = 1;
    this.size = [0, 0];     // CSS pixels
    this.userMoved = false; // zoomed or panned since the last fit
  }

  /// The canvas's size in CSS pixels, [width, height].
  get area() { return [this.canvas.width / this.ratio, this.canvas.height / this.ratio]; }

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
    const before = this.size;
    this.size = [rect.width, rect.height];
    if (this.userMoved) this.keepCentre(before, this.size);
    else this.fit(this.bounds);
  }

  /// Fits the box {min: [x, y], max: [x, y]} (mesh units) into the canvas,
  /// and again after each resize until the user zooms or pans (see
  /// Viewport.fitBox).
  fit(bounds) {
    this.bounds = bounds;
    this.userMoved = false;
    if (!bounds) return;
    this.fitBox(bounds, ...this.area);
  }

  /// Zooms by `factor` about the screen point s (CSS pixels); see Viewport.zoomAt.
  zoomBy(s, factor) {
    this.userMoved = true;
    return this.zoomAt(s, factor);
  }

  /// Pans by d (CSS pixels).
  pan(d) {
    this.userMoved = true;
    this.panBy(d);
  }

  /// Draws the mesh (vertices #V×2, triangles #F×3) and the handles; with a
  /// `textured` drawer (texture.js) the mesh carries its picture instead of
  /// the flat fill.
  ///   pins      [{target, rotate}], drawn as dots; `ticks` adds a tick
  ///             turned by `rotate` degrees (clockwise on screen, 0 = up)
  ///   bones     [{from, to}], drawn as thick segments with end dots
  ///   selected  null | {kind: 'pin', index} | {kind: 'bone', index, end}
  ///   draft     null | {from, to}: a bone being drawn (dashed)
  ///   ring      whether the selected pin has its turning ring (a method
  ///             that turns pins), with a knob at its rotation
  /// `fadedPins` draws the handles see-through, for a pose they do not hold
  /// (an interpolated frame); `fadedBones` draws the bones so, for a method
  /// that does not use them. `coarse` (while dragging) lets the textured
  /// drawer draw a large mesh's display mesh, through `warp` (draft.js)
  /// when one is given. Returns what the shape's picture was drawn from, an
  /// object that changes whenever the picture does (null with no shape).
  draw({ vertices, triangles, pins = [], bones = [], selected = null, draft = null, ticks = false, ring = false,
         wireframe = false, textured = null, fadedPins = false, fadedBones = false, coarse = false,
         warp = null }) {
    const { ctx } = this;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = COLORS.background;
    ctx.fillRect(0, 0, this.canvas.width, this.canvas.height);
    if (!vertices || !triangles) return null;
    ctx.setTransform(this.ratio, 0, 0, this.ratio, 0, 0);
    let shown = vertices; // what the shape's picture was drawn from

    // One path for all triangles: a single fill avoids the hairline seams
    // that anti-aliasing leaves between separately filled triangles. O(#F),
    // so a textured shape builds it only for the wireframe.
    let path = null;
    if (!textured || wireframe) {
      path = new Path2D();
      for (const [a, b, c] of triangles) {
        const pa = this.toScreen(vertices[a]);
        const pb = this.toScreen(vertices[b]);
        const pc = this.toScreen(vertices[c]);
        path.moveTo(pa[0], pa[1]);
        path.lineTo(pb[0], pb[1]);
        path.lineTo(pc[0], pc[1]);
        path.closePath();
      }
    }
    if (textured) {
      ctx.setTransform(1, 0, 0, 1, 0, 0);
      const r = this.ratio;
      shown = textured.draw(ctx, vertices, { scale: this.scale * r, offset: [this.offset[0] * r, this.offset[1] * r] },
                            { coarse, background: BACKGROUND_RGB, warp });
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

    const isSelected = (kind, index, end) =>
      selected && selected.kind === kind && selected.index === index && (end === undefined || selected.end === end);
    ctx.save(); // the handles' line caps and alpha stay with them
    const handleAlpha = fadedPins ? PIN_FADED_ALPHA : 1;
    ctx.globalAlpha = fadedPins || fadedBones ? PIN_FADED_ALPHA : 1;
    bones.forEach((bone, i) => this.drawBone(bone, isSelected('bone', i, 'from'), isSelected('bone', i, 'to')));
    if (draft) {
      ctx.globalAlpha = 1;
      this.drawBone(draft, false, false, true);
    }
    ctx.globalAlpha = handleAlpha;
    pins.forEach((pin, i) => {
      const [x, y] = this.toScreen(pin.target);
      ctx.beginPath();
      ctx.arc(x, y, PIN_RADIUS, 0, 2 * Math.PI);
      ctx.fillStyle = isSelected('pin', i) ? COLORS.pinSelected : COLORS.pin;
      ctx.fill();
      ctx.lineWidth = 2;
      ctx.strokeStyle = COLORS.outline;
      ctx.stroke();
      if (ticks) { // the handle's orientation: up at rest, turned with it
        const a = ((pin.rotate || 0) - 90) * Math.PI / 180;
        ctx.beginPath();
        ctx.moveTo(x, y);
        ctx.lineTo(x + (PIN_RADIUS + 6) * Math.cos(a), y + (PIN_RADIUS + 6) * Math.sin(a));
        ctx.lineWidth = 2.5;
        ctx.lineCap = 'round';
        ctx.strokeStyle = COLORS.tick;
        ctx.stroke();
      }
    });
    if (ring && selected && selected.kind === 'pin' && pins[selected.index]) this.drawRing(pins[selected.index]);
    ctx.restore();
    return shown;
  }

  /// The turning ring round a pin: a circle with a knob where the pin's
  /// tick points (up at rest, clockwise on screen as it turns).
  drawRing(pin) {
    const { ctx } = this;
    const [x, y] = this.toScreen(pin.target);
    ctx.globalAlpha = 1;
    ctx.setLineDash([]);
    ctx.beginPath();
    ctx.arc(x, y, RING_RADIUS, 0, 2 * Math.PI);
    ctx.lineWidth = 4;
    ctx.strokeStyle = COLORS.outline;
    ctx.stroke();
    ctx.lineWidth = 2;
    ctx.strokeStyle = COLORS.ring;
    ctx.stroke();
    const a = ((pin.rotate || 0) - 90) * Math.PI / 180;
    ctx.beginPath();
    ctx.arc(x + RING_RADIUS * Math.cos(a), y + RING_RADIUS * Math.sin(a), 5, 0, 2 * Math.PI);
    ctx.fillStyle = COLORS.pinSelected;
    ctx.fill();
    ctx.lineWidth = 1.5;
    ctx.strokeStyle = COLORS.ring;
    ctx.stroke();
  }

  /// One bone: a thick segment from `from` to `to` with a dot at each end
  /// (the `from` end, its rest point, drawn larger).
  drawBone({ from, to }, fromSelected, toSelected, dashed = false) {
    const { ctx } = this;
    const a = this.toScreen(from);
    const b = this.toScreen(to);
    ctx.lineCap = 'round';
    ctx.setLineDash(dashed ? [8, 6] : []);
    ctx.beginPath();
    ctx.moveTo(a[0], a[1]);
    ctx.lineTo(b[0], b[1]);
    ctx.strokeStyle = COLORS.outline;
    ctx.lineWidth = BONE_WIDTH + 3;
    ctx.stroke();
    ctx.strokeStyle = COLORS.bone;
    ctx.lineWidth = BONE_WIDTH;
    ctx.stroke();
    ctx.setLineDash([]);
    for (const [p, chosen, r] of [[a, fromSelected, BONE_END_RADIUS + 1], [b, toSelected, BONE_END_RADIUS]]) {
      ctx.beginPath();
      ctx.arc(p[0], p[1], r, 0, 2 * Math.PI);
      ctx.fillStyle = chosen ? COLORS.pinSelected : COLORS.bone;
      ctx.fill();
      ctx.lineWidth = 2;
      ctx.strokeStyle = COLORS.outline;
      ctx.stroke();
    }
  }
}
