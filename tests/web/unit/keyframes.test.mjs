// The keys of an animation and its frames (web/keyframes.js).
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { animationKey, frameCount, frameNames, isKeyName, keyNames, nextKeyName, segmentTimes, segments }
  from '../../../web/keyframes.js';

const key = (name) => ({ name, vertices: [[0, 0]] });

test('keys are the stored poses named key-<n>, in the order of their numbers', () => {
  assert.equal(isKeyName('key-3'), true);
  for (const name of ['A', 'key-', 'key-x', 'mykey-1', 'key-1.5']) assert.equal(isKeyName(name), false, name);
  assert.deepEqual(keyNames(['B', 'key-10', 'key-2', 'A', 'key-1']), ['key-1', 'key-2', 'key-10']);
});

test('a new key is named after the highest key number there is', () => {
  assert.equal(nextKeyName([]), 'key-1');
  assert.equal(nextKeyName(['A', 'key-2', 'key-10']), 'key-11');
  assert.equal(nextKeyName(['key-1', 'key-3']), 'key-4', 'a gap left by a deleted key is not reused');
});

test('each segment starts on its first key, and only the last ends on its second', () => {
  assert.deepEqual(segmentTimes(4, false), [0, 0.25, 0.5, 0.75]);
  assert.deepEqual(segmentTimes(4, true), [0, 0.25, 0.5, 0.75, 1]);
  assert.deepEqual(segmentTimes(0, true), [0, 1], 'at least one frame a segment');
  const keys = [key('key-1'), key('key-2'), key('key-5')];
  const plan = segments(keys, 3);
  assert.deepEqual(plan.map((s) => [s.from, s.to]), [['key-1', 'key-2'], ['key-2', 'key-5']]);
  assert.deepEqual(plan.map((s) => s.times.length), [3, 4]);
  assert.equal(plan.reduce((n, s) => n + s.times.length, 0), frameCount(3, 3), 'the frames the count says');
  assert.deepEqual(segments([key('key-1')], 3), [], 'one key: nothing to interpolate');
});

test('the frame count puts key i at frame i × frames per segment', () => {
  assert.equal(frameCount(3, 12), 25);
  assert.equal(frameCount(1, 12), 1);
  assert.equal(frameCount(0, 12), 0);
});

test('frame file names sort in frame order', () => {
  assert.deepEqual(frameNames(3), ['frame-000.png', 'frame-001.png', 'frame-002.png']);
  const many = frameNames(1001, 'walk');
  assert.equal(many[1000], 'walk-1000.png');
  assert.equal(many[7], 'walk-0007.png');
  assert.deepEqual([...many].sort(), many);
});

test('an animation is named by its keys and frames per segment', () => {
  const keys = [key('key-1'), key('key-2')];
  assert.equal(animationKey(keys, 12), animationKey([key('key-1'), key('key-2')], 12));
  assert.notEqual(animationKey(keys, 12), animationKey(keys, 6));
  assert.notEqual(animationKey(keys, 12), animationKey([key('key-2'), key('key-1')], 12));
});
