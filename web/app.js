// The drag page: wires the controls, the canvas and the API together.
//
// Requests are serialised by `Latest` (latest.js): at most one deform and
// one interpolation request are in flight, and whatever the pointer or the
// slider did meanwhile is folded into the next one, so the newest position
// always wins and a slow server never builds up a queue.
//
// The page shows either the pose of the pins (`mode` 'drag') or a frame
// between the stored poses A and B (`mode` 'blend', while the slider is in
// use); touching the pins goes back to the pins' pose.
import * as api from './api.js';
import { History } from './state.js';
import { Latest } from './latest.js';
import { METHODS, methodById } from './methods.js';
import { View, boundsOf, locate, PIN_RADIUS } from './view.js';
import { download, meshToObj, meshToJson } from './export.js';
import { TexturedMesh } from './texture.js';

const $ = (id) => document.getElementById(id);
const el = {
  shape: $('shape'), file: $('file'), density: $('density'), wireframe: $('wireframe'),
  method: $('method'),
  storeA: $('store-a'), storeB: $('store-b'), blendT: $('blend-t'), blendTValue: $('blend-t-value'),
  blendMethod: $('blend-method'), poseInfo: $('pose-info'),
  undo: $('undo'), redo: $('redo'), reset: $('reset'), clear: $('clear'),
  savePng: $('save-png'), saveObj: $('save-obj'), saveJson: $('save-json'),
  canvas: $('canvas'), stage: document.querySelector('.stage'),
  weightsPanel: $('weights-panel'), weightsHandle: $('weights-handle'),
  weightsShow: $('weights-show'), weightsImg: $('weights-img'),
  progress: $('progress'), status: $('status'), error: $('error'),
};

const KEY_STEP = 4; // CSS pixels an arrow key moves the selected pin

const page = {
  shape: null,      // {id, name, rest: #V×2, triangles: #F×3, textured: TexturedMesh | null}
  vertices: null,   // the pose on screen, #V×2
  posed: null,      // the pose of the pins (the last deform answer), #V×2
  mode: 'drag',     // 'drag': `vertices` is `posed`; 'blend': a frame between poses A and B
  poses: { A: null, B: null }, // the poses stored for this shape, #V×2 each
  pins: [],         // [{vertex, rest: [x, y], target: [x, y]}]
  selected: -1,
  dragging: -1,
  method: METHODS[0],
  prepared: null,   // key of the set-up and pin set the server is prepared for
  updates: 0,       // poses drawn (deformed or interpolated), for tests and diagnostics
};
const history = new History();
const view = new View(el.canvas);

// ---- messages ---------------------------------------------------------------

/// Shows `err` in the alert; `source` names what failed, so that a later
/// success of the same kind can take the message down again.
function showError(err, source = '') {
  const code = err && err.code ? ` (${err.code})` : '';
  el.error.textContent = `Error${code}: ${err && err.message ? err.message : String(err)}`;
  el.error.dataset.source = source;
  el.error.hidden = false;
}

function clearError(source) {
  if (source !== undefined && el.error.dataset.source !== source) return;
  el.error.hidden = true;
  el.error.textContent = '';
  el.error.dataset.source = '';
}

const setStatus = (text) => { el.status.textContent = text; };
// Times below 0.1 ms (MLS, linear blends) keep a third decimal, so they do not all read 0.00.
const ms = (x) => (typeof x === 'number' ? `${x.toFixed(x < 0.1 ? 3 : 2)} ms` : '–');

// ---- drawing ----------------------------------------------------------------

function redraw() {
  if (!page.shape) {
    view.draw({});
    return;
  }
  view.draw({
    vertices: page.vertices,
    triangles: page.shape.triangles,
    pins: page.pins,
    selected: page.selected,
    fadedPins: page.mode === 'blend', // the pins do not hold an interpolated frame
    wireframe: el.wireframe.checked,
    textured: page.shape.textured,
  });
}

function updateButtons() {
  el.undo.disabled = !history.canUndo;
  el.redo.disabled = !history.canRedo;
  const hasShape = Boolean(page.shape);
  for (const b of [el.reset, el.clear, el.savePng, el.saveObj, el.saveJson, el.storeA, el.storeB]) {
    b.disabled = !hasShape;
  }
  updatePoseControls();
}

