// Hit tests (web/hit.js): which pin, bone end or bone is under a point of the
// canvas, with reaches in CSS pixels whatever the zoom.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { BONE_END_REACH, BONE_REACH, PIN_REACH, RING_REACH, boneAt, gripAt, handleAt, onRing, turnAngle } from '../../../web/hit.js';
import { BONE_END_RADIUS, BONE_WIDTH, PIN_RADIUS, RING_RADIUS } from '../../../web/view.js';

const TINY = 1e-6; // CSS pixels: just past a reach

/// Mesh units → CSS pixels at `scale` pixels per unit, the mesh origin at [100, 50].
const zoom = (scale) => (p) => [p[0] * scale + 100, p[1] * scale + 50];
const identity = (p) => p;

const pin = (target) => ({ vertex: 0, rest: target, target, rotate: 0 });
const bone = (from, to) => ({ restFrom: from, restTo: to, from, to });
const NONE = { pins: [], bones: [] };

test('the reaches are the drawn sizes plus the same slack', () => {
  assert.ok(PIN_REACH > PIN_RADIUS && BONE_END_REACH > BONE_END_RADIUS && BONE_REACH > BONE_WIDTH / 2);
  assert.equal(PIN_REACH - PIN_RADIUS, BONE_REACH - BONE_WIDTH / 2);
  assert.equal(BONE_END_REACH, BONE_END_RADIUS + 1 + (PIN_REACH - PIN_RADIUS), 'both ends reach as far as the root');
});

test('nothing is hit where there are no handles', () => {
  assert.equal(gripAt(NONE, [0, 0], identity), null);
  assert.equal(boneAt(NONE, [0, 0], identity), -1);
  assert.equal(handleAt(NONE, [0, 0], identity), null);
});

test('a pin is hit up to its reach, inclusive, and not beyond', () => {
  const handles = { pins: [pin([0, 0])], bones: [] };
  assert.deepEqual(gripAt(handles, [0, 0], identity), { kind: 'pin', index: 0 });
  assert.deepEqual(gripAt(handles, [PIN_REACH, 0], identity), { kind: 'pin', index: 0 }, 'on the boundary');
  assert.equal(gripAt(handles, [PIN_REACH + TINY, 0], identity), null, 'just outside');
  assert.equal(gripAt(handles, [0, -(PIN_REACH + TINY)], identity), null);
});

test('the reach is in screen pixels, whatever the zoom', () => {
  const handles = { pins: [pin([10, 10])], bones: [] };
  for (const scale of [0.1, 1, 25]) {
    const toScreen = zoom(scale);
    const at = toScreen([10, 10]);
    assert.ok(gripAt(handles, [at[0] + PIN_REACH - TINY, at[1]], toScreen), `inside at ×${scale}`);
    assert.equal(gripAt(handles, [at[0] + PIN_REACH + TINY, at[1]], toScreen), null, `outside at ×${scale}`);
  }
});

test('of two grips in reach the nearer wins, and the first in order on a tie', () => {
  const handles = { pins: [pin([0, 0]), pin([8, 0])], bones: [bone([4, 4], [40, 4])] };
  assert.deepEqual(gripAt(handles, [5, 0], identity), { kind: 'pin', index: 1 });
  assert.deepEqual(gripAt(handles, [3, 0], identity), { kind: 'pin', index: 0 });
  assert.deepEqual(gripAt(handles, [4, 0], identity), { kind: 'pin', index: 0 }, 'halfway between the pins');
  assert.deepEqual(gripAt(handles, [4, 4], identity), { kind: 'bone', index: 0, end: 'from' }, 'on the root');
  const stacked = { pins: [pin([4, 4])], bones: [bone([4, 4], [40, 4])] };
  assert.deepEqual(gripAt(stacked, [4, 6], identity), { kind: 'pin', index: 0 }, 'a pin before a bone end');
});

test('either end of a bone is a grip within its reach', () => {
  const handles = { pins: [], bones: [bone([0, 0], [100, 0])] };
  assert.deepEqual(gripAt(handles, [100 + BONE_END_REACH, 0], identity), { kind: 'bone', index: 0, end: 'to' });
  assert.deepEqual(gripAt(handles, [0, -BONE_END_REACH], identity), { kind: 'bone', index: 0, end: 'from' });
  assert.equal(gripAt(handles, [50, 0], identity), null, 'the middle of a bone is no grip');
});

test('a bone is under a point within its reach of the segment, the first of crossing bones', () => {
  const handles = { pins: [], bones: [bone([0, 0], [100, 0]), bone([50, -50], [50, 50])] };
  assert.equal(boneAt(handles, [30, BONE_REACH], identity), 0, 'on the boundary');
  assert.equal(boneAt(handles, [30, BONE_REACH + TINY], identity), -1);
  assert.equal(boneAt(handles, [50, 0], identity), 0, 'where they cross');
  assert.equal(boneAt(handles, [50, 30], identity), 1);
  assert.equal(boneAt(handles, [100 + BONE_REACH + TINY, 0], identity), -1, 'past the tip');
});

test('handleAt prefers a grip, else takes the nearer end of the bone under the point', () => {
  const handles = { pins: [pin([30, 2])], bones: [bone([0, 0], [100, 0])] };
  assert.deepEqual(handleAt(handles, [30, 0], identity), { kind: 'pin', index: 0 }, 'a pin on the bone');
  assert.deepEqual(handleAt(handles, [60, 0], identity), { kind: 'bone', index: 0, end: 'to' });
  assert.deepEqual(handleAt(handles, [45, 0], identity), { kind: 'bone', index: 0, end: 'from' });
  assert.deepEqual(handleAt(handles, [50, 0], identity), { kind: 'bone', index: 0, end: 'from' }, 'halfway: the root');
  assert.equal(handleAt(handles, [50, 20], identity), null);
});

test('bones left out of the handles are never hit', () => {
  const all = { pins: [pin([0, 0])], bones: [bone([20, 0], [80, 0])] };
  const pinsOnly = { pins: all.pins, bones: [] };
  assert.ok(handleAt(all, [50, 0], identity));
  assert.equal(handleAt(pinsOnly, [50, 0], identity), null);
  assert.equal(gripAt(pinsOnly, [20, 0], identity), null);
  assert.deepEqual(handleAt(pinsOnly, [0, 1], identity), { kind: 'pin', index: 0 });
});

test('the turning ring is hit on its circle, not at its centre or far outside', () => {
  const c = [100, 100];
  assert.equal(onRing(c, [100 + RING_RADIUS, 100]), true);
  assert.equal(onRing(c, [100, 100 - RING_RADIUS - RING_REACH]), true, 'at the edge of its reach');
  assert.equal(onRing(c, [100, 100]), false, 'the pin itself');
  assert.equal(onRing(c, [100 + RING_RADIUS + RING_REACH + 1, 100]), false);
});

test('turnAngle is clockwise on screen and takes the short way round', () => {
  const c = [0, 0];
  assert.ok(Math.abs(turnAngle(c, [10, 0], [0, 10]) - 90) < 1e-9, 'right to down: a quarter turn clockwise');
  assert.ok(Math.abs(turnAngle(c, [0, 10], [10, 0]) + 90) < 1e-9);
  assert.ok(Math.abs(turnAngle(c, [-10, 1], [-10, -1]) - 11.42) < 0.01, 'across ±180°: the short way');
  assert.ok(Math.abs(turnAngle(c, [-10, -1], [-10, 1]) + 11.42) < 0.01);
});
