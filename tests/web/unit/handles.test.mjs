// The handle model (web/handles.js): grips, edits and the API's JSON.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import {
  addBone, addPin, allGrips, gripPoint, handleSetKey, handlesJson, heldOf, keepBoneLengths, moveGrip, nextGrip, pinSetKey,
  pinsFromSession, pinsJson, posedPin, removeHandle, resetHandles, restLength, sameGrip, targetsBlock, targetsJson, transformsJson,
  turnGrip,
} from '../../../web/handles.js';

const CLOSE = 1e-9; // mesh units within which two points count as equal

function assertNear(actual, expected, message) {
  assert.ok(Math.hypot(actual[0] - expected[0], actual[1] - expected[1]) < CLOSE,
            `${message}: ${JSON.stringify(actual)} ≠ ${JSON.stringify(expected)}`);
}

/// A pin at the rest point `point`, taken to `target` and turned by `rotate`.
const pin = (point, target = point, rotate = 0) => ({ point, target, rotate });
const bone = (restFrom, restTo, from = restFrom, to = restTo) => ({ restFrom, restTo, from, to });
/// Two pins and a bone of rest length 10 along x, its tip moved.
const sample = () => ({
  pins: [pin([0, 0], [1, 2]), pin([20, 0], [20, 5], 30)],
  bones: [bone([0, 10], [10, 10], [0, 10], [0, 20])],
});
const PIN0 = { kind: 'pin', index: 0 };
const PIN1 = { kind: 'pin', index: 1 };
const ROOT = { kind: 'bone', index: 0, end: 'from' };
const TIP = { kind: 'bone', index: 0, end: 'to' };

test('grips are the same only with the same kind, index and end', () => {
  assert.equal(sameGrip(PIN0, { kind: 'pin', index: 0 }), true);
  assert.equal(sameGrip(PIN0, PIN1), false);
  assert.equal(sameGrip(ROOT, TIP), false);
  assert.equal(sameGrip({ kind: 'bone', index: 0 }, PIN0), false);
  assert.equal(sameGrip(null, PIN0), false);
  assert.equal(sameGrip(null, null), false);
});

test('the grips are the pins, then the root and the tip of each bone', () => {
  assert.deepEqual(allGrips(sample()), [PIN0, PIN1, ROOT, TIP]);
  assert.deepEqual(allGrips({ pins: [], bones: [] }), []);
});

test('nextGrip walks the grips in order and wraps round', () => {
  const h = sample();
  assert.deepEqual(nextGrip(h, null), PIN0, 'nothing selected: the first');
  assert.deepEqual(nextGrip(h, PIN0), PIN1);
  assert.deepEqual(nextGrip(h, PIN1), ROOT);
  assert.deepEqual(nextGrip(h, TIP), PIN0, 'the last wraps to the first');
  assert.deepEqual(nextGrip(h, { kind: 'pin', index: 7 }), PIN0, 'a grip not among them: the first');
  assert.equal(nextGrip({ pins: [], bones: [] }, PIN0), null, 'no grips at all');
});

test('gripPoint is where a pin or a bone end is now', () => {
  const h = sample();
  assert.deepEqual(gripPoint(h, PIN1), [20, 5]);
  assert.deepEqual(gripPoint(h, ROOT), [0, 10]);
  assert.deepEqual(gripPoint(h, TIP), [0, 20]);
});

test('addPin pins a point once, unturned, with copies of its points', () => {
  const h = { pins: [], bones: [] };
  const point = [3.5, 4.25];
  const target = [5, 6];
  assert.deepEqual(addPin(h, point, target), { index: 0, added: true });
  assert.deepEqual(h.pins, [{ point: [3.5, 4.25], target: [5, 6], rotate: 0, depth: 0 }]);
  point[0] = target[0] = -1; // the caller's arrays, which the pin must not share
  assert.deepEqual(h.pins[0].point, [3.5, 4.25]);
  assert.deepEqual(h.pins[0].target, [5, 6]);
  assert.deepEqual(addPin(h, [0, 0], [0, 0]), { index: 1, added: true });
  assert.deepEqual(addPin(h, [3.5, 4.25], [9, 9]), { index: 0, added: false }, 'a point already pinned');
  assert.equal(h.pins.length, 2);
  assert.deepEqual(h.pins[0].target, [5, 6], 'and its pin is left as it was');
});

