// The drag page: wires the controls, the canvas and the API together.
//
// Requests are serialised by `Latest` (latest.js): at most one deform and
// one interpolation request are in flight, and whatever the pointer or the
// slider did meanwhile is folded into the next one, so the newest position
// always wins and a slow server never builds up a queue.
//
// The page shows either the pose of the handles (`mode` 'drag'), a frame
// between the stored poses A and B (`mode` 'blend', while the slider is in
// use), or a key or a frame of the keyframe animation (`mode` 'frame',
// timeline.js); touching the handles goes back to their pose.
//
// Handles are pins (point handles; every method uses them) and bones (LBS
// only); handles.js holds them and their edits, hit.js finds them under the
// pointer. A "grip" is what the pointer or the keyboard takes hold of: a pin,
// or one end of a bone. Under the methods that turn pins (methods.js
// `turnsPins`) a grip can also be turned (the selected pin's ring,
// Alt+wheel, Alt+arrow keys): a pin gains a rotation about its rest point,
// and a bone's tip swings about its root.
//
// The view is the user's: gestures.js zooms and pans it, F fits it. What to
// do next is said over the canvas (hints.js); timings go to the details
// line at the bottom.
//
// While a pin is dragged or turned, the canvas is drawn on animation frames
// (requestFrame): each frame shows the newest pose with the pins where the
// pointer has put them, however the answers and the pointer events fall.
// A large cut-out's frames between two answers show the newest one carried
// along by the pins' moves since its request (draft.js).
// Where a shape overlaps itself, each pin's depth decides which part is on
// top (depth.js), in the page and in the server's render of the download.
// A cut-out can be meshed again (remesh): a new shape, which replaces it.
import * as api from './api.js';
import { History } from './history.js';
import { Latest } from './latest.js';
import { BINARY_MIN_VERTICES, METHODS, methodById } from './methods.js';
import { View } from './view.js';
import { ViewGestures, wheelPixels } from './gestures.js';
import { boundsOf, carryPoint, distance, locate, segmentInside } from './geometry.js';
import { draftWarp } from './draft.js';
import { addBone, addPin, gripPoint, handleSetKey, keepBoneLengths, moveGrip, nextGrip, pinSetKey, pinsFromSession,
         pointKey, posedPin, removeHandle, resetHandles, sameGrip, turnGrip } from './handles.js';
import { gripAt, handleAt, onRing, turnAngle } from './hit.js';
import { componentsOf, unheldCount } from './components.js';
import { OUTSIDE_SHAPE, computingWeights, hintFor, remeshMessage } from './hints.js';
import { drawOrder, restackedDepth, triangleDepths } from './depth.js';
import { download, meshToObj, meshToJson } from './export.js';
import { TexturedMesh } from './texture.js';
import { Timeline } from './timeline.js';

const $ = (id) => document.getElementById(id);
const el = {
  shape: $('shape'), file: $('file'), density: $('density'), wireframe: $('wireframe'),
  method: $('method'), drawBone: $('draw-bone'), boneStretch: $('bone-stretch'),
  storeA: $('store-a'), storeB: $('store-b'), blendT: $('blend-t'), blendTValue: $('blend-t-value'),
  blendMethod: $('blend-method'), poseInfo: $('pose-info'),
  undo: $('undo'), redo: $('redo'), reset: $('reset'), clear: $('clear'),
  savePng: $('save-png'), saveObj: $('save-obj'), saveJson: $('save-json'),
  canvas: $('canvas'), stage: document.querySelector('.stage'),
  weightsPanel: $('weights-panel'), weightsHandle: $('weights-handle'),
  weightsShow: $('weights-show'), weightsImg: $('weights-img'),
  progress: $('progress'), status: $('status'), error: $('error'), details: $('details'),
  fit: $('fit'), zoomIn: $('zoom-in'), zoomOut: $('zoom-out'),
  panel: $('panel'), panelToggle: $('panel-toggle'), help: $('help'), helpButton: $('help-button'),
  pinFront: $('pin-front'), pinBack: $('pin-back'),
  cutoutPanel: $('cutout-panel'), remesh: $('remesh'), remeshDensity: $('remesh-density'),
  remeshExpand: $('remesh-expand'), remeshAlpha: $('remesh-alpha'),
};

const KEY_STEP = 4;         // CSS pixels an arrow key moves the selected grip
const WHEEL_STEP = 5;       // degrees one wheel notch turns a handle
const KEY_TURN_STEP = 5;    // degrees Alt+arrow turns the selected handle
const WHEEL_GESTURE_MS = 800; // wheel turns closer than this make one undo step
const MIN_BONE_PX = 12;     // CSS pixels, the shortest bone one can draw
const ZOOM_STEP = 1.25;     // the zoom factor of the + and − keys and buttons
const ROUND_TRIPS_KEPT = 500; // deform timings kept for the diagnostics
const DENSITY_OF_AREA = { 256: 'coarse', 64: 'normal', 16: 'fine' }; // the mesher's max_area of each density