function updatePoseControls() {
  const { A, B } = page.poses;
  el.blendT.disabled = !(A && B);
  el.blendMethod.disabled = !(A && B);
  el.blendTValue.textContent = Number(el.blendT.value).toFixed(2);
  el.poseInfo.textContent = A && B ? 'Poses A and B stored: move the slider to blend.'
    : A ? 'Pose A stored; store pose B to blend.'
    : B ? 'Pose B stored; store pose A to blend.'
    : 'Store poses A and B to blend between them.';
}

/// Shows the pins' pose again after an interpolated frame.
function leaveBlend() {
  if (page.mode !== 'blend') return;
  page.mode = 'drag';
  page.vertices = page.posed;
  redraw();
}

// ---- talking to the server ----------------------------------------------------

function requestUpdate() {
  leaveBlend();
  deformer.request();
}

function onProgress(fraction) {
  el.progress.hidden = false;
  el.progress.value = fraction;
  setStatus(`Computing weights… ${Math.round(fraction * 100)} %`);
}

function fillWeightHandles(count) {
  const previous = el.weightsHandle.value;
  el.weightsHandle.replaceChildren(...Array.from({ length: count }, (_, j) => new Option(`${j + 1}`, String(j))));
  if (previous && Number(previous) < count) el.weightsHandle.value = previous;
}

/// One deform request (and the set-up it needs) for the pins as they are now.
async function deformOnce() {
  const { shape, method } = page;
  if (!shape) return;
  const pins = page.pins.map((p) => ({ ...p, target: [...p.target] }));
  if (pins.length === 0) {
    page.posed = shape.rest;
    if (page.mode !== 'drag') return;
    page.vertices = page.posed;
    page.updates++;
    redraw();
    setStatus('No pins: the rest shape. Click the shape to add one.');
    return;
  }
  const key = `${shape.id}|${method.setup}|${pins.map((p) => p.vertex).join(',')}`;
  const t0 = performance.now();
  let setup = '';
  if (key !== page.prepared) {
    page.prepared = null;
    await method.prepare(shape.id, pins, onProgress);
    el.progress.hidden = true;
    page.prepared = key;
    if (method.hasWeights) fillWeightHandles(pins.length);
    setup = ` · set-up ${ms(performance.now() - t0)}`;
  }
  const t1 = performance.now();
  const result = await method.deform(shape.id, pins);
  const roundTrip = performance.now() - t1;
  if (shape !== page.shape) return; // the user switched shapes meanwhile
  page.posed = result.vertices;
  clearError('deform');
  if (page.mode !== 'drag') return; // the slider took over meanwhile
  page.vertices = page.posed;
  page.updates++;
  redraw();
  const timing = result.timing || {};
  const parts = [result.detail, typeof timing.solve === 'number' ? `solve ${ms(timing.solve)}` : '',
                 `server ${ms(timing.total)}`, `round trip ${ms(roundTrip)}`].filter(Boolean);
  setStatus(`${method.short}: ${parts.join(' · ')}${setup}`);
}

const deformer = new Latest(deformOnce, (err) => {
  page.prepared = null;
  el.progress.hidden = true;
  showError(err, 'deform');
});

// ---- poses A and B ------------------------------------------------------------

/// Stores the pose on screen as the shape's pose `name` ('A' or 'B').
async function storePose(name) {
  const { shape } = page;
  if (!shape) return;
  clearError();
  const vertices = page.vertices;
  try {
    await api.storePose(shape.id, name, vertices);
  } catch (err) {
    showError(err);
    return;
  }
  if (shape !== page.shape) return;
  page.poses[name] = vertices;
  updatePoseControls();
  setStatus(`Pose ${name} stored (${vertices.length} vertices).`);
  if (page.mode === 'blend') blender.request(); // the frame on screen is out of date
}