test('what the server says of a pin it holds is its vertex, or its triangle and barycentric weights', () => {
  assert.deepEqual(heldOf({ vertex: 3, rest: [1, 1] }), { vertex: 3 });
  const r = { point: [1.2, 0.9], rest: [1.2, 0.9], triangle: 4, barycentric: [0.2, 0.3, 0.5] };
  const held = heldOf(r);
  assert.deepEqual(held, { triangle: 4, barycentric: [0.2, 0.3, 0.5] });
  r.barycentric[0] = 9;
  assert.equal(held.barycentric[0], 0.2, 'a copy');
  const pose = [[0, 0], [10, 0], [0, 10], [5, 5], [10, 10]];
  const triangles = [[0, 1, 2], [0, 1, 2], [0, 1, 2], [0, 1, 2], [1, 4, 2]];
  assertNear(posedPin(held, pose, triangles), [5, 8], 'on the posed triangle (vertices 1, 4, 2)');
  assert.deepEqual(posedPin({ vertex: 3 }, pose, triangles), [5, 5], 'on the posed vertex');
});

test('addBone keeps a stretchy bone as drawn and brings a rigid one to its rest length', () => {
  const drawn = { restFrom: [0, 0], restTo: [10, 0], from: [0, 0], to: [0, 30] };
  const h = { pins: [], bones: [] };
  assert.equal(addBone(h, { ...drawn }, true), 0);
  assert.deepEqual(h.bones[0].to, [0, 30]);
  assert.equal(addBone(h, { ...drawn }, false), 1);
  assertNear(h.bones[1].to, [0, 10], 'rigid: rest length along the drawn direction');
  assert.deepEqual(h.bones[1].from, [0, 0]);
});

test('removeHandle takes off a pin, or the whole bone of either end', () => {
  const h = sample();
  removeHandle(h, PIN0);
  assert.deepEqual(h.pins.map((p) => p.point), [[20, 0]]);
  removeHandle(h, TIP);
  assert.deepEqual(h.bones, []);
  assert.equal(h.pins.length, 1);
});

test('moveGrip puts a pin\'s target on the point, as a copy', () => {
  const h = sample();
  const p = [7, 8];
  moveGrip(h, PIN1, p, false);
  p[0] = 0;
  assert.deepEqual(h.pins[1].target, [7, 8]);
  assert.deepEqual(h.pins[1].point, [20, 0], 'the point stays');
});

test('moveGrip on a stretchy bone moves the end taken alone', () => {
  const h = sample();
  moveGrip(h, TIP, [30, 40], true);
  assert.deepEqual(h.bones[0], bone([0, 10], [10, 10], [0, 10], [30, 40]));
  moveGrip(h, ROOT, [5, 5], true);
  assert.deepEqual(h.bones[0].from, [5, 5]);
  assert.deepEqual(h.bones[0].to, [30, 40]);
});

test('moveGrip on a rigid bone carries it by its root and swings it by its tip', () => {
  const h = sample();
  moveGrip(h, ROOT, [3, 14], false);
  assert.deepEqual(h.bones[0].from, [3, 14]);
  assert.deepEqual(h.bones[0].to, [3, 24], 'the tip moved with the root');
  moveGrip(h, TIP, [103, 14], false);
  assertNear(h.bones[0].to, [13, 14], 'the tip points at the pointer, the rest length away');
  assert.ok(Math.abs(restLength(h.bones[0]) - 10) < CLOSE);
  moveGrip(h, TIP, [3, 14], false);
  assertNear(h.bones[0].to, [13, 14], 'a pointer on the root gives no direction: the tip stays');
});