const page = {
  shape: null,      // {id, name, rest: #V×2, triangles: #F×3, textured: TexturedMesh | null,
                    //  image: {width, height} of a cut-out's picture | null,
                    //  parts: componentsOf(rest, triangles), summary: its sizes, for the details line}
  vertices: null,   // the pose on screen, #V×2
  posed: null,      // the pose of the pins (the last deform answer), #V×2
  mode: 'drag',     // 'drag': `vertices` is `posed`; 'blend': a frame between poses A and B;
                    //  'frame': a key or a frame of the animation
  poses: { A: null, B: null }, // the poses stored for this shape, #V×2 each
  pins: [],         // [{point: [x, y], target: [x, y], rotate: degrees, depth}] (handles.js)
  bones: [],        // [{restFrom: [x, y], restTo: [x, y], from: [x, y], to: [x, y]}]
  selected: null,   // the selected grip: null | {kind: 'pin', index} | {kind: 'bone', index, end: 'from' | 'to'}
  dragging: null,   // the grip being dragged, in the same form
  turning: null,    // the selected pin's ring being dragged: {grip, last: [x, y]} (CSS pixels)
  said: { pins: new Map(), handles: new Map() }, // per kind of set-up, pointKey of a pinned point →
                    //  what the server said of it (methods.js `prepare`)
  located: new Map(), // pointKey of a rest point → {triangle, barycentric} under it, or null (locatedAt)
  message: '',      // a message for what the user just did, shown over the hint until the next edit
  draft: null,      // a bone being drawn: {from, to, restFrom}
  boneMode: false,  // the "Draw bone" toggle: the next drag draws a bone
  wheel: null,      // the last wheel turn {grip, time}, to fold a run of them into one undo step
  method: METHODS[0],
  prepared: null,   // key of the set-up and pin set the server is prepared for
  sessionPins: null, // pinSetKey of the pins the session holds (its last PUT /pins), for the render's pin_depth
  stacking: '',     // key of the pins' points and depths the draw order was made for
  cutouts: new Map(), // shape id → the mesher's parameters it was made with, when this page made it
  answered: null,   // the newest deform answer and the pins' targets it was asked for: {vertices, targets}
  updates: 0,       // poses drawn (deformed or interpolated), for tests and diagnostics
  frames: 0,        // frames drawn on animation frames (while dragging), for tests and diagnostics
  shapeFrames: 0,   // those of them that showed the shape otherwise than the frame before (a new answer or draft)
  roundTrips: [],   // the newest deform requests' {roundTrip, solve, server} (ms: the page's wait, the server's
                    //  solve and its whole handling of the request)
};
const history = new History();
const view = new View(el.canvas);
// Registered before the page's own canvas listeners, which it keeps the view's gestures from.
new ViewGestures(el.canvas, view, {
  onChange: () => { redraw(); refreshHint(); },
  onPinch: () => { cancelPointerEdits(); },
  enabled: () => Boolean(page.shape),
});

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

/// Says something about what the user just did, over the canvas, until the next edit.
function say(text) {
  page.message = text;
  el.status.textContent = text;
}

const poseBounds = new WeakMap(); // pose → boundsOf(pose)

/// Where the pose lies in the view: 'inside', 'partly' or 'outside'. O(#V)
/// the first time for each pose.
function poseInView() {
  if (!page.vertices) return 'inside';
  if (!poseBounds.has(page.vertices)) poseBounds.set(page.vertices, boundsOf(page.vertices));
  return view.placeOf(poseBounds.get(page.vertices), ...view.area);
}

/// The rest triangle under the rest point q and q's barycentric
/// coordinates in it, {triangle, barycentric}, or null off the shape.
/// O(#F) the first time for each point, then cached.
function locatedAt(q) {
  const key = pointKey(q);
  if (!page.located.has(key)) {
    const hit = locate(q, page.shape.rest, page.shape.triangles);
    page.located.set(key, hit ? { triangle: hit.triangle, barycentric: hit.bary } : null);
  }
  return page.located.get(key);
}

/// A vertex of the rest triangle under the rest point q, or -1 off the
/// shape: the part of the shape a handle there holds.
function heldVertex(q) {
  const hit = locatedAt(q);
  return hit ? page.shape.triangles[hit.triangle][0] : -1;
}

/// Where a pin's point is in `pose` (#V×2): the barycentric combination of
/// its triangle's corners (or its vertex) as the server holds it, or as the
/// page finds it before the server has said. O(1) once known.
function heldPoint(pin, pose) {
  const held = page.said.pins.get(pointKey(pin.point)) || locatedAt(pin.point);
  return held ? posedPin(held, pose, page.shape.triangles) : [...pin.target];
}

/// Shows the hint for the editor as it is now, unless a message is up.
function refreshHint() {
  if (page.message) return;
  const { shape, method } = page;
  let unheld = 0;
  if (shape && shape.parts.count > 1) {
    const held = [...page.pins.map((p) => p.point), ...(method.bones ? page.bones.map((b) => b.restFrom) : [])];
    unheld = unheldCount(shape.parts, held.map(heldVertex));
  }
  const place = shape ? poseInView() : 'inside';
  el.status.textContent = hintFor({
    hasShape: Boolean(shape), method, pins: page.pins.length, bones: page.bones.length,
    parts: shape ? shape.parts.count : 1, unheld,
    offView: place === 'outside' || !view.userMoved ? place : 'inside', // a view zoomed in on purpose is not nagged
  });
}

/// Takes down the message of the last action and shows the hint again.
function showHint() {
  page.message = '';
  refreshHint();
}

const setDetails = (text) => { el.details.textContent = text; };
// Times below 0.1 ms (MLS, linear blends) keep a third decimal, so they do not all read 0.00.
const ms = (x) => (typeof x === 'number' ? `${x.toFixed(x < 0.1 ? 3 : 2)} ms` : '–');

// ---- drawing ----------------------------------------------------------------

/// Gives the textured drawer the triangles' order for the pins' depths,
/// when they changed. O(#F × #pins + #F log #F) then; nothing while all
/// pins are at one depth.
function updateStacking() {
  const { shape } = page;
  if (!shape.textured) return;
  const depths = page.pins.map((p) => p.depth || 0);
  const flat = depths.every((d) => d === depths[0]);
  const key = flat ? '' : JSON.stringify(page.pins.map((p) => [p.point, p.depth]));
  if (key === page.stacking) return;
  page.stacking = key;
  shape.textured.setOrder(flat ? null : drawOrder(triangleDepths(shape.rest, shape.triangles,
                                                                  page.pins.map((p) => p.point), depths)));
}

let framePending = false;
let shown = null;  // what the last frame's picture of the shape was drawn from (View.draw)

/// Draws the canvas on the next animation frame (once, however often it is
/// asked for before then).
function requestFrame() {
  if (framePending) return;
  framePending = true;
  requestAnimationFrame(() => {
    if (!framePending) return; // drawn meanwhile
    const drawn = redraw();
    page.frames++;
    if (drawn !== shown) page.shapeFrames++;
    shown = drawn;
    // A draft's picture still being read back: shown on a later frame.
    if (page.shape && page.shape.textured && page.shape.textured.busy) requestFrame();
  });
}

let drafted = { answered: null, key: '', warp: null }; // the newest draft warp, the answer and the targets it is for

