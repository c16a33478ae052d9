// The deformation methods the page offers. Each one turns the page's pins
// into a server-side set-up (`prepare`, run once per pin set) and a per-drag
// request (`deform`, run for every new set of targets). Adding a method is
// adding an entry here.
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

export const METHODS = [
  {
    id: 'arap',
    label: 'ARAP (as-rigid-as-possible)',
    async prepare(shapeId, pins) {
      await api.setPins(shapeId, pins.map((p) => ({ vertex: p.vertex })));
    },
    async deform(shapeId, pins) {
      const r = await api.deform(shapeId, { method: 'arap', targets: pins.map((p) => p.target), iterations: 10 });
      return { vertices: r.vertices, timing: r.timing_ms, detail: `${r.iterations} iterations` };
    },
  },
  {
    id: 'lbs',
    label: 'LBS (bounded biharmonic weights)',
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
];

export const methodById = (id) => METHODS.find((m) => m.id === id) || METHODS[0];
