// The page's guidance (web/hints.js): the hint for each state of the editor.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { computingWeights, hintFor, remeshMessage } from '../../../web/hints.js';

const ARAP = { short: 'ARAP', bones: false, turnsPins: true };
const MLS = { short: 'MLS rigid', bones: false, turnsPins: false };
const LBS = { short: 'LBS', bones: true, turnsPins: true };
const state = (more) => ({ hasShape: true, method: MLS, pins: 0, ...more });

test('the hints lead from no pin to a bend', () => {
  assert.match(hintFor(state({})), /^Click the shape to pin it\.$/);
  assert.match(hintFor(state({ pins: 1 })), /^Drag the pin to move the shape; add a second pin\./);
  assert.match(hintFor(state({ pins: 2 })), /^Two pins turn the shape; add a third to bend it\./);
  assert.match(hintFor(state({ pins: 3 })), /Drag a pin to bend the shape/);
});

test('LBS offers bones with no handles, and counts them as handles', () => {
  assert.match(hintFor(state({ method: LBS })), /Shift\+drag on it to draw a bone/);
  assert.match(hintFor(state({ method: LBS, pins: 0, bones: 1 })), /add a second pin/);
  assert.doesNotMatch(hintFor(state({ method: LBS, pins: 2, bones: 1 })), /Two pins/, 'a bone bends as well');
  assert.match(hintFor(state({ method: MLS, pins: 0, bones: 1 })), /^Click the shape/, 'bones do not count elsewhere');
});

test('the methods that turn pins say how', () => {
  assert.match(hintFor(state({ method: ARAP, pins: 1 })), /ring or Alt\+wheel/);
  assert.doesNotMatch(hintFor(state({ method: MLS, pins: 1 })), /ring/);
});

test('a part left behind and a shape out of view are said first', () => {
  assert.match(hintFor(state({ pins: 2, parts: 2, unheld: 1 })), /^One part of the shape has no pin and stays behind/);
  assert.match(hintFor(state({ pins: 2, parts: 4, unheld: 3 })), /^3 parts of the shape have no pin/);
  assert.match(hintFor(state({ pins: 2, parts: 2, unheld: 0 })), /^Every part has a pin/,
               'two pins on two parts do not turn anything');
  assert.match(hintFor(state({ pins: 2, offView: 'outside' })), /press F \(or Fit\)/);
  assert.match(hintFor(state({ pins: 3, offView: 'partly' })), /F fits it/);
  assert.match(hintFor({ hasShape: false, method: MLS, pins: 0 }), /No shapes yet/);
});

test('the weights progress reads as a percentage once there is a figure', () => {
  assert.equal(computingWeights(0), 'Computing weights…');
  assert.equal(computingWeights(0.426), 'Computing weights… 43 %');
});

test('a cut-out meshed again says how many pins it kept and why the others went', () => {
  assert.equal(remeshMessage({ vertices: 1234, before: 300, kept: 2 }),
               'Meshed again: 1,234 vertices (was 300); 2 pins kept, at rest.');
  assert.equal(remeshMessage({ vertices: 80, before: 300, kept: 1, outside: 1 }),
               'Meshed again: 80 vertices (was 300); 1 pin kept, at rest; 1 pin dropped (its point is outside the new outline).');
  assert.equal(remeshMessage({ vertices: 80, before: 300, kept: 0, outside: 2, shared: 1 }),
               'Meshed again: 80 vertices (was 300); 0 pins kept, at rest; 3 pins dropped ' +
               '(2 outside the new outline, 1 on a vertex another pin holds).');
  assert.match(remeshMessage({ vertices: 80, before: 300, kept: 1, shared: 1 }),
               /1 pin dropped \(its point is on a vertex another pin holds\)\.$/);
  assert.equal(remeshMessage({ vertices: 80, before: 300, kept: 2, bones: { kept: 0, dropped: 0 } }),
               'Meshed again: 80 vertices (was 300); 2 pins kept, at rest.');
  assert.equal(remeshMessage({ vertices: 80, before: 300, kept: 0, bones: { kept: 1, dropped: 0 } }),
               'Meshed again: 80 vertices (was 300); 0 pins kept, at rest. 1 bone kept, at rest.');
  assert.equal(remeshMessage({ vertices: 80, before: 300, kept: 1, outside: 1, bones: { kept: 2, dropped: 1 } }),
               'Meshed again: 80 vertices (was 300); 1 pin kept, at rest; 1 pin dropped (its point is outside ' +
               'the new outline). 2 bones kept, at rest; 1 bone dropped (it leaves the new outline).');
});
