// The drag page: wires the controls, the canvas and the API together.
//
// Requests are serialised by `pump`: at most one is in flight, and whatever
// the pointer did meanwhile is folded into the next one, so the newest
// position always wins and a slow server never builds up a queue.
import * as api from './api.js';
import { History } from './state.js';
import { METHODS, methodById } from './methods.js';
import { View, boundsOf, locate, PIN_RADIUS } from './view.js';
import { download, meshToObj, meshToJson } from './export.js';
import { TexturedMesh } from './texture.js';

const $ = (id) => document.getElementById(id);
const el = {
  shape: $('shape'), file: $('file'), density: $('density'), wireframe: $('wireframe'),
  method: $('method'),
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
  pins: [],         // [{vertex, rest: [x, y], target: [x, y]}]
  selected: -1,
  dragging: -1,
  method: METHODS[0],
  prepared: null,   // key of the pin set the server is set up for
  busy: false,
  dirty: false,
  updates: 0,       // poses received, for tests and diagnostics
};
const history = new History();
const view = new View(el.canvas);

// ---- messages ---------------------------------------------------------------

function showError(err) {
  const code = err && err.code ? ` (${err.code})` : '';
  el.error.textContent = `Error${code}: ${err && err.message ? err.message : String(err)}`;
  el.error.hidden = false;
}

function clearError() {
  el.error.hidden = true;
  el.error.textContent = '';
}

const setStatus = (text) => { el.status.textContent = text; };
const ms = (x) => (typeof x === 'number' ? `${x.toFixed(2)} ms` : '–');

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
    wireframe: el.wireframe.checked,
    textured: page.shape.textured,
  });
}

function updateButtons() {
  el.undo.disabled = !history.canUndo;
  el.redo.disabled = !history.canRedo;
  const hasShape = Boolean(page.shape);
  for (const b of [el.reset, el.clear, el.savePng, el.saveObj, el.saveJson]) b.disabled = !hasShape;
}

// ---- talking to the server ----------------------------------------------------

function requestUpdate() {
  page.dirty = true;
  pump();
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

async function pump() {
  if (page.busy) return;
  page.busy = true;
  try {
    while (page.dirty) {
      page.dirty = false;
      const { shape, method } = page;
      if (!shape) break;
      const pins = page.pins.map((p) => ({ ...p, target: [...p.target] }));
      if (pins.length === 0) {
        page.vertices = shape.rest;
        page.updates++;
        redraw();
        setStatus('No pins: the rest shape. Click the shape to add one.');
        continue;
      }
      const key = `${shape.id}|${method.id}|${pins.map((p) => p.vertex).join(',')}`;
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
      if (shape !== page.shape) continue; // the user switched shapes meanwhile
      page.vertices = result.vertices;
      page.updates++;
      redraw();
      setStatus(`${method.id.toUpperCase()}: ${result.detail} · server ${ms(result.timing && result.timing.total)}` +
                ` · round trip ${ms(roundTrip)}${setup}`);
    }
  } catch (err) {
    page.prepared = null;
    el.progress.hidden = true;
    showError(err);
  } finally {
    page.busy = false;
  }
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
  removePin(pinAt(pointerPosition(event)));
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
  get idle() { return !page.busy && !page.dirty; },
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
