// The keyframe strip under the canvas: "Key" stores the pose on screen as
// the shape's next key (a stored pose on the server, keyframes.js), the
// strip shows the keys in order and selects one (which shows its pose),
// Play runs through them until Stop, and "Frames (ZIP)" downloads the
// animation as one PNG a frame in a zip made here (zip.js).
//
// The frames between neighbouring keys come from the server's ARAP
// interpolation (POST /interpolate, one request a segment) and are kept
// until the keys or the frames per segment change. Frames are shown one
// after the other, none skipped, at PLAY_FPS.
//
// The page is the host: shape() is {id, name, triangles, textured} or null;
// pose() is the pose on screen (#V×2); show(vertices) puts a frame on the
// canvas; leave() goes back to the handles' pose; busy(text) and
// details(text) speak on the page; error(err) shows a failure.
import * as api from './api.js';
import { animationKey, frameNames, keyNames, nextKeyName, segments } from './keyframes.js';
import { boundsOf } from './geometry.js';
import { View } from './view.js';
import { download } from './export.js';
import { zipStore } from './zip.js';

const PLAY_FPS = 24;
const THUMB_SIZE = [56, 40]; // CSS pixels of a key's picture in the strip
const FRAME_SIZE = 480;      // pixels a side of a downloaded frame

/// Draws `vertices` of the shape into a View on `canvas`, fitted to `bounds`,
/// without handles (ratio 1: the canvas's own pixels).
function drawPose(canvas, shape, vertices, bounds) {
  const view = new View(canvas);
  view.ratio = 1;
  view.fit(bounds);
  view.draw({ vertices, triangles: shape.triangles, textured: shape.textured });
}

const pngOf = (canvas) => new Promise((resolve, reject) =>
  canvas.toBlob((blob) => (blob ? resolve(blob) : reject(new Error('the frame could not be drawn'))), 'image/png'));

export class Timeline {
  /// `el`: {add, play, remove, zip, frames (number input), strip (list)}.
  constructor(el, host) {
    this.el = el;
    this.host = host;
    this.keys = [];        // [{name, vertices}], in order
    this.selected = -1;    // index of the selected key, or -1
    this.frames = null;    // {key: animationKey, frames: [#V×2]} for the keys as they are
    this.timer = null;     // the next frame's timeout while playing
    this.frame = 0;        // the frame on screen while playing
    this.generation = 0;   // bumped by reset(), so that answers for another shape are dropped
    el.add.addEventListener('click', () => this.addKey().catch((err) => host.error(err)));
    el.remove.addEventListener('click', () => this.removeKey().catch((err) => host.error(err)));
    el.play.addEventListener('click', () => (this.playing ? this.stopAndLeave() : this.play().catch((err) => {
      this.stopAndLeave();
      host.error(err);
    })));
    el.zip.addEventListener('click', () => this.downloadZip().catch((err) => host.error(err)));
    el.frames.addEventListener('change', () => { this.frames = null; });
    this.update();
  }

  get playing() { return this.timer !== null; }

  /// Frames per segment, from the input (2 to 120).
  get perSegment() { return Math.min(120, Math.max(2, Math.round(Number(this.el.frames.value) || 12))); }

  /// Forgets the keys (another shape is open) and reads the new shape's keys
  /// from the server: its stored poses named key-<n>. O(#keys) requests.
  async reset(shape) {
    this.stop();
    const generation = ++this.generation;
    this.keys = [];
    this.selected = -1;
    this.frames = null;
    this.update();
    if (!shape) return;
    const names = keyNames(await api.listPoses(shape.id));
    const keys = [];
    for (const name of names) keys.push({ name, vertices: (await api.getPose(shape.id, name)).vertices });
    if (generation !== this.generation) return;
    this.keys = keys;
    this.update();
  }

  /// Stores the pose on screen as a new key after the others, and selects it.
  async addKey() {
    const shape = this.host.shape();
    if (!shape) return;
    const generation = this.generation;
    const vertices = this.host.pose();
    const name = nextKeyName(this.keys.map((k) => k.name));
    await api.storePose(shape.id, name, vertices);
    if (generation !== this.generation) return;
    this.keys.push({ name, vertices });
    this.selected = this.keys.length - 1;
    this.frames = null;
    this.update();
    this.host.busy(`Key ${this.keys.length} stored (${name}).`);
  }

  /// Deletes the selected key, here and on the server.
  async removeKey() {
    const shape = this.host.shape();
    const key = this.keys[this.selected];
    if (!shape || !key) return;
    this.stop();
    await api.deletePose(shape.id, key.name);
    const index = this.keys.indexOf(key);
    if (index < 0) return;
    this.keys.splice(index, 1);
    this.selected = Math.min(index, this.keys.length - 1);
    this.frames = null;
    this.update();
    if (this.keys[this.selected]) this.host.show(this.keys[this.selected].vertices);
    else this.host.leave();
  }