test('turnGrip turns a pin within [-180, 180) and swings a bone\'s tip clockwise on screen', () => {
  const h = sample();
  turnGrip(h, PIN0, 15);
  assert.equal(h.pins[0].rotate, 15);
  turnGrip(h, PIN1, 160); // 30 + 160 = 190
  assert.equal(h.pins[1].rotate, -170, 'past 180 it wraps');
  turnGrip(h, PIN1, -10);
  assert.equal(h.pins[1].rotate, -180, 'the range holds -180, not 180');
  turnGrip(h, PIN1, -1);
  assert.equal(h.pins[1].rotate, 179);
  const unturned = { pins: [{ point: [0, 0], rest: [0, 0], target: [0, 0] }], bones: [] };
  turnGrip(unturned, PIN0, -5);
  assert.equal(unturned.pins[0].rotate, -5, 'a pin without a rotation starts from 0');

  const b = { pins: [], bones: [bone([0, 0], [10, 0])] };
  turnGrip(b, TIP, 90);
  assertNear(b.bones[0].to, [0, 10], 'a quarter turn clockwise with y down');
  turnGrip(b, ROOT, -90); // either end turns the bone about its root
  assertNear(b.bones[0].to, [10, 0], 'and back');
  assert.deepEqual(b.bones[0].from, [0, 0]);
});

test('resetHandles puts every handle back at rest, unturned', () => {
  const h = sample();
  h.bones[0].from = [4, 4];
  resetHandles(h);
  assert.deepEqual(h.pins.map((p) => [p.target, p.rotate]), [[[0, 0], 0], [[20, 0], 0]]);
  assert.deepEqual(h.bones[0], bone([0, 10], [10, 10]));
  h.pins[0].target[0] = 5;
  assert.deepEqual(h.pins[0].point, [0, 0], 'the targets are copies of the points');
});

test('keepBoneLengths brings each tip back to the rest length along its bone', () => {
  const h = { pins: [], bones: [bone([0, 0], [3, 4], [1, 1], [1, 21]), bone([0, 0], [1, 0], [2, 2], [2, 2])] };
  keepBoneLengths(h);
  assertNear(h.bones[0].to, [1, 6], 'length 5 from the root');
  assert.deepEqual(h.bones[1].to, [2, 2], 'a bone of no length now has no direction: left as it is');
});

test('the set keys name which handles there are, not where they are now', () => {
  const a = sample();
  const moved = sample();
  moveGrip(moved, PIN0, [50, 50], false);
  turnGrip(moved, TIP, 40);
  assert.equal(pinSetKey(moved), pinSetKey(a));
  assert.equal(handleSetKey(moved), handleSetKey(a));
  assert.equal(pinSetKey(a), '0,0;20,0', 'the points pinned');
  const rebound = sample();
  rebound.bones[0].restTo = [10, 11];
  assert.equal(pinSetKey(rebound), pinSetKey(a), 'the pin methods leave the bones out');
  assert.notEqual(handleSetKey(rebound), handleSetKey(a), 'a bone resting elsewhere is another set');
  const reordered = sample();
  reordered.pins.reverse();
  assert.notEqual(pinSetKey(reordered), pinSetKey(a), 'the order is the order of the handles');
  assert.notEqual(handleSetKey(reordered), handleSetKey(a));
  assert.notEqual(handleSetKey({ pins: [], bones: [] }), handleSetKey({ pins: [pin([0, 0])], bones: [] }));
});

test('the pin methods get the clicked points and one target per pin', () => {
  const h = sample();
  assert.deepEqual(pinsJson(h), [{ point: [0, 0] }, { point: [20, 0] }], 'the points clicked');
  assert.deepEqual(targetsJson(h), [[1, 2], [20, 5]], 'a method that does not turn pins: positions alone');
  assert.deepEqual(pinsJson({ pins: [], bones: [] }), []);
});

test('a method that turns pins sends a turned pin as a position and an angle, the others as positions', () => {
  const h = sample(); // pin 0 unturned, pin 1 turned by 30°
  assert.deepEqual(targetsJson(h, { turns: true }), [[1, 2], { position: [20, 5], angle: 30 }]);
  turnGrip(h, PIN1, -30);
  assert.deepEqual(targetsJson(h, { turns: true }), [[1, 2], [20, 5]], 'turned back to 0: a position again');
  turnGrip(h, PIN0, -45);
  const body = JSON.parse(JSON.stringify({ method: 'arap', targets: targetsJson(h, { turns: true }) }));
  assert.deepEqual(body, { method: 'arap', targets: [{ position: [1, 2], angle: -45 }, [20, 5]] });
});

