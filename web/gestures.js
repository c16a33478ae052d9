// Moving the view of the canvas: the wheel zooms about the pointer, two
// fingers pinch-zoom and pan, and the middle button or Space+drag pans. The
// listeners go on the canvas before the page's own, and take the events
// they use (stopImmediatePropagation), so that the page's handlers see only
// the edits: a click, a drag, a modified wheel.
import { distance } from './geometry.js';

const WHEEL_ZOOM = 0.0015; // zoom factor per wheel pixel, as an exponent: e^(−deltaY × this)
const LINE_PX = 16;        // pixels of a wheel delta given in lines

/// Whether an event comes from a place where Space types or presses.
const inForm = (target) => Boolean(target && target.closest && target.closest('input, select, textarea, button'));

/// The wheel's vertical delta in pixels (deltaMode lines and pages too).
export const wheelPixels = (event) =>
  event.deltaY * (event.deltaMode === 1 ? LINE_PX : event.deltaMode === 2 ? 400 : 1);

export class ViewGestures {
  /// `view` is a View (view.js); `onChange()` redraws after a view change;
  /// `onPinch()` tells the page that two fingers took over the canvas, so
  /// that it drops the drag the first finger started; `enabled()` says
  /// whether there is anything to move.
  constructor(canvas, view, { onChange, onPinch = () => {}, enabled = () => true }) {
    this.canvas = canvas;
    this.view = view;
    this.onChange = onChange;
    this.onPinch = onPinch;
    this.enabled = enabled;
    this.space = false;     // Space held
    this.pan = null;        // {pointerId, last: [x, y]}
    this.touches = new Map(); // pointerId → [x, y], the fingers down
    this.pinch = null;      // {distance, mid}
    canvas.addEventListener('wheel', (e) => this.wheel(e), { passive: false });
    canvas.addEventListener('pointerdown', (e) => this.down(e));
    canvas.addEventListener('pointermove', (e) => this.move(e));
    for (const type of ['pointerup', 'pointercancel']) canvas.addEventListener(type, (e) => this.up(e));
    window.addEventListener('keydown', (e) => {
      if (e.code !== 'Space' || inForm(e.target) || e.ctrlKey || e.metaKey || e.altKey) return;
      e.preventDefault(); // no page scroll
      this.space = true;
      this.cursor();
    });
    window.addEventListener('keyup', (e) => {
      if (e.code !== 'Space') return;
      this.space = false;
      this.cursor();
    });
    window.addEventListener('blur', () => { this.space = false; this.cursor(); });
  }

  /// Captures the pointer, so that a drag past the canvas's edge goes on;
  /// a pointer that has gone meanwhile is left uncaptured.
  capture(pointerId) {
    try {
      this.canvas.setPointerCapture(pointerId);
    } catch {
      // NotFoundError: the pointer is no longer active
    }
  }

  position(event) {
    const r = this.canvas.getBoundingClientRect();
    return [event.clientX - r.left, event.clientY - r.top];
  }

  cursor() {
    this.canvas.classList.toggle('can-pan', this.space && !this.pan);
    this.canvas.classList.toggle('panning', Boolean(this.pan));
  }

  /// A plain wheel zooms about the pointer; Alt or Shift with it is the
  /// page's (turning a pin), and Ctrl with it is a touchpad's pinch, which
  /// zooms too.
  wheel(event) {
    if (!this.enabled() || event.altKey || event.shiftKey) return;
    const dy = wheelPixels(event);
    if (dy === 0) return;
    event.preventDefault();
    event.stopImmediatePropagation();
    this.view.zoomBy(this.position(event), Math.exp(-dy * WHEEL_ZOOM));
    this.onChange();
  }

  down(event) {
    if (!this.enabled()) return;
    const p = this.position(event);
    if (event.pointerType === 'touch') {
      this.touches.set(event.pointerId, p);
      if (this.touches.size === 2) {
        const [a, b] = [...this.touches.values()];
        this.pinch = { distance: Math.max(1, distance(a, b)), mid: [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2] };
        this.capture(event.pointerId);
        this.onPinch();
        event.stopImmediatePropagation();
        return;
      }
    }
    if (event.button === 1 || (event.button === 0 && this.space)) {
      event.preventDefault(); // no autoscroll on the middle button
      event.stopImmediatePropagation();
      this.pan = { pointerId: event.pointerId, last: p };
      this.capture(event.pointerId);
      this.cursor();
    }
  }

  move(event) {
    const p = this.position(event);
    if (this.pinch && this.touches.has(event.pointerId)) {
      event.stopImmediatePropagation();
      this.touches.set(event.pointerId, p);
      const [a, b] = [...this.touches.values()];
      const mid = [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2];
      const d = Math.max(1, distance(a, b));
      this.view.pan([mid[0] - this.pinch.mid[0], mid[1] - this.pinch.mid[1]]);
      this.view.zoomBy(mid, d / this.pinch.distance);
      this.pinch = { distance: d, mid };
      this.onChange();
      return;
    }
    if (this.pan && event.pointerId === this.pan.pointerId) {
      event.stopImmediatePropagation();
      this.view.pan([p[0] - this.pan.last[0], p[1] - this.pan.last[1]]);
      this.pan.last = p;
      this.onChange();
    }
  }

  up(event) {
    const wasPinch = Boolean(this.pinch) && this.touches.has(event.pointerId);
    this.touches.delete(event.pointerId);
    if (wasPinch) {
      event.stopImmediatePropagation();
      if (this.touches.size < 2) this.pinch = null;
      return;
    }
    if (this.pan && event.pointerId === this.pan.pointerId) {
      event.stopImmediatePropagation();
      this.pan = null;
      this.cursor();
    }
  }
}