/// One interpolation request for the slider's t and method as they are now.
async function blendOnce() {
  const { shape } = page;
  if (!shape || page.mode !== 'blend' || !page.poses.A || !page.poses.B) return;
  const t = Number(el.blendT.value);
  const method = el.blendMethod.value;
  const t0 = performance.now();
  const r = await api.interpolate(shape.id, { from: { pose: 'A' }, to: { pose: 'B' }, t, method });
  const roundTrip = performance.now() - t0;
  if (shape !== page.shape || page.mode !== 'blend') return;
  clearError('blend');
  page.vertices = r.frames[0].vertices;
  page.updates++;
  redraw();
  const label = el.blendMethod.selectedOptions[0].textContent;
  const timing = r.timing_ms || {};
  setStatus(`${label[0].toUpperCase()}${label.slice(1)}, t = ${t.toFixed(2)}: per frame ${ms(timing.per_frame)}` +
            ` · precompute ${ms(timing.precompute)} · server ${ms(timing.total)} · round trip ${ms(roundTrip)}`);
}

const blender = new Latest(blendOnce, (err) => showError(err, 'blend'));

function requestBlend() {
  if (!page.poses.A || !page.poses.B) return;
  page.mode = 'blend';
  blender.request();
}

// ---- shapes -----------------------------------------------------------------

async function refreshShapes(selectId) {
  const shapes = await api.listShapes();
  el.shape.replaceChildren(...shapes.map((s) =>
    new Option(`${s.name || s.id.slice(0, 8)} (${s.vertex_count} vertices)`, s.id)));
  const pick = shapes.find((s) => s.id === selectId) || shapes.find((s) => s.name === 'sample-bar') || shapes[0];
  if (pick) el.shape.value = pick.id;
  return pick ? pick.id : null;
}

async function loadShape(id) {
  const body = await api.getShape(id);
  let textured = null;
  if (body.image) {
    const picture = await api.shapeImage(id);
    textured = new TexturedMesh();
    textured.setMesh(picture, body.mesh.vertices, body.mesh.triangles);
  }
  page.shape = { id: body.id, name: body.name || body.id, rest: body.mesh.vertices,
                 triangles: body.mesh.triangles, textured };
  page.vertices = page.shape.rest;
  page.posed = page.shape.rest;
  page.mode = 'drag';
  page.poses = { A: null, B: null }; // poses belong to a shape
  el.blendT.value = '0';
  page.pins = [];
  page.selected = -1;
  page.prepared = null;
  history.reset([]);
  el.weightsImg.hidden = true;
  el.weightsHandle.replaceChildren();
  view.fit(boundsOf(page.shape.rest));
  redraw();
  updateButtons();
  const drawn = textured ? `, picture ${body.image.width}×${body.image.height} (${textured.backend})` : '';
  setStatus(`${page.shape.name}: ${body.mesh.vertices.length} vertices, ${body.mesh.triangles.length} triangles${drawn}.`);
}

const isPicture = (file) => (file.type && file.type.startsWith('image/')) ||
  /\.(png|jpe?g|gif|webp|tiff?|bmp|tga|exr)$/i.test(file.name);

async function upload(file) {
  clearError();
  try {
    if (isPicture(file)) {
      setStatus(`Meshing ${file.name}…`);
      const name = file.name.replace(/\.[^.]*$/, '') || 'cut-out';
      const created = await api.createShapeFromImage(file, { name, density: el.density.value });
      const id = await refreshShapes(created.id);
      await loadShape(id);
      return;
    }
    const text = await file.text();
    const isOff = /\.off$/i.test(file.name) || /^\s*[CN]*OFF\b/.test(text);
    const name = file.name.replace(/\.[^.]*$/, '') || 'upload';
    const created = await api.createShape({ name, [isOff ? 'off' : 'obj']: text });
    const id = await refreshShapes(created.id);
    await loadShape(id);
  } catch (err) {
    showError(err);
  }
}

// ---- pins -------------------------------------------------------------------

function pointerPosition(event) {
  const rect = el.canvas.getBoundingClientRect();
  return [event.clientX - rect.left, event.clientY - rect.top];
}

function pinAt(screen) {
  let best = -1;
  let bestD = (PIN_RADIUS + 3) ** 2;
  page.pins.forEach((pin, i) => {
    const [x, y] = view.toScreen(pin.target);
    const d = (x - screen[0]) ** 2 + (y - screen[1]) ** 2;
    if (d <= bestD) { best = i; bestD = d; }
  });
  return best;
}

