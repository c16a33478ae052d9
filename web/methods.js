// The deformation methods the page offers. Each one turns the page's handles
// ({pins, bones}, see handles.js) into a server-side set-up (`prepare`, run once
// per handle set, which `setupKey` names) and a per-drag request (`deform`,
// run for every new set of targets). A new method gets an entry here, in the
// order of the server's table of methods (see the README's "Adding a deform
// method"; tests/server/methods_test.cpp reads this list).
//
// `setup` names the kind of set-up: methods with the same kind share it, so
// switching between them sends only the new deform request. The pin methods
// use the pins alone; LBS also takes the bones (`bones`). The methods marked
// `turnsPins` (ARAP, two-step ARAP and LBS) also take each pin's rotation.
//
// `prepare` resolves to null when the page no longer needs its set-up, and
// else to what the server says of each pin, in pin order (null for a pin it
// said nothing of): the pin methods hold the point itself, {vertex} or
// {triangle, barycentric} (handles.js heldOf); LBS snaps it to a vertex,
// {rest, vertex}. `deform` gets these back as `said`, in pin order.
//
// On shapes of BINARY_MIN_VERTICES vertices or more the pin methods send
// and receive float32 vertex blocks (README "Binary vertex blocks"): about
// a fifth of the JSON's bytes, and no parsing. Smaller shapes keep the JSON
// form and its full float64 precision. On such a shape ARAP also runs no
// fine iteration while a pin is dragged (`dragging`), only its multi-level
// start: the server starts each solve from the pose before, moved by its
// coarse levels' answer, which on the bench bar leaves the answers 0.3–0.4%
// above converged in about half the time of one more iteration; the request
// sent when the drag ends runs the full ARAP_ITERATIONS. (A shape whose pins'
// set-up has no coarse levels runs one iteration instead.) While a large
// shape is drawn from its display mesh (`subset`: texture.js), the answers
// carry only the display mesh's vertices (`return_vertices`), the others
// kept from the pose before (`pose`) until the full answer when the drag ends.
import * as api from './api.js';
import { pairsOf } from './geometry.js';
import { handleSetKey, handlesJson, heldOf, pinSetKey, pinsJson, targetsBlock, targetsJson,
         transformsJson } from './handles.js';

const JOB_POLL_MS = 150;
export const BINARY_MIN_VERTICES = 20000;
const ARAP_ITERATIONS = 10;
const ARAP_DRAG_ITERATIONS = 0; // fine iterations per request while a large shape is dragged

const subsetText = new WeakMap(); // subset (Int32Array) → its JSON text

/// One deform of a pin method: `method` with the pins' targets (turned
/// ones with their angles under `turns`) and `extra` members (iterations);
/// binary for a shape of `vertexCount` ≥ BINARY_MIN_VERTICES. With `subset`
/// (vertex indices) and `pose` (#V×2, the pose before), only the subset's
/// vertices come back, the others are the pose's. Resolves to {vertices:
/// #V×2, timing: {precompute, solve, total}, iterations}.
async function pinDeform(shapeId, handles, { method, turns, extra = {}, vertexCount = 0, subset = null, pose = null }) {
  if (subset && pose && pose.length === vertexCount && vertexCount >= BINARY_MIN_VERTICES) {
    if (!subsetText.has(subset)) subsetText.set(subset, JSON.stringify(Array.from(subset)));
    const r = await api.deformSubset(shapeId, { method, targets: targetsJson(handles, { turns }), ...extra },
                                     subsetText.get(subset));
    const vertices = pose.slice();
    for (let i = 0; i < subset.length; ++i) vertices[subset[i]] = [r.vertices[2 * i], r.vertices[2 * i + 1]];
    return { vertices, timing: r.timing, iterations: r.iterations };
  }
  if (vertexCount >= BINARY_MIN_VERTICES) {
    const { targets, angles } = targetsBlock(handles, { turns });
    const r = await api.deformBinary(shapeId, targets, { method, ...extra, ...(angles ? { angles } : {}) });
    return { vertices: pairsOf(r.vertices), timing: r.timing, iterations: r.iterations };
  }
  const r = await api.deform(shapeId, { method, targets: targetsJson(handles, { turns }), ...extra });
  return { vertices: r.vertices, timing: r.timing_ms, iterations: r.iterations };
}

/// Polls a weight job until it is done; calls onProgress(0..1) meanwhile.
/// Resolves to false, without waiting further, once `isStale()` says that the
/// page no longer needs this result (a newer handle set replaces it).
async function waitForJob(jobId, onProgress, isStale) {
  for (;;) {
    const job = await api.getJob(jobId);
    if (job.status === 'done') return true;
    if (job.status === 'failed') {
      const e = job.error || {};
      throw new api.ApiError(200, e.code || 'job_failed', e.message || 'the weight computation failed', e.field);
    }
    onProgress(job.progress);
    await new Promise((resolve) => setTimeout(resolve, JOB_POLL_MS));
    if (isStale()) return false;
  }
}

