// The deformation methods the page offers. Each one turns the page's pins
// into a server-side set-up (`prepare`, run once per pin set) and a per-drag
// request (`deform`, run for every new set of targets). Adding a method is
// adding an entry here.
//
// `setup` names the kind of set-up: methods with the same kind share it, so
// switching between them sends only the new deform request.
import * as api from './api.js';

const JOB_POLL_MS = 150;

async function waitForJob(jobId, onProgress) {
  for (;;) {
    const job = await api.getJob(jobId);
    if (job.status === 'done') return job.result;
    if (job.status === 'failed') {
      const e = job.error || {};
      throw new api.ApiError(200, e.code || 'job_failed', e.message || 'the weight computation failed', e.field);
    }
    onProgress(job.progress);
    await new Promise((resolve) => setTimeout(resolve, JOB_POLL_MS));
  }
}

const setPins = (shapeId, pins) => api.setPins(shapeId, pins.map((p) => ({ vertex: p.vertex })));

/// A method whose control points are the session's pins (PUT /pins), with
/// one target per pin. The server checks how many pins it needs and says so
/// in a 422, which the page shows as it is.
function pinMethod(id, label, short, options = {}) {
  return {
    id,
    label,
    short,
    setup: 'pins',
    prepare: setPins,
    async deform(shapeId, pins) {
      const r = await api.deform(shapeId, { method: id, targets: pins.map((p) => p.target), ...options });
      const pre = r.timing_ms && r.timing_ms.precompute;
      return { vertices: r.vertices, timing: r.timing_ms, detail: pre > 0 ? `precompute ${pre.toFixed(2)} ms` : '' };
    },
  };
}

export const METHODS = [
  {
    id: 'arap',
    label: 'ARAP (as-rigid-as-possible)',
    short: 'ARAP',
    setup: 'pins',
    prepare: setPins,
    async deform(shapeId, pins) {
      const r = await api.deform(shapeId, { method: 'arap', targets: pins.map((p) => p.target), iterations: 10 });
      return { vertices: r.vertices, timing: r.timing_ms, detail: `${r.iterations} iterations` };
    },
  },
  pinMethod('arap-two-step', 'Two-step ARAP (closed form)', 'Two-step ARAP'),
  {
    id: 'lbs',
    label: 'LBS (bounded biharmonic weights)',
    short: 'LBS',
    setup: 'handles',
    hasWeights: true,
    async prepare(shapeId, pins, onProgress) {
      const handles = pins.map((p) => ({ type: 'point', point: p.rest }));
      const { status, body } = await api.setHandles(shapeId, handles);
      if (status === 202) {
        onProgress(0);
        await waitForJob(body.job, onProgress);
      }
    },
    async deform(shapeId, pins) {
      const r = await api.deform(shapeId, { method: 'lbs', transforms: pins.map((p) => ({ target: p.target })) });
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