/// While a large textured shape is dragged, between the server's answers:
/// the warp that carries the newest answer along by the pins' moves since
/// the request it answered (draft.js), so that the shape follows the
/// pointer on every frame; null otherwise (the answer is drawn as it is).
/// Only the display mesh is drawn through it, and not with the wireframe,
/// which shows the answer's own triangles.
function draftWarpNow() {
  const answered = page.answered;
  if (!(page.dragging || page.turning) || page.mode !== 'drag' || !page.shape.textured || el.wireframe.checked ||
      !answered || answered.vertices !== page.vertices || answered.targets.length !== page.pins.length) return null;
  const key = page.pins.map((p) => p.target.join(',')).join(';');
  if (drafted.answered !== answered || drafted.key !== key) {
    drafted = { answered, key, warp: draftWarp(answered.targets, page.pins.map((p) => p.target)) };
  }
  return drafted.warp;
}

/// The selected pin (a grip {kind: 'pin', index}), or null.
const selectedPin = () => (page.selected && page.selected.kind === 'pin' && page.pins[page.selected.index]
  ? page.selected : null);

/// Draws the canvas now; returns what the shape's picture was drawn from
/// (View.draw).
function redraw() {
  framePending = false;
  el.pinFront.disabled = !selectedPin();
  el.pinBack.disabled = !selectedPin();
  if (!page.shape) return view.draw({});
  updateStacking();
  return view.draw({
    vertices: page.vertices,
    triangles: page.shape.triangles,
    // On a frame the handles do not hold (an interpolated one), a pin is
    // drawn where its point is on that frame.
    pins: page.mode === 'drag' ? page.pins
      : page.pins.map((p) => ({ ...p, target: heldPoint(p, page.vertices) })),
    bones: page.bones,
    selected: page.selected,
    draft: page.draft,
    ticks: Boolean(page.method.turnsPins), // pins have an orientation only where they turn
    ring: Boolean(page.method.turnsPins) && page.mode === 'drag',
    fadedPins: page.mode !== 'drag',       // the handles do not hold an interpolated frame
    fadedBones: !page.method.bones,        // the other methods leave the bones out
    wireframe: el.wireframe.checked,
    textured: page.shape.textured,
    coarse: Boolean(page.dragging || page.turning), // the full mesh again once the drag ends
    warp: draftWarpNow(),
  });
}