  /// Selects key i and shows its pose.
  select(i) {
    this.stop();
    this.selected = i;
    this.update();
    this.host.show(this.keys[i].vertices);
  }

  /// The animation's frames, from the server unless the keys are as they
  /// were for the last ones.
  async ensureFrames() {
    const shape = this.host.shape();
    const key = animationKey(this.keys, this.perSegment);
    if (this.frames && this.frames.key === key) return this.frames.frames;
    const generation = this.generation;
    const frames = [];
    const t0 = performance.now();
    for (const s of segments(this.keys, this.perSegment)) {
      const r = await api.interpolate(shape.id, { from: { pose: s.from }, to: { pose: s.to }, t: s.times, method: 'arap' });
      frames.push(...r.frames.map((f) => f.vertices));
    }
    if (generation !== this.generation) throw new Error('another shape was opened meanwhile');
    this.frames = { key, frames };
    this.host.details(`Animation: ${frames.length} frames by ARAP interpolation, ` +
                      `${this.keys.length - 1} segments · ${(performance.now() - t0).toFixed(0)} ms`);
    return frames;
  }

  /// Plays the keys in order, from the first, again and again until Stop.
  async play() {
    if (this.keys.length < 2 || this.playing) return;
    this.timer = 0; // playing, while the frames come
    this.update();
    const frames = await this.ensureFrames();
    if (!this.playing) return; // stopped meanwhile
    this.frame = 0;
    const step = () => {
      this.host.show(frames[this.frame]);
      this.frame = (this.frame + 1) % frames.length;
      this.timer = setTimeout(step, 1000 / PLAY_FPS);
    };
    step();
  }

  /// Stops playing, leaving the frame on screen.
  stop() {
    if (this.timer === null) return;
    clearTimeout(this.timer);
    this.timer = null;
    this.update();
  }

  stopAndLeave() {
    this.stop();
    this.host.leave();
  }

  /// Downloads the animation's frames as PNGs in a zip, all framed alike:
  /// the box of every frame fitted into FRAME_SIZE².
  async downloadZip() {
    const shape = this.host.shape();
    if (!shape || this.keys.length < 2) return;
    const frames = await this.ensureFrames();
    const canvas = document.createElement('canvas');
    canvas.width = canvas.height = FRAME_SIZE;
    const bounds = boundsOf(frames.flat());
    const names = frameNames(frames.length);
    const files = [];
    for (let i = 0; i < frames.length; i++) {
      this.host.busy(`Drawing frame ${i + 1} of ${frames.length}…`);
      drawPose(canvas, shape, frames[i], bounds);
      files.push({ name: names[i], data: new Uint8Array(await (await pngOf(canvas)).arrayBuffer()) });
    }
    download(new Blob([zipStore(files)], { type: 'application/zip' }), `${shape.name}-frames.zip`);
    this.host.busy(`${frames.length} frames downloaded as PNGs in a zip.`);
  }

  /// Brings the strip and the buttons up to date with the keys.
  update() {
    const { el } = this;
    const shape = this.host.shape();
    el.add.disabled = !shape;
    el.remove.disabled = !this.keys[this.selected];
    el.play.disabled = this.keys.length < 2;
    el.zip.disabled = this.keys.length < 2;
    el.play.querySelector('.icon').textContent = this.playing ? '■' : '▶';
    el.play.querySelector('.wide').textContent = this.playing ? ' Stop' : ' Play';
    el.play.setAttribute('aria-label', this.playing ? 'Stop' : 'Play');
    el.play.setAttribute('aria-pressed', String(this.playing));
    // One frame for all the keys' pictures, so that the strip shows how the shape moves.
    const bounds = boundsOf(this.keys.flatMap((k) => k.vertices));
    el.strip.replaceChildren(...this.keys.map((k, i) => this.keyItem(k, i, shape, bounds)));
  }

  /// One key in the strip: a button with the key's pose drawn small (fitted to `bounds`) and its number.
  keyItem(key, i, shape, bounds) {
    const item = document.createElement('li');
    const button = document.createElement('button');
    button.type = 'button';
    button.className = 'key';
    button.setAttribute('aria-pressed', String(i === this.selected));
    button.title = `Key ${i + 1} (${key.name}): show its pose`;
    const thumb = document.createElement('canvas');
    [thumb.width, thumb.height] = THUMB_SIZE.map((x) => x * (window.devicePixelRatio || 1));
    if (shape) drawPose(thumb, shape, key.vertices, bounds);
    const label = document.createElement('span');
    label.textContent = String(i + 1);
    button.append(thumb, label);
    button.addEventListener('click', () => this.select(i));
    item.append(button);
    return item;
  }
}