/// Adds a pin at a screen point on the shape as drawn: the point is carried
/// back to the rest shape through its triangle and snapped to the nearest
/// rest vertex, which is what the server pins.
function addPinAt(screen) {
  const { shape } = page;
  const p = view.toWorld(screen);
  const hit = locate(p, page.vertices, shape.triangles);
  if (!hit) return false;
  const tri = shape.triangles[hit.triangle];
  const rest = [0, 1].map((k) => tri.reduce((s, v, i) => s + hit.bary[i] * shape.rest[v][k], 0));
  let vertex = -1;
  let bestD = Infinity;
  shape.rest.forEach((q, i) => { // O(#V) per click
    const d = (q[0] - rest[0]) ** 2 + (q[1] - rest[1]) ** 2;
    if (d < bestD) { bestD = d; vertex = i; }
  });
  const existing = page.pins.findIndex((pin) => pin.vertex === vertex);
  if (existing >= 0) {
    page.selected = existing;
    redraw();
    return true;
  }
  page.pins.push({ vertex, rest: [...shape.rest[vertex]], target: [...page.vertices[vertex]] });
  page.selected = page.pins.length - 1;
  commit();
  return true;
}

function removePin(i) {
  if (i < 0 || i >= page.pins.length) return;
  page.pins.splice(i, 1);
  page.selected = -1;
  commit();
}

/// Records the pins in the history and brings the pose up to date.
function commit() {
  history.push(page.pins);
  updateButtons();
  redraw();
  requestUpdate();
}

function applySnapshot(pins) {
  if (!pins) return;
  page.pins = pins;
  page.selected = -1;
  updateButtons();
  redraw();
  requestUpdate();
}

// ---- events -----------------------------------------------------------------

el.canvas.addEventListener('pointerdown', (event) => {
  if (event.button !== 0 || !page.shape) return;
  el.canvas.focus();
  leaveBlend(); // pins are placed on, and dragged from, the pins' pose
  const screen = pointerPosition(event);
  const i = pinAt(screen);
  if (i >= 0) {
    page.selected = i;
    page.dragging = i;
    el.canvas.setPointerCapture(event.pointerId);
    redraw();
  } else {
    clearError();
    if (!addPinAt(screen)) {
      page.selected = -1;
      redraw();
    }
  }
});

el.canvas.addEventListener('pointermove', (event) => {
  if (page.dragging < 0) return;
  page.pins[page.dragging].target = view.toWorld(pointerPosition(event));
  redraw();
  requestUpdate();
});

function endDrag() {
  if (page.dragging < 0) return;
  page.dragging = -1;
  history.push(page.pins);
  updateButtons();
}
el.canvas.addEventListener('pointerup', endDrag);
el.canvas.addEventListener('pointercancel', endDrag);

el.canvas.addEventListener('contextmenu', (event) => {
  event.preventDefault();
  removePin(pinAt(pointerPosition(event))); // leaves an interpolated frame if a pin goes
});

el.canvas.addEventListener('keydown', (event) => {
  if (!page.shape) return;
  const moves = { ArrowLeft: [-1, 0], ArrowRight: [1, 0], ArrowUp: [0, -1], ArrowDown: [0, 1] };
  if (event.key === 'Delete' || event.key === 'Backspace') {
    removePin(page.selected);
  } else if (event.key === 'n' || event.key === 'N') {
    if (page.pins.length) page.selected = (page.selected + 1) % page.pins.length;
    redraw();
  } else if (moves[event.key] && page.selected >= 0) {
    const pin = page.pins[page.selected];
    const s = view.toScreen(pin.target);
    pin.target = view.toWorld([s[0] + KEY_STEP * moves[event.key][0], s[1] + KEY_STEP * moves[event.key][1]]);
    commit();
  } else {
    return;
  }
  event.preventDefault();
});