function updateButtons() {
  el.undo.disabled = !history.canUndo;
  el.redo.disabled = !history.canRedo;
  const hasShape = Boolean(page.shape);
  for (const b of [el.reset, el.clear, el.savePng, el.saveObj, el.saveJson, el.storeA, el.storeB,
                   el.fit, el.zoomIn, el.zoomOut]) {
    b.disabled = !hasShape;
  }
  el.remesh.disabled = !hasShape || !page.shape.image;
  el.drawBone.disabled = !hasShape || !page.method.bones;
  el.boneStretch.disabled = !page.method.bones;
  if (el.drawBone.disabled) page.boneMode = false;
  el.drawBone.setAttribute('aria-pressed', String(page.boneMode));
  el.canvas.classList.toggle('drawing-bone', page.boneMode);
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

/// Shows the handles' pose again after an interpolated frame or a key, and
/// stops the animation.
function leaveFrame() {
  timeline.stop();
  if (page.mode === 'drag') return;
  page.mode = 'drag';
  page.vertices = page.posed;
  redraw();
}

// ---- talking to the server ----------------------------------------------------

function requestUpdate() {
  leaveFrame();
  deformer.request();
}

function onProgress(fraction) {
  el.progress.hidden = false;
  if (fraction > 0) el.progress.value = fraction;
  else el.progress.removeAttribute('value'); // no figure yet: an indeterminate bar rather than an empty one
  say(computingWeights(fraction));
}

/// Keeps what the server said of the pins of `handles` (`said` in pin
/// order, see methods.js) under the method's kind of set-up.
function takeResolutions(method, handles, said) {
  const kept = page.said[method.setup];
  handles.pins.forEach((pin, i) => { if (said[i]) kept.set(pointKey(pin.point), said[i]); });
}

/// What the server said of each pin of `handles` under the method's kind of set-up, in pin order.
const saidOf = (method, handles) => handles.pins.map((p) => page.said[method.setup].get(pointKey(p.point)));

function fillWeightHandles({ pins, bones }) {
  const previous = el.weightsHandle.value;
  const labels = [...pins.map((_, i) => `Pin ${i + 1}`), ...bones.map((_, i) => `Bone ${i + 1}`)];
  el.weightsHandle.replaceChildren(...labels.map((label, j) => new Option(label, String(j))));
  if (previous && Number(previous) < labels.length) el.weightsHandle.value = previous;
}

/// The handles as they are now (the page's own arrays, which the edits of
/// handles.js change), for the edits, the history and the requests.
const snapshot = () => ({ pins: page.pins, bones: page.bones });

/// The handles the pointer and the keyboard can take hold of: the bones only
/// under a method that uses them.
const gripped = () => ({ pins: page.pins, bones: page.method.bones ? page.bones : [] });

/// What the server's set-up depends on: the shape, the kind of set-up and
/// the handles' rest positions.
const setupKey = (shape, method, handles) => `${shape.id}|${method.setup}|${method.setupKey(handles)}`;

/// While a pin of a shape drawn from its display mesh is dragged, the
/// vertices the answers need to carry (texture.js displayVertices), or null
/// for all of them: the wireframe draws every triangle.
const displaySubset = (shape) => (shape.textured && !el.wireframe.checked && page.mode === 'drag'
  ? shape.textured.displayVertices : null);

/// One deform request (and the set-up it needs) for the handles as they are now.
async function deformOnce() {
  const { shape, method } = page;
  if (!shape) return;
  const handles = structuredClone(snapshot());
  const unusedBones = method.bones ? 0 : handles.bones.length;
  if (method.handleCount(handles) === 0) {
    page.posed = shape.rest;
    if (page.mode !== 'drag') return;
    page.vertices = page.posed;
    page.updates++;
    redraw();
    refreshHint();
    setDetails(unusedBones ? `No pins: the rest shape. ${method.short} does not use bones; pick LBS for them.`
                           : shape.summary);
    return;
  }
  const key = setupKey(shape, method, handles);
  const t0 = performance.now();
  let setup = '';
  if (key !== page.prepared) {
    page.prepared = null;
    // A weight job is left to run on once the handle set it serves is gone
    // (the server drops it when the next set arrives); this run then ends
    // and the one that the change asked for sends the new set.
    const isStale = () => page.shape !== shape || setupKey(shape, page.method, snapshot()) !== key;
    const said = await method.prepare(shape.id, handles, onProgress, isStale);
    el.progress.hidden = true;
    if (page.message.startsWith(computingWeights(0))) showHint();
    if (!said || page.shape !== shape) return;
    page.prepared = key;
    if (method.setup === 'pins') page.sessionPins = pinSetKey(handles);
    takeResolutions(method, handles, said);
    if (method.hasWeights) fillWeightHandles(handles);
    setup = ` · set-up ${ms(performance.now() - t0)}`;
  }
  const t1 = performance.now();
  const dragging = Boolean(page.dragging || page.turning);
  const result = await method.deform(shape.id, handles, { stretch: el.boneStretch.checked,
                                     said: saidOf(method, handles), vertexCount: shape.rest.length, dragging,
                                     subset: dragging ? displaySubset(shape) : null, pose: page.posed });
  const roundTrip = performance.now() - t1;
  if (shape !== page.shape) return; // the user switched shapes meanwhile
  page.roundTrips.push({ roundTrip, solve: result.timing && result.timing.solve, server: result.timing && result.timing.total });
  if (page.roundTrips.length > ROUND_TRIPS_KEPT) page.roundTrips.shift();
  page.posed = result.vertices;
  clearError('deform');
  if (page.mode !== 'drag') return; // the slider took over meanwhile
  page.vertices = page.posed;
  page.answered = { vertices: page.vertices, targets: handles.pins.map((p) => p.target) };
  page.updates++;
  if (page.dragging || page.turning) requestFrame();
  else redraw();
  refreshHint();
  const timing = result.timing || {};
  const parts = [result.detail, typeof timing.solve === 'number' ? `solve ${ms(timing.solve)}` : '',
                 `server ${ms(timing.total)}`, `round trip ${ms(roundTrip)}`].filter(Boolean);
  const note = unusedBones ? ` · bones unused (LBS only)` : '';
  setDetails(`${method.short}: ${parts.join(' · ')}${setup}${note}`);
}

/// After the server refused the handle set (a 422 naming /handles/i or
/// /pins/i: a bone leaving the shape, two pins on one vertex, ...): when the newest step
/// added that handle, takes the step back, so that the page is not left with
/// a set that fails on every drag. Returns whether it did.
function takeBackRefusedHandle(err) {
  if (!/^\/(handles|pins)\/\d+/.test((err && err.field) || '')) return false;
  const before = history.previous;
  const newest = history.current;
  if (!before || handleSetKey(newest) === handleSetKey(before) ||
      handleSetKey(newest) !== handleSetKey(snapshot())) return false;
  history.drop();
  applySnapshot(before);
  showError({ code: err.code, message: `${err.message}. The handle just added was taken off again.` }, 'handles');
  return true;
}

const deformer = new Latest(deformOnce, (err) => {
  page.prepared = null;
  el.progress.hidden = true;
  if (!takeBackRefusedHandle(err)) showError(err, 'deform');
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
  say(`Pose ${name} stored (${vertices.length} vertices).`);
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
  setDetails(`${label[0].toUpperCase()}${label.slice(1)}, t = ${t.toFixed(2)}: per frame ${ms(timing.per_frame)}` +
             ` · precompute ${ms(timing.precompute)} · server ${ms(timing.total)} · round trip ${ms(roundTrip)}`);
}

const blender = new Latest(blendOnce, (err) => showError(err, 'blend'));

function requestBlend() {
  if (!page.poses.A || !page.poses.B) return;
  timeline.stop();
  page.mode = 'blend';
  blender.request();
}

// ---- keyframes ----------------------------------------------------------------

/// Puts a key or a frame of the animation on the canvas.
function showFrame(vertices) {
  page.mode = 'frame';
  page.vertices = vertices;
  page.updates++;
  redraw();
}

const timeline = new Timeline({
  add: $('key-add'), play: $('key-play'), remove: $('key-delete'), zip: $('key-zip'),
  frames: $('key-frames'), strip: $('key-strip'),
}, {
  shape: () => page.shape,
  pose: () => page.vertices,
  show: showFrame,
  leave: leaveFrame,
  busy: say,
  details: (text) => setDetails(text),
  error: (err) => showError(err, 'timeline'),
});

// ---- shapes -----------------------------------------------------------------

async function refreshShapes(selectId) {
  const shapes = await api.listShapes();
  el.shape.replaceChildren(...shapes.map((s) =>
    new Option(`${s.name || s.id.slice(0, 8)} (${s.vertex_count} vertices)`, s.id)));
  const pick = shapes.find((s) => s.id === selectId) || shapes.find((s) => s.name === 'sample-bar') || shapes[0];
  if (pick) el.shape.value = pick.id;
  return pick ? pick.id : null;
}

/// The box the view fits: the pose on screen and the pins' targets.
function viewBounds() {
  return boundsOf([...(page.vertices || []), ...page.pins.map((p) => p.target),
                   ...page.bones.flatMap((b) => [b.from, b.to])]);
}

function fitView() {
  if (!page.shape) return;
  view.fit(viewBounds());
  redraw();
  showHint();
}

/// Opens a shape as its session has it: its pins and its current pose.
/// `carried` {pins, depths, bones} gives the pins instead (resolved, as PUT
/// /pins answers them) with their depths, and the bones of the page (those
/// inside the new shape are kept, at rest), for a shape that was just meshed
/// again.
async function loadShape(id, carried = null) {
  const body = await api.getShape(id);
  let textured = null;
  if (body.image) {
    const picture = await api.shapeImage(id);
    textured = new TexturedMesh(body.mesh.triangles.length);
    textured.setMesh(picture, body.mesh.vertices, body.mesh.triangles);
  }
  api.rememberShape(body.id);
  if (page.shape && page.shape.textured) page.shape.textured.dispose();
  const rest = body.mesh.vertices;
  page.shape = { id: body.id, name: body.name || body.id, rest, triangles: body.mesh.triangles, textured,
                 image: body.image || null, parts: componentsOf(rest.length, body.mesh.triangles) };
  const pose = Array.isArray(body.pose) && body.pose.length === rest.length ? body.pose : rest;
  page.vertices = pose;
  page.posed = pose;
  page.mode = 'drag';
  page.poses = { A: null, B: null }; // poses belong to a shape
  el.blendT.value = '0';
  page.said = { pins: new Map(), handles: new Map() };
  page.located = new Map();
  page.pins = pinsFromSession(carried ? carried.pins : body.pins || [], pose, body.mesh.triangles, page.said.pins,
                              carried ? carried.depths : []);
  page.sessionPins = pinSetKey(snapshot());
  page.stacking = '';
  page.bones = carried && carried.bones ? bonesInside(carried.bones) : [];
  page.selected = null;
  page.dragging = null;
  page.turning = null;
  page.draft = null;
  // The session holds these pins already: no new PUT /pins for them.
  page.prepared = page.pins.length && page.method.setup === 'pins' ? setupKey(page.shape, page.method, snapshot()) : null;
  history.reset(snapshot());
  timeline.reset(page.shape).catch((err) => showError(err, 'timeline'));
  el.weightsImg.hidden = true;
  el.weightsHandle.replaceChildren();
  el.cutoutPanel.hidden = !page.shape.image;
  showCutoutSettings(page.cutouts.get(body.id));
  view.fit(viewBounds());
  redraw();
  updateButtons();
  showHint();
  const drawn = textured ? `, picture ${body.image.width}×${body.image.height} (${textured.backend})` : '';
  const parts = page.shape.parts.count > 1 ? `, ${page.shape.parts.count} parts` : '';
  page.shape.summary = `${page.shape.name}: ${rest.length} vertices, ${body.mesh.triangles.length} triangles${parts}${drawn}`;
  const pinned = page.pins.length ? `, ${page.pins.length} pins from the session` : '';
  setDetails(`${page.shape.summary}${pinned}.`);
}

const isPicture = (file) => (file.type && file.type.startsWith('image/')) ||
  /\.(png|jpe?g|gif|webp|tiff?|bmp|tga|exr)$/i.test(file.name);

async function upload(file) {
  clearError();
  try {
    if (isPicture(file)) {
      say(`Meshing ${file.name}…`);
      const name = file.name.replace(/\.[^.]*$/, '') || 'cut-out';
      const created = await api.createShapeFromImage(file, { name, density: el.density.value });
      page.cutouts.set(created.id, created.cutout);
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
    showHint();
    showError(err);
  }
}

/// Sets the cut-out controls to the mesher's parameters a shape was made
/// with, when known; else they stay as they are.
function showCutoutSettings(cutout) {
  if (!cutout) return;
  if (DENSITY_OF_AREA[cutout.max_area]) el.remeshDensity.value = DENSITY_OF_AREA[cutout.max_area];
  el.remeshExpand.value = String(cutout.expand);
  el.remeshAlpha.value = String(cutout.alpha_threshold);
}

/// Meshes the cut-out's picture again with the panel's density, expansion
/// and alpha threshold: the server makes a new shape (a mesh never
/// changes), which replaces this one in the page and on the server. The
/// pins it kept come back at rest, with their depths, and so do the bones
/// that stay inside the new outline; the history starts again from them,
/// since the old steps name points of the old mesh.
async function remesh() {
  const old = page.shape;
  if (!old || !old.image) return;
  clearError();
  leaveFrame();
  const oldPins = page.pins;
  const oldBones = page.bones;
  const params = { density: el.remeshDensity.value, expand: el.remeshExpand.value,
                   alpha_threshold: el.remeshAlpha.value };
  say('Meshing the picture again…');
  try {
    const created = await api.remeshShape(old.id, params);
    page.cutouts.set(created.id, created.cutout);
    const depths = created.kept_pins.map((i) => (oldPins[i] && oldPins[i].depth) || 0);
    await api.deleteShape(old.id).catch(() => {}); // gone already: nothing to tidy
    page.cutouts.delete(old.id);
    await loadShape(await refreshShapes(created.id), { pins: created.pins, depths, bones: oldBones });
    const outside = created.dropped_pins.filter((i) =>
      !locate(oldPins[i].point, page.shape.rest, page.shape.triangles)).length;
    say(remeshMessage({ vertices: page.shape.rest.length, before: old.rest.length, kept: created.kept_pins.length,
                        outside, shared: created.dropped_pins.length - outside,
                        bones: { kept: page.bones.length, dropped: oldBones.length - page.bones.length } }));
  } catch (err) {
    showHint();
    showError(err);
  }
}

/// Brings the selected pin's part to the front (`front`) or sends it to the
/// back, where the shape overlaps itself: one undo step.
function restackSelected(front) {
  const grip = selectedPin();
  if (!grip) {
    say('Select a pin first (click it): its part of the shape comes to the front or goes to the back.');
    return;
  }
  const pin = page.pins[grip.index];
  const depth = restackedDepth(page.pins.map((p) => p.depth || 0), grip.index, front);
  if (depth !== pin.depth) {
    pin.depth = depth;
    history.push(snapshot());
    updateButtons();
    redraw();
  }
  say(front ? `Pin ${grip.index + 1}'s part is drawn on top where the shape overlaps itself.`
            : `Pin ${grip.index + 1}'s part is drawn underneath where the shape overlaps itself.`);
}

// ---- handles ----------------------------------------------------------------

function pointerPosition(event) {
  const rect = el.canvas.getBoundingClientRect();
  return [event.clientX - rect.left, event.clientY - rect.top];
}

/// Mesh units → CSS pixels of the canvas, for the hit tests.
const toScreen = (p) => view.toScreen(p);

/// A point of the shape as drawn, carried back to the rest shape; null off
/// the shape. O(#F) per call.
const restPointOf = (p) => carryPoint(p, page.vertices, page.shape.rest, page.shape.triangles);

/// The bones whose segments stay inside the shape's rest mesh, at rest.
const bonesInside = (bones) => bones.filter((b) => insideRest(b.restFrom, b.restTo))
  .map((b) => ({ restFrom: b.restFrom, restTo: b.restTo, from: [...b.restFrom], to: [...b.restTo] }));

/// Whether the segment a–b of the rest shape stays inside it, tested at
/// points about two screen pixels apart. O(#F) per point.
function insideRest(a, b) {
  const steps = Math.min(400, Math.ceil((distance(a, b) * view.scale) / 2) + 1);
  return segmentInside(a, b, page.shape.rest, page.shape.triangles, steps);
}

/// Adds a pin at a screen point on the shape as drawn: the point is carried
/// back to the rest shape, which is what the page sends; the pin is drawn
/// where it was clicked. Off the shape it says so and returns false.
function addPinAt(screen) {
  const drawn = view.toWorld(screen);
  const rest = restPointOf(drawn);
  if (!rest) {
    say(OUTSIDE_SHAPE);
    return false;
  }
  const { index, added } = addPin(snapshot(), rest, drawn);
  page.selected = { kind: 'pin', index };
  if (added) commit();
  else redraw();
  return true;
}

/// Moves a grip to p (mesh units), as the "Bones stretch" box says.
const moveGripTo = (grip, p) => moveGrip(snapshot(), grip, p, el.boneStretch.checked);

/// Starts drawing a bone at a screen point on the shape; false off the shape.
function startBone(screen) {
  const from = view.toWorld(screen);
  const restFrom = restPointOf(from);
  if (!restFrom) {
    say('A bone starts inside the shape: press on the shape and drag.');
    return false;
  }
  page.draft = { from, to: from, restFrom };
  page.selected = null;
  redraw();
  return true;
}

/// Ends the bone being drawn at its current end: adds it when it is long
/// enough and lies inside the shape, else says why not.
function finishBone() {
  const draft = page.draft;
  page.draft = null;
  page.boneMode = false;
  updateButtons();
  const restTo = restPointOf(draft.to);
  let problem = '';
  if (distance(view.toScreen(draft.from), view.toScreen(draft.to)) < MIN_BONE_PX) {
    problem = 'Too short for a bone: drag further.';
  } else if (!restTo) {
    problem = 'A bone ends inside the shape: release on the shape.';
  } else if (!insideRest(draft.restFrom, restTo)) {
    problem = 'A bone must stay inside the shape: draw it along a part of the shape.';
  }
  if (problem) {
    say(problem);
    redraw();
    return;
  }
  const bone = { restFrom: draft.restFrom, restTo, from: draft.from, to: draft.to };
  const index = addBone(snapshot(), bone, el.boneStretch.checked);
  page.selected = { kind: 'bone', index, end: 'to' };
  commit();
}

function cancelBone() {
  page.draft = null;
  page.boneMode = false;
  updateButtons();
  redraw();
}

/// Removes the handle of a grip: a pin, or a whole bone.
function deleteHandle(grip) {
  if (!grip) return;
  removeHandle(snapshot(), grip);
  page.selected = null;
  commit();
}

/// Records the handles in the history and brings the pose up to date.
function commit() {
  page.wheel = null; // a later wheel turn is a step of its own
  history.push(snapshot());
  updateButtons();
  redraw();
  showHint();
  requestUpdate();
}

function applySnapshot(state) {
  if (!state) return;
  page.pins = state.pins;
  page.bones = state.bones;
  page.selected = null;
  page.dragging = null;
  page.turning = null;
  page.draft = null;
  page.wheel = null;
  updateButtons();
  redraw();
  showHint();
  requestUpdate();
}

/// Turns a grip by `degrees` (clockwise on screen) under a method that turns
/// pins; a run of turns of one grip within WHEEL_GESTURE_MS is one undo step.
function turnBy(grip, degrees) {
  leaveFrame();
  turnGrip(snapshot(), grip, degrees);
  page.selected = grip;
  const now = performance.now();
  const sameGesture = page.wheel && sameGrip(page.wheel.grip, grip) && now - page.wheel.time < WHEEL_GESTURE_MS;
  if (sameGesture) {
    history.replace(snapshot());
    redraw();
    requestUpdate();
  } else {
    commit();
  }
  page.wheel = { grip, time: now };
}

/// What a turn under a method whose pins do not turn says.
const cannotTurn = () =>
  `${page.method.short} pins are points, with no orientation to turn: pick ARAP or LBS to turn them.`;

/// Whether the screen point is on the ring of the selected pin, which a
/// method that turns pins draws round it.
function onSelectedRing(screen) {
  const grip = page.selected;
  if (!grip || grip.kind !== 'pin' || !page.method.turnsPins || !page.pins[grip.index]) return false;
  return onRing(view.toScreen(page.pins[grip.index].target), screen);
}

/// Drops what the pointer was doing to the handles (two fingers took over the view).
function cancelPointerEdits() {
  if (page.draft) cancelBone();
  endDrag();
}

// ---- events -----------------------------------------------------------------

el.canvas.addEventListener('pointerdown', (event) => {
  if (event.button !== 0 || !page.shape) return;
  const screen = pointerPosition(event);
  el.canvas.focus({ preventScroll: true }); // scrolling would move the shape from under the pointer
  leaveFrame(); // handles are placed on, and dragged from, the handles' pose
  if (event.shiftKey || page.boneMode) {
    if (!page.method.bones) {
      say(`${page.method.short} has no bones: pick LBS under Method to draw them.`);
      return;
    }
    clearError();
    if (startBone(screen)) el.canvas.setPointerCapture(event.pointerId);
    return;
  }
  const grip = gripAt(gripped(), screen, toScreen);
  if (grip) {
    page.selected = grip;
    page.dragging = grip;
    el.canvas.setPointerCapture(event.pointerId);
    updateButtons();
    redraw();
    return;
  }
  if (onSelectedRing(screen)) {
    page.turning = { grip: page.selected, last: screen };
    el.canvas.setPointerCapture(event.pointerId);
    return;
  }
  const onBone = handleAt(gripped(), screen, toScreen); // the bone's body selects it rather than pinning under it
  if (onBone) {
    page.selected = onBone;
    redraw();
    return;
  }
  clearError();
  if (!addPinAt(screen)) {
    page.selected = null;
    redraw();
  }
});

el.canvas.addEventListener('pointermove', (event) => {
  if (page.draft) {
    page.draft.to = view.toWorld(pointerPosition(event));
    redraw();
    return;
  }
  if (page.turning) {
    const screen = pointerPosition(event);
    const centre = view.toScreen(page.pins[page.turning.grip.index].target);
    turnGrip(snapshot(), page.turning.grip, turnAngle(centre, page.turning.last, screen));
    page.turning.last = screen;
    requestFrame();
    requestUpdate();
    return;
  }
  if (!page.dragging) return;
  moveGripTo(page.dragging, view.toWorld(pointerPosition(event)));
  requestFrame();
  requestUpdate();
});

/// Ends a drag of a grip or of the ring: one undo step, unless nothing
/// moved (a click that selects a pin is no step).
function endDrag() {
  if (!page.dragging && !page.turning) return;
  page.dragging = null;
  page.turning = null;
  page.wheel = null;
  redraw(); // the full mesh again, for a shape drawn coarsely while dragged
  if (JSON.stringify(snapshot()) !== JSON.stringify(history.current)) {
    history.push(snapshot());
    // A large shape's ARAP ran short solves during the drag: one full one now.
    if (page.shape && page.shape.rest.length >= BINARY_MIN_VERTICES) requestUpdate();
  }
  updateButtons();
  showHint();
}
el.canvas.addEventListener('pointerup', () => {
  if (page.draft) finishBone();
  endDrag();
});
el.canvas.addEventListener('pointercancel', () => {
  if (page.draft) cancelBone();
  endDrag();
});

el.canvas.addEventListener('contextmenu', (event) => {
  event.preventDefault();
  deleteHandle(handleAt(gripped(), pointerPosition(event), toScreen)); // leaves an interpolated frame if a handle goes
});

// Alt+wheel (or Shift+wheel) turns the handle under the pointer, or else the
// selected one, under a method that turns pins; the plain wheel zooms
// (gestures.js).
el.canvas.addEventListener('wheel', (event) => {
  if (!page.shape || !(event.altKey || event.shiftKey)) return;
  event.preventDefault(); // neither a page scroll nor a sideways one
  // Shift turns a vertical wheel into a horizontal one in some browsers.
  const delta = wheelPixels(event) || event.deltaX;
  if (delta === 0 || page.dragging || page.draft || page.turning) return;
  const grip = handleAt(gripped(), pointerPosition(event), toScreen) || page.selected;
  if (!grip) {
    say('Select a pin first (click it), then Alt+wheel turns it.');
    return;
  }
  if (!page.method.turnsPins) {
    say(cannotTurn());
    return;
  }
  turnBy(grip, Math.sign(delta) * WHEEL_STEP);
}, { passive: false });

el.canvas.addEventListener('keydown', (event) => {
  if (!page.shape) return;
  const moves = { ArrowLeft: [-1, 0], ArrowRight: [1, 0], ArrowUp: [0, -1], ArrowDown: [0, 1] };
  // Alt+Left/Up turn anticlockwise, Alt+Right/Down clockwise (as the wheel does).
  const turns = { ArrowLeft: -1, ArrowUp: -1, ArrowRight: 1, ArrowDown: 1 };
  const grip = page.selected;
  if (event.key === 'Escape' && (page.draft || page.boneMode)) {
    cancelBone();
  } else if (event.key === 'Delete' || event.key === 'Backspace') {
    deleteHandle(grip);
  } else if (event.key === 'n' || event.key === 'N') {
    const next = nextGrip(gripped(), grip);
    if (next) page.selected = next;
    updateButtons();
    redraw();
  } else if (event.key === ']' || event.key === '[') {
    restackSelected(event.key === ']');
  } else if ((event.key === 'b' || event.key === 'B') && !el.drawBone.disabled) {
    el.drawBone.click();
  } else if (moves[event.key] && event.altKey) {
    // Taken even when it does nothing: Alt+Left would otherwise go back a page.
    if (grip && page.method.turnsPins) {
      leaveFrame();
      turnGrip(snapshot(), grip, turns[event.key] * KEY_TURN_STEP);
      commit();
    } else if (grip) {
      say(cannotTurn());
    }
  } else if (moves[event.key] && grip) {
    const s = view.toScreen(gripPoint(snapshot(), grip));
    moveGripTo(grip, view.toWorld([s[0] + KEY_STEP * moves[event.key][0], s[1] + KEY_STEP * moves[event.key][1]]));
    commit();
  } else {
    return;
  }
  event.preventDefault();
});

/// Zooms by `factor` about the canvas's centre (the + and − keys and buttons).
function zoomCentre(factor) {
  if (!page.shape) return;
  view.zoomBy(view.area.map((x) => x / 2), factor);
  redraw();
  refreshHint();
}

function toggleHelp() {
  if (el.help.open) el.help.close();
  else el.help.showModal();
}

const typing = (target) => Boolean(target && target.closest && target.closest('input, select, textarea'));

document.addEventListener('keydown', (event) => {
  if (event.ctrlKey || event.metaKey) {
    if (event.altKey) return;
    const key = event.key.toLowerCase();
    if (key === 'z' && !event.shiftKey) applySnapshot(history.undo());
    else if ((key === 'z' && event.shiftKey) || key === 'y') applySnapshot(history.redo());
    else return;
    event.preventDefault();
    return;
  }
  if (event.altKey || typing(event.target)) return;
  if (event.key === '?') toggleHelp();
  else if (el.help.open) return;
  else if (event.key === 'f' || event.key === 'F') fitView();
  else if (event.key === '+' || event.key === '=') zoomCentre(ZOOM_STEP);
  else if (event.key === '-' || event.key === '_') zoomCentre(1 / ZOOM_STEP);
  else return;
  event.preventDefault();
});

el.fit.addEventListener('click', fitView);
el.zoomIn.addEventListener('click', () => zoomCentre(ZOOM_STEP));
el.zoomOut.addEventListener('click', () => zoomCentre(1 / ZOOM_STEP));
el.helpButton.addEventListener('click', toggleHelp);

// The side panel: beside the canvas, collapsible; on a phone a drawer over
// the bottom of the canvas, closed until asked for.
const narrow = window.matchMedia('(max-width: 700px)');
function updatePanelToggle() {
  el.panelToggle.setAttribute('aria-expanded', String(getComputedStyle(el.panel).display !== 'none'));
}
el.panelToggle.addEventListener('click', () => {
  document.body.classList.toggle(narrow.matches ? 'panel-open' : 'panel-closed');
  updatePanelToggle();
});
narrow.addEventListener('change', updatePanelToggle);

el.undo.addEventListener('click', () => applySnapshot(history.undo()));
el.redo.addEventListener('click', () => applySnapshot(history.redo()));
el.reset.addEventListener('click', () => {
  resetHandles(snapshot());
  commit();
});
el.clear.addEventListener('click', () => {
  page.pins = [];
  page.bones = [];
  page.selected = null;
  commit();
});
el.wireframe.addEventListener('change', redraw);
el.pinFront.addEventListener('click', () => restackSelected(true));
el.pinBack.addEventListener('click', () => restackSelected(false));
el.remesh.addEventListener('click', remesh);

el.drawBone.addEventListener('click', () => {
  page.boneMode = !page.boneMode;
  if (!page.boneMode) page.draft = null;
  updateButtons();
  say(page.boneMode ? 'Drag on the shape to draw a bone, from its root to its tip (Escape cancels).'
                    : 'Drawing a bone cancelled.');
});

// Stretchy bones take their ends as they are; rigid ones go back to their
// rest length (what the server's transform does with them anyway).
el.boneStretch.addEventListener('change', () => {
  if (!page.bones.length) return;
  if (!el.boneStretch.checked) {
    keepBoneLengths(snapshot());
    commit();
  } else {
    requestUpdate();
  }
});

el.method.addEventListener('change', () => {
  clearError();
  page.method = methodById(el.method.value);
  el.weightsPanel.hidden = !page.method.hasWeights;
  el.weightsImg.hidden = true;
  if (!page.method.bones) {
    page.draft = null;
    if (page.selected && page.selected.kind === 'bone') page.selected = null;
  }
  updateButtons();
  redraw();
  showHint();
  requestUpdate(); // the same handles and targets, under the new method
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
    showError(new Error('Add a pin or a bone first: each one is a handle.'));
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
/// The depth members of a render of the pose on screen: the pins' depths
/// when the session holds the page's pins, else the triangles' depths made
/// from them (the same order), nothing without pins.
function depthMembers() {
  const { shape } = page;
  if (!page.pins.length) return {};
  const depths = page.pins.map((p) => p.depth || 0);
  if (page.sessionPins === pinSetKey(snapshot())) return { pin_depth: depths };
  if (depths.every((d) => d === depths[0])) return {};
  return { triangle_depth: [...triangleDepths(shape.rest, shape.triangles, page.pins.map((p) => p.point), depths)] };
}

/// The PNG download: a cut-out rendered by the server at the picture's
/// resolution, with the pins' depths; a mesh as drawn on the canvas.
el.savePng.addEventListener('click', async () => {
  if (!page.shape.image) {
    el.canvas.toBlob((blob) => download(blob, `${baseName()}.png`), 'image/png');
    return;
  }
  clearError();
  try {
    const blob = await api.renderPng(page.shape.id, { vertices: page.vertices, background: 'transparent',
                                                      ...depthMembers() });
    download(blob, `${baseName()}.png`);
  } catch (err) {
    showError(err);
  }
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
  updatePanelToggle();
}).observe(el.canvas);

// ---- start ------------------------------------------------------------------

// Read-only view of the page's state, for the browser tests and for debugging.
window.deformPage = {
  get shapeId() { return page.shape && page.shape.id; },
  get vertices() { return page.vertices; },
  get pins() { return page.pins; },
  // Where each pin's point is on the pose on screen (heldPoint).
  get pinned() { return page.shape ? page.pins.map((p) => heldPoint(p, page.vertices)) : []; },
  get bones() { return page.bones; },
  get selected() { return page.selected; },
  get idle() { return deformer.idle && blender.idle && !framePending; },
  get mode() { return page.mode; },
  get keys() { return timeline.keys.map((k) => k.name); },
  get playing() { return timeline.playing; },
  get updates() { return page.updates; },
  get frames() { return page.frames; },
  get shapeFrames() { return page.shapeFrames; },
  get roundTrips() { return [...page.roundTrips]; },
  // The order the triangles are drawn in (indices), or null for their own order.
  get drawOrder() { return page.shape && page.shape.textured ? page.shape.textured.order : null; },
  // The triangles drawn, {full, coarse}: the latter while a pin is dragged.
  get triangleCounts() { return page.shape && page.shape.textured ? page.shape.textured.triangleCounts : null; },
  // The number of vertices the display mesh is drawn from while dragged (0 for none).
  get displayVertexCount() {
    const reps = page.shape && page.shape.textured && page.shape.textured.displayVertices;
    return reps ? reps.length : 0;
  },
  get textured() { return page.shape && page.shape.textured ? page.shape.textured.backend : null; },
  // The WebGL contexts the page's drawers hold.
  get contexts() { return TexturedMesh.open; },
  get scale() { return view.scale; },
  toScreen: (p) => view.toScreen(p),
  toWorld: (s) => view.toWorld(s),
};

el.method.replaceChildren(...METHODS.map((m) => new Option(m.label, m.id)));
// The same densities as for an upload.
el.remeshDensity.replaceChildren(...[...el.density.options].map((o) => new Option(o.text, o.value, false, o.selected)));
el.weightsPanel.hidden = !page.method.hasWeights;
updateButtons();
view.resize();
updatePanelToggle();
refreshShapes(api.addressedShape())
  .then((id) => (id ? loadShape(id) : showHint()))
  .catch(showError);
