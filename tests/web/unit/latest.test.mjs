// Latest (web/latest.js): one run at a time, and the requests made during a
// run folded into a single further run that sees the newest state.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { Latest } from '../../../web/latest.js';

/// A promise with its resolve function, for a run the test ends by hand.
function gate() {
  let open;
  const promise = new Promise((resolve) => { open = resolve; });
  return { promise, open };
}

/// Lets pending promise callbacks run.
const flush = () => new Promise((resolve) => setImmediate(resolve));

/// A job whose runs wait for the test to end them; records what each run
/// saw of `state` and how many ran at once.
function heldJob(state) {
  const job = { seen: [], gates: [], running: 0, mostAtOnce: 0 };
  job.work = async () => {
    job.running++;
    job.mostAtOnce = Math.max(job.mostAtOnce, job.running);
    job.seen.push(state.value);
    const g = gate();
    job.gates.push(g);
    await g.promise;
    job.running--;
  };
  return job;
}

test('a request on an idle queue runs the job once and is idle again after it', async () => {
  let runs = 0;
  const latest = new Latest(async () => { runs++; }, assert.fail);
  assert.equal(latest.idle, true);
  const done = latest.request();
  assert.equal(latest.idle, false, 'busy while the run is in flight');
  await done;
  assert.equal(runs, 1);
  assert.equal(latest.idle, true);
});

test('requests made during a run fold into one further run that sees the newest state', async () => {
  const state = { value: 0 };
  const job = heldJob(state);
  const latest = new Latest(job.work, assert.fail);
  const first = latest.request();
  for (let k = 1; k <= 5; k++) {
    state.value = k;
    await latest.request(); // resolves at once: folded into the next run
  }
  assert.deepEqual(job.seen, [0], 'no second run while the first is in flight');
  job.gates[0].open();
  await flush();
  assert.deepEqual(job.seen, [0, 5], 'one more run, with the newest value; the superseded ones are dropped');
  assert.equal(latest.idle, false);
  job.gates[1].open();
  await first;
  assert.deepEqual(job.seen, [0, 5]);
  assert.equal(job.mostAtOnce, 1, 'never two runs at once');
  assert.equal(latest.idle, true);
});

test('no run follows when nothing was asked for during the last one', async () => {
  const state = { value: 'a' };
  const job = heldJob(state);
  const latest = new Latest(job.work, assert.fail);
  const done = latest.request();
  job.gates[0].open();
  await done;
  await flush();
  assert.deepEqual(job.seen, ['a']);
  // A later request starts afresh.
  state.value = 'b';
  const again = latest.request();
  job.gates[1].open();
  await again;
  assert.deepEqual(job.seen, ['a', 'b']);
});

test('a failed run goes to onError and drops the requests made during it', async () => {
  const state = { value: 0 };
  const errors = [];
  let runs = 0;
  const failing = gate();
  const latest = new Latest(async () => {
    runs++;
    if (runs === 1) {
      await failing.promise;
      throw new Error('refused');
    }
  }, (err) => errors.push(err.message));
  const done = latest.request();
  state.value = 1;
  latest.request();
  failing.open();
  await done;
  assert.deepEqual(errors, ['refused']);
  assert.equal(runs, 1, 'the request made during the failed run was dropped');
  assert.equal(latest.idle, true);
});

test('a request that onError makes is run', async () => {
  let runs = 0;
  const latest = new Latest(async () => {
    runs++;
    if (runs === 1) throw new Error('try again');
  }, () => { latest.request(); });
  await latest.request();
  assert.equal(runs, 2);
  assert.equal(latest.idle, true);
});

test('a run that throws synchronously is caught as well', async () => {
  const errors = [];
  const latest = new Latest(() => { throw new TypeError('bad state'); }, (err) => errors.push(err));
  await latest.request();
  assert.equal(errors.length, 1);
  assert.ok(errors[0] instanceof TypeError);
  assert.equal(latest.idle, true);
});