document.addEventListener('keydown', (event) => {
  if (!(event.ctrlKey || event.metaKey) || event.altKey) return;
  const key = event.key.toLowerCase();
  if (key === 'z' && !event.shiftKey) applySnapshot(history.undo());
  else if ((key === 'z' && event.shiftKey) || key === 'y') applySnapshot(history.redo());
  else return;
  event.preventDefault();
});

el.undo.addEventListener('click', () => applySnapshot(history.undo()));
el.redo.addEventListener('click', () => applySnapshot(history.redo()));
el.reset.addEventListener('click', () => {
  for (const pin of page.pins) pin.target = [...pin.rest];
  commit();
});
el.clear.addEventListener('click', () => {
  page.pins = [];
  page.selected = -1;
  commit();
});
el.wireframe.addEventListener('change', redraw);

el.method.addEventListener('change', () => {
  clearError();
  page.method = methodById(el.method.value);
  el.weightsPanel.hidden = !page.method.hasWeights;
  el.weightsImg.hidden = true;
  requestUpdate(); // the same pins and targets, under the new method
});

el.storeA.addEventListener('click', () => storePose('A'));
el.storeB.addEventListener('click', () => storePose('B'));
el.blendT.addEventListener('input', () => {
  el.blendTValue.textContent = Number(el.blendT.value).toFixed(2);
  requestBlend();
});
el.blendMethod.addEventListener('change', requestBlend);

el.shape.addEventListener('change', () => {
  clearError();
  loadShape(el.shape.value).catch(showError);
});

el.file.addEventListener('change', () => {
  const file = el.file.files[0];
  if (file) upload(file).finally(() => { el.file.value = ''; });
});

el.stage.addEventListener('dragover', (event) => {
  event.preventDefault();
  el.stage.classList.add('dragover');
});
el.stage.addEventListener('dragleave', () => el.stage.classList.remove('dragover'));
el.stage.addEventListener('drop', (event) => {
  event.preventDefault();
  el.stage.classList.remove('dragover');
  const file = event.dataTransfer.files[0];
  if (file) upload(file);
});

el.weightsShow.addEventListener('click', async () => {
  clearError();
  if (!page.shape || el.weightsHandle.value === '') {
    showError(new Error('Add a pin first: each pin is one handle.'));
    return;
  }
  try {
    const blob = await api.weightsImage(page.shape.id, el.weightsHandle.value, 400);
    if (el.weightsImg.src.startsWith('blob:')) URL.revokeObjectURL(el.weightsImg.src);
    el.weightsImg.src = URL.createObjectURL(blob);
    el.weightsImg.hidden = false;
  } catch (err) {
    showError(err);
  }
});

const baseName = () => (page.shape ? page.shape.name : 'shape');
el.savePng.addEventListener('click', () => {
  el.canvas.toBlob((blob) => download(blob, `${baseName()}.png`), 'image/png');
});
el.saveObj.addEventListener('click', () => {
  download(new Blob([meshToObj(page.vertices, page.shape.triangles)], { type: 'text/plain' }), `${baseName()}.obj`);
});
el.saveJson.addEventListener('click', () => {
  download(new Blob([meshToJson(page.vertices, page.shape.triangles)], { type: 'application/json' }),
           `${baseName()}.json`);
});

new ResizeObserver(() => {
  view.resize();
  redraw();
}).observe(el.canvas);

// ---- start ------------------------------------------------------------------

// Read-only view of the page's state, for the browser tests and for debugging.
window.deformPage = {
  get shapeId() { return page.shape && page.shape.id; },
  get vertices() { return page.vertices; },
  get pins() { return page.pins; },
  get idle() { return deformer.idle && blender.idle; },
  get mode() { return page.mode; },
  get updates() { return page.updates; },
  get textured() { return page.shape && page.shape.textured ? page.shape.textured.backend : null; },
  toScreen: (p) => view.toScreen(p),
};

el.method.replaceChildren(...METHODS.map((m) => new Option(m.label, m.id)));
el.weightsPanel.hidden = !page.method.hasWeights;
updateButtons();
view.resize();
refreshShapes()
  .then((id) => (id ? loadShape(id) : setStatus('No shapes yet: upload a PNG cut-out, or an OBJ or OFF mesh.')))
  .catch(showError);