/// What the server says of a pin from a resolved point handle of PUT /handles.
const handleResolution = (h) => (h && h.type === 'point'
  ? { rest: h.rest_from, vertex: h.vertices.length === 1 ? h.vertices[0] : undefined } : null);

const multiLevel = new Map(); // shape id → whether its pins' set-up has coarse levels (its last PUT /pins)

async function setPins(shapeId, handles) {
  const body = await api.setPins(shapeId, pinsJson(handles));
  multiLevel.set(shapeId, (body.solver && body.solver.coarse_levels) > 0);
  return body.pins.map(heldOf);
}

/// A method whose control points are the session's pins (PUT /pins), with
/// one target per pin. The server checks how many pins it needs and says so
/// in a 422, which the page shows as it is.
function pinMethod(id, label, short, { turnsPins = false } = {}) {
  return {
    id,
    label,
    short,
    setup: 'pins',
    turnsPins,
    setupKey: pinSetKey,
    handleCount: ({ pins }) => pins.length,
    prepare: setPins,
    async deform(shapeId, handles, { vertexCount, subset, pose } = {}) {
      const r = await pinDeform(shapeId, handles, { method: id, turns: turnsPins, vertexCount, subset, pose });
      const pre = r.timing && r.timing.precompute;
      return { vertices: r.vertices, timing: r.timing, detail: pre > 0 ? `precompute ${pre.toFixed(2)} ms` : '' };
    },
  };
}

export const METHODS = [
  {
    id: 'arap',
    label: 'ARAP (as-rigid-as-possible)',
    short: 'ARAP',
    setup: 'pins',
    turnsPins: true,
    setupKey: pinSetKey,
    handleCount: ({ pins }) => pins.length,
    prepare: setPins,
    async deform(shapeId, handles, { vertexCount, dragging = false, subset, pose } = {}) {
      // Without coarse levels no iteration would leave the shape behind its pins.
      const iterations = dragging && vertexCount >= BINARY_MIN_VERTICES
        ? (multiLevel.get(shapeId) ? ARAP_DRAG_ITERATIONS : 1) : ARAP_ITERATIONS;
      const r = await pinDeform(shapeId, handles, { method: 'arap', turns: true, extra: { iterations }, vertexCount,
                                                    subset, pose });
      const detail = r.iterations === 0 ? 'coarse levels only, while dragged' : `${r.iterations} iterations`;
      return { vertices: r.vertices, timing: r.timing, detail };
    },
  },
  pinMethod('arap-two-step', 'Two-step ARAP (closed form)', 'Two-step ARAP', { turnsPins: true }),
  {
    id: 'lbs',
    label: 'LBS (bounded biharmonic weights)',
    short: 'LBS',
    setup: 'handles',
    hasWeights: true,
    bones: true,
    turnsPins: true,
    // Handles go in the order pins, then bones: the weights' order too.
    setupKey: handleSetKey,
    handleCount: ({ pins, bones }) => pins.length + bones.length,
    async prepare(shapeId, handles, onProgress, isStale) {
      const { status, body } = await api.setHandles(shapeId, handlesJson(handles));
      let resolved = body.handles;
      if (status === 202) {
        onProgress(0);
        if (!(await waitForJob(body.job, onProgress, isStale))) return null;
        resolved = (await api.getShape(shapeId)).handles || [];
      }
      return handles.pins.map((_, i) => handleResolution(resolved[i]));
    },
    async deform(shapeId, handles, { stretch = false, said = [] } = {}) {
      const centres = handles.pins.map((p, i) => (said[i] && said[i].rest) || p.point);
      const r = await api.deform(shapeId, { method: 'lbs', transforms: transformsJson(handles, stretch, centres) });
      return { vertices: r.vertices, timing: r.timing_ms, detail: 'linear blend' };
    },
  },
  pinMethod('mls-rigid', 'MLS rigid (moving least squares, ≥ 2 pins)', 'MLS rigid'),
  pinMethod('mls-similarity', 'MLS similarity (≥ 2 pins)', 'MLS similarity'),
  pinMethod('mls-affine', 'MLS affine (≥ 3 pins)', 'MLS affine'),
  pinMethod('affine', 'Affine, least squares (≥ 3 pins)', 'Affine'),
  pinMethod('tps', 'Thin-plate spline (≥ 3 pins)', 'Thin-plate spline'),
];

export const methodById = (id) => METHODS.find((m) => m.id === id) || METHODS[0];
