// History (web/history.js): undo and redo over deep copies of the handles.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { History } from '../../../web/history.js';

/// A snapshot with one pin at [x0, 0], taken to [x, 0].
const withPin = (x0, x = 0) => ({ pins: [{ point: [x0, 0], target: [x, 0], rotate: 0 }], bones: [] });
const EMPTY = { pins: [], bones: [] };

test('a new history has its initial state and nothing to undo or redo', () => {
  const history = new History();
  assert.deepEqual(history.current, EMPTY);
  assert.equal(history.previous, null);
  assert.equal(history.canUndo, false);
  assert.equal(history.canRedo, false);
});

test('undo past the start returns null and leaves the start as it was', () => {
  const history = new History(withPin(3));
  assert.equal(history.undo(), null);
  assert.equal(history.undo(), null);
  assert.deepEqual(history.current, withPin(3));
  assert.equal(history.canRedo, false, 'an undo that did nothing leaves nothing to redo');
});

test('undo and redo walk the recorded states in order', () => {
  const history = new History();
  history.push(withPin(1));
  history.push(withPin(2));
  assert.deepEqual(history.previous, withPin(1));
  assert.deepEqual(history.undo(), withPin(1));
  assert.deepEqual(history.undo(), EMPTY);
  assert.equal(history.canUndo, false);
  assert.deepEqual(history.redo(), withPin(1));
  assert.deepEqual(history.redo(), withPin(2));
  assert.equal(history.redo(), null, 'redo past the newest state');
  assert.deepEqual(history.current, withPin(2));
});

test('a new edit after an undo drops the states that could have been redone', () => {
  const history = new History();
  history.push(withPin(1));
  history.push(withPin(2));
  history.undo();
  assert.equal(history.canRedo, true);
  history.push(withPin(7));
  assert.equal(history.canRedo, false);
  assert.equal(history.redo(), null);
  assert.deepEqual(history.undo(), withPin(1), 'the undone state is gone from the past too');
});

test('replace overwrites the newest state as one step and drops the redo list', () => {
  const history = new History();
  history.push(withPin(1, 5));
  history.replace(withPin(1, 10));
  history.replace(withPin(1, 15));
  assert.deepEqual(history.current, withPin(1, 15));
  assert.deepEqual(history.undo(), EMPTY, 'one undo takes back the whole gesture');
  assert.deepEqual(history.redo(), withPin(1, 15));
  history.undo();
  history.replace(withPin(4));
  assert.equal(history.canRedo, false);
  assert.deepEqual(history.current, withPin(4));
});

test('drop forgets the newest state without keeping it for redo', () => {
  const history = new History();
  history.push(withPin(1));
  history.push(withPin(2));
  assert.deepEqual(history.drop(), withPin(1));
  assert.equal(history.canRedo, false);
  assert.deepEqual(history.current, withPin(1));
  assert.deepEqual(history.drop(), EMPTY);
  assert.equal(history.drop(), null, 'the first state is never dropped');
  assert.deepEqual(history.current, EMPTY);
});

test('the states are copies: later changes to the page or to an answer do not reach the history', () => {
  const live = withPin(1, 5);
  const history = new History();
  history.push(live);
  live.pins[0].target[0] = 99;          // the page goes on dragging the same objects
  live.pins.push(withPin(2).pins[0]);
  assert.deepEqual(history.current, withPin(1, 5));
  const answer = history.undo();
  answer.pins.push(withPin(9).pins[0]);
  assert.deepEqual(history.current, EMPTY);
  const redone = history.redo();
  redone.pins[0].target[0] = -1;
  assert.deepEqual(history.current, withPin(1, 5));
  history.current.pins[0].point[0] = 42;
  history.previous.pins.length = 0;
  assert.deepEqual(history.current, withPin(1, 5));
  assert.deepEqual(history.previous, EMPTY);
});

test('reset starts again from one state', () => {
  const history = new History();
  history.push(withPin(1));
  history.push(withPin(2));
  history.undo();
  history.reset(withPin(5));
  assert.deepEqual(history.current, withPin(5));
  assert.equal(history.canUndo, false);
  assert.equal(history.canRedo, false);
  history.reset();
  assert.deepEqual(history.current, EMPTY);
});