test('LBS gets the handles at rest, pins first, then their transforms in the same order', () => {
  const h = sample();
  h.bones[0].from = [2, 10]; // the root moved too
  assert.deepEqual(handlesJson(h), [
    { type: 'point', point: [0, 0] },
    { type: 'point', point: [20, 0] },
    { type: 'bone', from: [0, 10], to: [10, 10] },
  ]);
  assert.deepEqual(transformsJson(h, false), [
    { translate: [1, 2] },                        // unturned: a translation alone
    { translate: [0, 5], rotate: 30 },            // turned: about its point
    { from: [2, 10], to: [0, 20], stretch: false },
  ]);
  assert.equal(transformsJson(h, true)[2].stretch, true);
  assert.deepEqual(JSON.parse(JSON.stringify(transformsJson(h, false))), transformsJson(h, false), 'plain JSON');
});

test('a pin LBS snapped to a vertex is turned about that vertex and still takes its point onto its target', () => {
  const h = sample();
  h.pins[1].rotate = 90;
  const centres = [[0.5, 0], [19, 1]]; // the vertices the server snapped the points to
  const [t0, t1] = transformsJson(h, false, centres);
  assert.deepEqual(t0, { translate: [1, 2] }, 'unturned: the point\'s own displacement, wherever it snapped');
  assert.equal(t1.rotate, 90);
  // T(x) = R(x − c) + c + t, R a quarter turn clockwise on screen (y down).
  const c = centres[1];
  const d = [h.pins[1].point[0] - c[0], h.pins[1].point[1] - c[1]];
  const carried = [c[0] - d[1] + t1.translate[0], c[1] + d[0] + t1.translate[1]];
  assertNear(carried, h.pins[1].target, 'the point clicked lands on the target');
});

test('a session\'s pins are put on its pose, on a vertex or inside a triangle', () => {
  const triangles = [[0, 1, 2]];
  const pose = [[10, 0], [20, 0], [10, 10]];
  const held = new Map();
  const pins = pinsFromSession([
    { vertex: 1, rest: [1, 0] },
    { point: [0.25, 0.5], rest: [0.25, 0.5], triangle: 0, barycentric: [0.25, 0.25, 0.5] },
  ], pose, triangles, held);
  assert.deepEqual(pins[0], { point: [1, 0], target: [20, 0], rotate: 0, depth: 0 });
  assertNear(pins[1].target, [12.5, 5], 'the barycentric point of the posed triangle');
  assert.deepEqual(pins[1].point, [0.25, 0.5]);
  assert.deepEqual([...held.entries()], [['1,0', { vertex: 1 }],
                                         ['0.25,0.5', { triangle: 0, barycentric: [0.25, 0.25, 0.5] }]],
                   'what the server said of each is kept');
  assert.equal(pinSetKey({ pins }), '1,0;0.25,0.5');
  pose[1][0] = 99;
  assert.deepEqual(pins[0].target, [20, 0], 'the target is a copy');
  const stacked = pinsFromSession([{ vertex: 0, rest: [0, 0] }, { vertex: 1, rest: [1, 0] }], pose, triangles,
                                  new Map(), [3]);
  assert.deepEqual(stacked.map((p) => p.depth), [3, 0], 'depths carried over, 0 where none is given');
});

test('binary targets are one float32 pair per pin, with angles only where a pin turns', () => {
  const handles = { pins: [{ point: [0, 0], target: [1.5, 2], rotate: 0 }, { point: [1, 0], target: [3, 4], rotate: 30 }],
                    bones: [] };
  const turned = targetsBlock(handles, { turns: true });
  assert.ok(turned.targets instanceof Float32Array);
  assert.deepEqual([...turned.targets], [1.5, 2, 3, 4]);
  assert.equal(turned.angles, ',30', 'the unturned pin\'s entry is empty');
  assert.equal(targetsBlock(handles).angles, null, 'a method that does not turn pins sends no angles');
  handles.pins[1].rotate = 0;
  assert.equal(targetsBlock(handles, { turns: true }).angles, null, 'nothing turned: no angles');
});
